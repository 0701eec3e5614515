"""The frame loop: deadline scheduling on a monotonic clock, one render thread, outputs, the take log."""
from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fas_control.events import ControlEvent
from fas_control.events_buffer import EventBuffer
from fas_control.pipeline import Pipeline, frame_time

from .stats import LiveStats, status_line

log = logging.getLogger("fas_control.live")


@dataclass
class LiveSummary:
    """What a take did: frames, rates, latency, devices, where the log went."""

    seconds: float
    stats: dict
    devices: list = field(default_factory=list)
    logs: list = field(default_factory=list)

    def as_dict(self) -> dict:
        return {"seconds": round(self.seconds, 3), **self.stats,
                "devices": [{"alias": d.alias, "spec": d.spec, "state": d.state, "events": d.events,
                             "bad_input": d.counters} for d in self.devices],
                "logs": [str(p) for p in self.logs]}


class RenderWorker:
    """The one thread that owns the GL context: renders the latest submitted vertices, newest wins."""

    def __init__(self, face, width: int, height: int, outputs, stats: LiveStats, errors: dict | None = None):
        self._face, self._size, self._outputs, self._stats = face, (width, height), list(outputs), stats
        self.errors = {} if errors is None else errors  # output name -> its first failure (reported once)
        self._cond = threading.Condition()
        self._job = None
        self._rendering = False
        self._closing = False
        self._error: BaseException | None = None
        self._ready = threading.Event()
        self._thread = threading.Thread(target=self._run, name="render", daemon=True)
        self._thread.start()
        self._ready.wait(60)
        if self._error is not None:
            raise self._error

    def submit(self, k: int, t_ns: int, vertices: np.ndarray | None, arrivals: list[int]) -> None:
        """Hand over a frame; `arrivals` are the arrival times of the events it is the first to show.
        vertices None: the face has not changed, so the outputs get the last picture again."""
        with self._cond:
            if self._job is not None:
                if vertices is None:  # the pending frame shows the same face
                    return
                if self._job[2] is not None:  # not rendered in time: its events show in this one
                    self._stats.frame_superseded()
                arrivals = self._job[3] + arrivals
            self._job = (k, t_ns, vertices, arrivals)
            self._cond.notify()

    def _run(self):
        from fas_control.render import Renderer

        try:
            renderer = Renderer(self._face, self._size[0], self._size[1])
        except BaseException as exc:  # reported to the constructor's caller
            self._error = exc
            self._ready.set()
            return
        self._ready.set()
        image = None
        try:
            while True:
                with self._cond:
                    self._cond.wait_for(lambda: self._job is not None or self._closing)
                    if self._job is None:
                        return
                    k, t_ns, vertices, arrivals = self._job
                    self._job = None
                    self._rendering = True
                if vertices is not None or image is None:
                    image = renderer.render(self._face.vertices if vertices is None else vertices)
                self._stats.frame_rendered(arrivals)
                for out in self._outputs:
                    try:
                        out.write(k, t_ns, image)
                    except Exception as exc:  # an output failing never stops the face
                        output_failed(out, exc, self.errors)
                with self._cond:
                    self._rendering = False
        finally:
            renderer.close()

    @property
    def idle(self) -> bool:
        """Nothing queued and nothing being rendered."""
        with self._cond:
            return self._job is None and not self._rendering

    def close(self):
        with self._cond:
            self._closing = True
            self._cond.notify()
        self._thread.join(30)


def output_failed(out, exc: BaseException, errors: dict) -> None:
    """Report an output's first failure at once, naming its file; later ones only count."""
    name = str(getattr(out, "path", None) or type(out).__name__)
    if name not in errors:
        errors[name] = f"{name}: {getattr(exc, 'strerror', None) or exc}"
        log.error("%s: writing failed: %s; the take goes on without it", name, getattr(exc, "strerror", None) or exc)


