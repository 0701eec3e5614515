"""The stage server: one page, its state pushed over a WebSocket (the `websockets` library), the
face as JPEG frames encoded on the stage's own thread at a rate the machine can afford.

It is an image sink: the render thread hands it each picture (a reference, nothing more); the
encoder thread takes the newest one at most `max_fps` times a second in all (shared by the open pages:
a browser on the show's machine draws a frame per page and picture), only while a page is open and
only when the face changed; a page's state rides with its pictures, so a browser draws one frame for both.
Messages from the page (JSON): set (a slider), edit/save (the AU editor), learn (bind a control)."""
from __future__ import annotations

import asyncio
import contextlib
import io
import json
import logging
import secrets
import threading
import time
from importlib import resources
from urllib.parse import parse_qs, urlsplit

from fas_control.errors import FasError
from fas_control.outputs.base import IMAGE, Output

from .snapshot import library_message, snapshot

log = logging.getLogger("fas_control.stage")
STATUS_HZ = 5.0       # page state updates per second
MAX_IMAGE_FPS = 10.0   # face pictures per second at most, shared by the open pages (each one's picture costs
                       # a browser on the show's machine a frame to draw: about 10 ms of CPU without a GPU)
CLOSE_TIMEOUT_S = 0.5  # closing the server waits this long for pages at most
MIN_IMAGE_FPS = 2.0    # ... and at least, however busy the machine
ENCODE_SHARE = 0.25    # the encoder may use at most this share of one core (it waits 3x its encode time)
PAGE_FILES = {"/": ("index.html", "text/html; charset=utf-8"), "/index.html": ("index.html", "text/html; charset=utf-8"),
              "/stage.js": ("stage.js", "text/javascript; charset=utf-8"), "/stage.css": ("stage.css", "text/css; charset=utf-8")}


def dumps(value) -> str:
    """Strict JSON (NaN and infinities are refused: snapshot() already made them null)."""
    return json.dumps(value, allow_nan=False, separators=(",", ":"))


def page_file(name: str) -> bytes:
    return resources.files("fas_control.stage").joinpath("page", name).read_bytes()


class StageServer(Output):
    """`--stage PORT`: the control surface. `attach(session)` once the live session exists."""

    needs = frozenset({IMAGE})

    def __init__(self, port: int, pipeline, web_reader=None, stage_alias: str | None = None, host: str = "127.0.0.1",
                 token: str | None = None, mapping_path=None, max_fps: float = MAX_IMAGE_FPS, quality: int = 80,
                 on_mapping=None):
        self.pipeline, self.web, self.stage_alias = pipeline, web_reader, stage_alias
        self.host, self.token, self.mapping_path = host, token, mapping_path
        self.max_fps, self.quality = float(max_fps), int(quality)
        self.on_mapping = on_mapping  # called with the new mapping text after a learned binding
        self.session = None
        self.clients: set = set()
        self.messages: list[str] = []  # the last few things the page should tell (saved, learned, errors)
        self.learning: dict | None = None  # {"target": ..., "detector": MoveDetector}
        self.images_sent = 0
        self.rate = self.max_fps  # pictures per second now (_affordable_fps)
        self._missed = 0
        self._image = None
        self._last_source = None  # the render thread's last picture (the same object while the face rests)
        self._status_text, self._status_sent = None, 0.0  # the page state last sent, and when
        self._image_seq = 0
        self._next_encode = 0.0
        self._jpeg: bytes | None = None
        self._wake = threading.Event()
        self._closed = threading.Event()
        self._loop = asyncio.new_event_loop()
        self._started = threading.Event()
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._serve, args=(int(port),), name="stage", daemon=True)
        self._thread.start()
        self._started.wait(10.0)
        if self._error is not None:
            raise FasError(f"stage: cannot listen on {host}:{port}: {getattr(self._error, 'strerror', None) or self._error}")
        self._encoder = threading.Thread(target=self._encode_loop, name="stage-encoder", daemon=True)
        self._encoder.start()

    # --- the address ------------------------------------------------------------------------
    @property
    def url(self) -> str:
        host = f"[{self.address[0]}]" if ":" in self.address[0] else self.address[0]
        return f"http://{host}:{self.address[1]}/" + (f"?token={self.token}" if self.token else "")

    def attach(self, session) -> None:
        self.session = session

    # --- the image sink (render thread: keep it cheap) ---------------------------------------
    def write(self, k, t_ns, image) -> None:
        if not self.clients or time.monotonic() < self._next_encode or image is self._last_source:
            return  # nobody looks, too soon, or the same picture again (an unchanged face is not re-rendered)
        self._last_source = image
        self._image = image.copy()
        self._image_seq += 1
        self._wake.set()

    def _encode_loop(self) -> None:
        from PIL import Image

        while not self._closed.is_set():
            if not self._wake.wait(0.5):
                continue
            self._wake.clear()
            image, self._image = self._image, None
            if image is None:
                continue
            start = time.monotonic()
            buf = io.BytesIO()
            Image.fromarray(image).save(buf, format="JPEG", quality=self.quality)
            took = time.monotonic() - start
            pages = max(1, len(self.clients))  # the rate is shared: a browser on this machine draws each page
            self._next_encode = start + max(pages / self._affordable_fps(), took / ENCODE_SHARE)
            self._jpeg = buf.getvalue()
            try:
                self._loop.call_soon_threadsafe(self._broadcast, self._jpeg)
            except RuntimeError:  # the loop is closed: shutting down
                return

    def _affordable_fps(self) -> float:
        """The picture rate the show can afford: it drops fast while the live loop misses or supersedes
        frames, and creeps back up to max_fps while the loop keeps up."""
        stats = getattr(self.session, "stats", None)
        if stats is None:
            return self.rate
        missed = stats.frames_skipped + stats.frames_superseded
        if missed > self._missed:
            self.rate = max(MIN_IMAGE_FPS, self.rate * 0.7)
        else:
            self.rate = min(self.max_fps, self.rate + 0.25)
        self._missed = missed
        return self.rate

    def _broadcast(self, message) -> None:
        import websockets

        if self.clients:
            if isinstance(message, bytes) and time.monotonic() - self._status_sent >= 0.5 / STATUS_HZ:
                self._send_status()  # the state rides with the picture: the page draws both in one frame
            websockets.broadcast(self.clients, message)  # a slow page is skipped, never waited for
            if isinstance(message, bytes):
                self.images_sent += 1

    def _send_status(self) -> None:
        import websockets

        text = self._state_text()
        now = time.monotonic()
        if text != self._status_text or now - self._status_sent >= 1.0:  # a resting stage: once a second
            websockets.broadcast(self.clients, text)
            self._status_text = text
        self._status_sent = now

    # --- the state ----------------------------------------------------------------------------
    def state(self) -> dict:
        extra = {"messages": list(self.messages[-5:]), "pages": len(self.clients),
                 "learning": self.learning["target"] if self.learning else None}
        return snapshot(self.session, self.pipeline, self.stage_alias, extra)

    def _state_text(self) -> str:
        for _ in range(3):  # the loop thread may change a dict while we read it: read again
            try:
                return dumps(self.state())
            except RuntimeError:
                continue
        return dumps(self.state())

    def say(self, text: str) -> None:
        self.messages.append(text)
        del self.messages[:-20]
        log.info("stage: %s", text)

    # --- the server thread --------------------------------------------------------------------
    def _serve(self, port: int) -> None:
        asyncio.set_event_loop(self._loop)
        try:
            self._loop.run_until_complete(self._main(port))
        except BaseException as exc:  # noqa: BLE001 - reported to the constructor
            self._error = exc
            self._started.set()

    async def _main(self, port: int) -> None:
        from websockets.asyncio.server import serve

        server = await serve(self._client, self.host, port, process_request=self._http, max_size=2**16,
                             close_timeout=CLOSE_TIMEOUT_S, open_timeout=5.0)
        self.address = server.sockets[0].getsockname()[:2]
        self._stop_future = self._loop.create_future()
        self._started.set()
        ticker = asyncio.ensure_future(self._tick())
        await self._stop_future
        ticker.cancel()
        server.close()  # pages are told goodbye; a connection that lingers does not hold the show's end
        try:
            await asyncio.wait_for(server.wait_closed(), CLOSE_TIMEOUT_S)
        except (TimeoutError, asyncio.TimeoutError):
            log.warning("stage: a page's connection did not close in %.1f s; left behind", CLOSE_TIMEOUT_S)

    async def _tick(self) -> None:
        """The state STATUS_HZ times a second: with the pictures while they flow, else on its own."""
        while True:
            await asyncio.sleep(0.5 / STATUS_HZ)
            if self.clients and time.monotonic() - self._status_sent >= 1.5 / STATUS_HZ:
                self._send_status()

    def _authorised(self, path: str) -> bool:
        if not self.token:
            return True
        given = parse_qs(urlsplit(path).query).get("token", [""])[0]
        return secrets.compare_digest(given, self.token)

    def _http(self, connection, request):
        """Plain HTTP for the page, /status and /frame.jpg; None lets /ws upgrade to a WebSocket."""
        from websockets.datastructures import Headers
        from websockets.http11 import Response

        def respond(code, reason, ctype, body: bytes):
            return Response(code, reason, Headers([("Content-Type", ctype), ("Content-Length", str(len(body))),
                                                   ("Cache-Control", "no-store")]), body)

        path = urlsplit(request.path).path
        if not self._authorised(request.path):
            return respond(403, "Forbidden", "text/plain", b"stage: this address needs ?token=... (printed at start)\n")
        if path == "/ws":
            return None
        if path in PAGE_FILES:
            name, ctype = PAGE_FILES[path]
            return respond(200, "OK", ctype, page_file(name))
        if path == "/status":
            return respond(200, "OK", "application/json", self._state_text().encode())
        if path == "/frame.jpg":
            return respond(200 if self._jpeg else 404, "OK" if self._jpeg else "Not Found", "image/jpeg", self._jpeg or b"")
        return respond(404, "Not Found", "text/plain", b"not found\n")

    async def _client(self, connection) -> None:
        self.clients.add(connection)
        if self.web is not None:
            self.web.page_opened(+1)
        try:
            await connection.send(dumps(library_message(self.pipeline)))
            await connection.send(self._state_text())
            if self._jpeg:
                await connection.send(self._jpeg)
            async for message in connection:
                reply = self.handle(message)
                if reply is not None:
                    await connection.send(dumps(reply))
        except Exception as exc:  # noqa: BLE001 - one page failing never stops the stage
            if not type(exc).__name__.startswith("ConnectionClosed"):
                log.warning("stage: a page's connection failed: %s", exc)
        finally:
            self.clients.discard(connection)
            if self.web is not None:
                self.web.page_opened(-1)

    # --- messages from the page ---------------------------------------------------------------
    def handle(self, message) -> dict | None:
        """One JSON message from a page; returns the reply for that page (or None)."""
        try:
            msg = json.loads(message)
            kind = msg.get("type")
        except (ValueError, AttributeError, TypeError):
            return {"type": "error", "message": "not a JSON object"}
        try:
            if kind == "set":
                if self.web is None:
                    return {"type": "error", "message": "no stage device"}
                ok = self.web.move(msg.get("control"), msg.get("value"))
                return None if ok else {"type": "error", "message": f"set {msg.get('control')!r}: needs a value 0..1"}
            if kind == "edit":
                return self._edit(int(msg["au"]))
            if kind == "save":
                return self._save(int(msg["au"]))
            if kind == "learn":
                return self._learn(msg.get("target"))
            return {"type": "error", "message": f"unknown message type {kind!r}"}
        except (KeyError, ValueError, TypeError) as exc:
            return {"type": "error", "message": f"{kind}: {exc}"}
        except FasError as exc:
            self.say(str(exc))
            return {"type": "error", "message": str(exc)}

    def _edit(self, number: int) -> dict:
        library = getattr(self.pipeline.resolver, "library", None)
        entry = library.aus.get(number) if library is not None else None
        return {"type": "au", "au": number, "name": entry.name if entry else f"AU{number}",
                "muscles": dict(entry.muscles) if entry else {}, "jaw": float(entry.jaw) if entry else 0.0}

    def _save(self, number: int) -> dict:
        """Store the face as it is now as AU `number` (atomic save, the old file kept as .bak)."""
        from fas_control.facs import record_au

        from fas_control.paths import writable_config  # never into the install tree

        if self.pipeline.library_path is None:
            raise FasError("this face has no AU library to save into")
        self.pipeline.library_path, note = writable_config(self.pipeline.library_path)
        if note:
            self.say(note)
        path = self.pipeline.library_path
        activations, jaw = self.pipeline.activations()
        entry = record_au(path, number, activations, jaw, muscle_names=self.pipeline.deformer.muscle_names)
        session = self.session
        with session.lock if session is not None and hasattr(session, "lock") else contextlib.nullcontext():
            self.pipeline.reload_library()
        if session is not None and hasattr(session, "record_action"):  # a take being recorded says so
            session.record_action("record_au", {"slot": number, "source": "stage", "path": str(path)})
        self._loop.call_soon_threadsafe(self._broadcast, dumps(library_message(self.pipeline)))
        self.say(f"saved AU {number} ({entry.name}) to {path}; the old file is {path}.bak")
        return {**self._edit(number), "type": "saved", "path": str(path)}

    def _learn(self, target) -> dict:
        from fas_control.mapping.config import parse_target
        from fas_control.mapping.learn import MoveDetector

        if target is None:
            self.learning = None
            return {"type": "learning", "target": None}
        parse_target(target)  # ValueError says why
        if self.mapping_path is None:
            raise FasError("no mapping file to learn into")
        self.learning = {"target": target, "detector": MoveDetector()}
        self.say(f"learning {target}: move a control")
        return {"type": "learning", "target": target}

    def tap(self, event, reader) -> None:
        """Every event of a hardware device (its reader thread): while learning, the first real move is bound."""
        learning = self.learning
        if learning is None or not learning["detector"].feed(event):
            return
        self.learning = None
        from fas_control.mapping.learn import write_binding

        try:
            written = write_binding(self.mapping_path, reader.alias, reader.spec, event.control, learning["target"])
        except (FasError, ValueError, OSError) as exc:
            self.say(f"learning {learning['target']} failed: {exc}")
            return
        self.say(f"learned {written} -> {learning['target']} (saved in {self.mapping_path})")
        if self.on_mapping is not None:
            self.on_mapping()

    # --- closing ------------------------------------------------------------------------------
    def close(self) -> None:
        self._closed.set()
        self._wake.set()
        try:
            self._loop.call_soon_threadsafe(lambda: self._stop_future.done() or self._stop_future.set_result(None))
        except RuntimeError:
            pass
        self._thread.join(CLOSE_TIMEOUT_S + 0.5)
        self._encoder.join(0.6)


class TappedReader:
    """A device reader whose events the stage also sees (for learning); everything else is the reader's."""

    def __init__(self, reader, stage: StageServer):
        self._reader, self._stage = reader, stage

    def start(self, emit) -> None:
        reader, stage = self._reader, self._stage

        def both(event):
            emit(event)
            stage.tap(event, reader)

        reader.start(both)

    def __getattr__(self, name):
        return getattr(self._reader, name)


def new_token() -> str:
    return secrets.token_urlsafe(16)