class LiveSession:
    """Device readers feed a queue; a frame loop at `fps` drains it, maps, resolves, deforms and renders."""

    def __init__(self, pipeline: Pipeline, readers: dict, fps: float = 60.0, outputs=(),
                 record_path=None, header: dict | None = None, size: tuple[int, int] = (512, 512),
                 render: bool = True, status_every: float = 1.0, status_stream=None, takes_dir="takes",
                 frame_taps=(), early_start: bool = True):
        self.pipeline, self.readers, self.fps = pipeline, dict(readers), float(fps)
        self.outputs, self.size, self.render = list(outputs), size, render
        self.record_path = Path(record_path) if record_path else None
        self.header = dict(header or {})
        self.status_every, self.status_stream = status_every, status_stream
        self.takes_dir = Path(takes_dir)
        self.frame_taps = list(frame_taps)  # callables (k, t_ns, vertices), on the frame loop thread
        self.early_start = early_start
        self.stats = LiveStats()
        self.stop_event = threading.Event()
        self._buffer = EventBuffer()  # bounded: a flood is dropped and counted past its capacity
        self._dropped_logged = 0
        self.pipeline_errors = 0  # frames whose computation raised (the last good face was shown)
        self.write_errors: list[str] = []  # take logs that could not be written whole
        self.output_errors: dict[str, str] = {}  # outputs (a video on a full disk...) that failed
        self._reported: set[str] = set()
        self._writer = None
        self._logs: list[Path] = []

    # --- the take log --------------------------------------------------------------------------
    def _start_log(self, path: Path | None = None) -> None:
        from fas_control.logs import TakeWriter

        if self._writer is not None:
            return
        if path is None:
            self.takes_dir.mkdir(parents=True, exist_ok=True)
            path = self.takes_dir / time.strftime("take-%Y%m%d-%H%M%S.jsonl")
        from fas_control.logs.format import face_files

        header = {"face_files": face_files(self.pipeline), **self.header,
                  "devices": {a: r.spec for a, r in self.readers.items()}, "fps": self.fps, "start_ns": self._t0}
        self._writer = TakeWriter(path, header)
        self._logs.append(Path(path))
        log.info("recording to %s", path)

    def _stop_log(self) -> None:
        if self._writer is not None:
            writer, self._writer = self._writer, None
            try:
                writer.close()
            except Exception as exc:  # noqa: BLE001 - already reported when it happened; the exit code says it
                self.write_errors.append(str(exc))

    # --- actions -------------------------------------------------------------------------------
    def _perform(self, action) -> None:
        name = getattr(action, "name", action)
        params = getattr(action, "params", {}) or {}
        if name == "record_start":
            self._start_log()
        elif name == "record_stop":
            self._stop_log()
        elif name == "record_au":
            from fas_control.facs import record_au

            if self.pipeline.library_path is None:
                log.warning("record AU %s: this face has no AU library", params.get("slot"))
                return
            activations, jaw = self.pipeline.activations()
            try:
                record_au(self.pipeline.library_path, int(params["slot"]), activations, jaw)
                self.pipeline.reload_library()
                log.info("stored the current face as AU %s in %s", params["slot"], self.pipeline.library_path)
            except Exception as exc:  # the loop keeps running
                log.warning("record AU %s failed: %s", params.get("slot"), exc)
        if self._writer is not None:
            self._writer.write_record("action", name=name, params=params)

    # --- the loop ------------------------------------------------------------------------------
    def _drain(self, deadline_ns: int) -> list[ControlEvent]:
        """Events that arrived by the deadline, in arrival order; later ones wait for the next frame."""
        return self._buffer.take(deadline_ns)

    def _wait_for_frame(self, deadline: int, last_input_frame_ns: int, period_ns: float, worker) -> int | None:
        """Wait for the frame's deadline and return its time (None when stopped).

        Early start: input that arrives while the face is at rest (no input in the last frame
        period) and the renderer is idle starts the frame at once, so an onset shows after one
        render, not after up to a frame period more; the deadline grid stays (rate <= fps).
        """
        while True:
            now = time.monotonic_ns()
            if now >= deadline:
                return deadline
            if self.stop_event.is_set():
                return None
            onset = self.early_start and bool(self._buffer) and now - last_input_frame_ns >= period_ns
            if onset and (worker is None or worker.idle):
                return now
            wait_s = min((deadline - now) / 1e9, 0.001 if onset else 0.05)  # onset: poll for the renderer
            self._buffer.wait(wait_s)

    def _apply(self, events: list[ControlEvent]) -> None:
        """Log every event, then feed the frame's events coalesced (one value per moved control)."""
        if self._writer is not None and events:
            self._writer.write_many(events)
        for action in self.pipeline.feed_frame(events):
            self._perform(action)
        self.stats.events_applied(len(events))

    def _compute(self, due: list[ControlEvent], deadline: int, last_vertices):
        """Apply the frame's events and compute its face; an error in the pipeline is counted and
        reported once per kind, and the face keeps its last good shape (the show goes on)."""
        try:
            self._apply(due)
            self.pipeline.tick(deadline)
            vertices = self.pipeline.vertices()
        except Exception as exc:  # noqa: BLE001 - a bad value must never end the take
            self.pipeline_errors += 1
            message = f"{type(exc).__name__}: {exc}"
            if message not in self._reported:
                self._reported.add(message)
                log.error("frame %d: %s (the face keeps its last good state; the take goes on)",
                          self.stats.frames_computed, message)
            vertices = last_vertices if last_vertices is not None else self.pipeline.face.vertices
        dropped = self._buffer.dropped_total
        if dropped != self._dropped_logged:
            if self._dropped_logged == 0:
                log.warning("input flood: the event buffer is full (%d events); newer events are dropped "
                            "and counted", self._buffer.capacity)
            self._dropped_logged = dropped
            if self._writer is not None:
                self._writer.write_record("input_dropped", t_ns=deadline, devices=dict(self._buffer.dropped))
        return vertices

    def run(self, duration_s: float | None = None) -> LiveSummary:
        """Run until stop_event is set (Ctrl-C, SIGTERM, a window closed) or for duration_s seconds."""
        self._t0 = time.monotonic_ns()
        if self.record_path is not None:
            self._start_log(self.record_path)
        worker = (RenderWorker(self.pipeline.face, *self.size, self.outputs, self.stats, self.output_errors)
                  if self.render else None)
        for alias, reader in self.readers.items():
            reader.start(self._buffer.put)
        period_ns = 1e9 / self.fps
        t0 = self._t0 = time.monotonic_ns()
        if self._writer is not None:
            self._writer.write_record("start", t_ns=t0, fps=self.fps)
        end_ns = None if duration_s is None else t0 + int(duration_s * 1e9)
        next_status = t0 + int(self.status_every * 1e9)
        k = 0
        last_input_frame = t0 - int(period_ns)  # when a frame last showed new input
        last_vertices = None
        try:
            while not self.stop_event.is_set():
                deadline = frame_time(t0, k, self.fps)
                if end_ns is not None and deadline > end_ns:
                    break
                now = time.monotonic_ns()
                if now < deadline:
                    start = self._wait_for_frame(deadline, last_input_frame, period_ns, worker)
                    if start is None:
                        break
                    if start < deadline:  # early start: this frame moves ahead within its slot; the
                        deadline = start  # grid stays, so the rate never exceeds fps (issue 15.8)
                elif now - deadline > period_ns:  # late by more than a frame: skip, never pile up
                    missed = int((now - deadline) // period_ns)
                    self.stats.frames_missed(missed)
                    k += missed
                    deadline = frame_time(t0, k, self.fps)
                due = self._drain(deadline)
                if due:
                    last_input_frame = deadline
                vertices = self._compute(due, deadline, last_vertices)
                if self._writer is not None:
                    self._writer.write_record("frame", k=k, t_ns=deadline)
                self.stats.frame_computed()
                for tap in self.frame_taps:
                    tap(k, deadline, vertices)
                if worker is not None:  # an unchanged face is not rendered again
                    same = last_vertices is not None and np.array_equal(vertices, last_vertices)
                    worker.submit(k, deadline, None if same else vertices, [e.t_ns for e in due])
                    last_vertices = vertices
                k += 1
                if self.status_stream is not None and time.monotonic_ns() >= next_status:
                    next_status += int(self.status_every * 1e9)
                    self._print_status(final=False)
                if any(getattr(out, "closed", False) for out in self.outputs):  # a window was closed
                    break
        finally:
            self.stop_event.set()  # the take is stopping (a shutdown watchdog starts its clock)
            for reader in self.readers.values():
                reader.stop()
            try:
                self._apply(self._drain(2**63 - 1))  # what arrived before the stop is kept
            except Exception as exc:  # noqa: BLE001 - the log still closes
                log.error("after the last frame: %s: %s", type(exc).__name__, exc)
            if worker is not None:
                worker.close()
            self._stop_log()
            for out in self.outputs:
                try:
                    out.close()
                except Exception as exc:  # noqa: BLE001 - e.g. a video that cannot be finished on a full disk
                    output_failed(out, exc, self.output_errors)
            if self.status_stream is not None:
                self._print_status(final=True)
        return LiveSummary((time.monotonic_ns() - t0) / 1e9, {**self.stats.as_dict(), **self.faults()},
                           [r.status() for r in self.readers.values()], self._logs)

    def faults(self) -> dict:
        """What the take survived: input dropped by the full buffer, values dropped as not finite,
        frames that kept the last good face."""
        engine = self.pipeline.engine
        return {"write_errors": list(self.write_errors) + list(self.output_errors.values()),
                "input_dropped": self._buffer.dropped_total,
                "non_finite_dropped": getattr(engine, "non_finite", 0),
                "bad_states": getattr(self.pipeline, "bad_states", 0), "pipeline_errors": self.pipeline_errors}

    def _print_status(self, final: bool) -> None:
        """Rewrite one line on a terminal; one line per second into a file or pipe."""
        tty = getattr(self.status_stream, "isatty", lambda: False)()
        end = "\n" if final or not tty else ""
        print(("\r" if tty else "") + self.status_line(), end=end, file=self.status_stream, flush=True)

    def status_line(self) -> str:
        line = status_line(self.stats, [r.status() for r in self.readers.values()])
        faults = self.faults()
        extra = [f"{name.replace('_', ' ')} {faults[name]}" for name in ("input_dropped", "non_finite_dropped",
                                                                          "pipeline_errors") if faults[name]]
        return " | ".join([line, *extra])

    def status(self) -> dict:
        return {**self.stats.as_dict(), "devices": {a: vars(r.status()) for a, r in self.readers.items()}}
