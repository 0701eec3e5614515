"""The frame loop: deadline scheduling on a monotonic clock, one render thread, outputs, the take log."""
from __future__ import annotations

import logging
import queue
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fas_control.events import ControlEvent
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

    def __init__(self, face, width: int, height: int, outputs, stats: LiveStats, renderer_options: dict | None = None):
        self._face, self._size, self._outputs, self._stats = face, (width, height), list(outputs), stats
        self._renderer_options = dict(renderer_options or {})  # Renderer keywords: view, zoom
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
            renderer = Renderer(self._face, self._size[0], self._size[1], **self._renderer_options)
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
                        log.warning("output %s failed: %s", type(out).__name__, exc)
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
        self._queue: queue.SimpleQueue[ControlEvent] = queue.SimpleQueue()
        self._writer = None
        self._logs: list[Path] = []
        self._pending: list[ControlEvent] = []

    # --- the take log --------------------------------------------------------------------------
    def _start_log(self, path: Path | None = None) -> None:
        from fas_control.logs import TakeWriter

        if self._writer is not None:
            return
        if path is None:
            self.takes_dir.mkdir(parents=True, exist_ok=True)
            path = self.takes_dir / time.strftime("take-%Y%m%d-%H%M%S.jsonl")
        header = {**self.header, "devices": {a: r.spec for a, r in self.readers.items()}, "fps": self.fps,
                  "start_ns": self._t0}
        self._writer = TakeWriter(path, header)
        self._logs.append(Path(path))
        log.info("recording to %s", path)

    def _stop_log(self) -> None:
        if self._writer is not None:
            self._writer.close()
            self._writer = None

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
        while True:
            try:
                self._pending.append(self._queue.get_nowait())
            except queue.Empty:
                break
        if not self._pending:
            return []
        self._pending.sort(key=lambda e: e.t_ns)
        n = 0
        while n < len(self._pending) and self._pending[n].t_ns <= deadline_ns:
            n += 1
        due, self._pending = self._pending[:n], self._pending[n:]
        return due

    def _wait_for_frame(self, deadline: int, last_input_frame_ns: int, period_ns: float, worker) -> int | None:
        """Wait for the frame's deadline and return its time (None when stopped).

        Early start: input that arrives while the face is at rest (no input in the last frame
        period) and the renderer is idle starts the frame at once, so an onset shows after one
        render, not after up to a frame period more; the deadline grid then restarts from it.
        """
        while True:
            now = time.monotonic_ns()
            if now >= deadline:
                return deadline
            if self.stop_event.is_set():
                return None
            onset = self.early_start and bool(self._pending) and now - last_input_frame_ns >= period_ns
            if onset and (worker is None or worker.idle):
                return now
            wait_s = min((deadline - now) / 1e9, 0.001 if onset else 0.05)  # onset: poll for the renderer
            try:
                self._pending.append(self._queue.get(timeout=wait_s))
            except queue.Empty:
                pass

    def _apply(self, events: list[ControlEvent]) -> None:
        for event in events:
            if self._writer is not None:
                self._writer.write(event)
            for action in self.pipeline.feed(event):
                self._perform(action)
        self.stats.events_applied(len(events))

    def run(self, duration_s: float | None = None) -> LiveSummary:
        """Run until stop_event is set (Ctrl-C, SIGTERM, a window closed) or for duration_s seconds."""
        self._t0 = time.monotonic_ns()
        if self.record_path is not None:
            self._start_log(self.record_path)
        worker = RenderWorker(self.pipeline.face, *self.size, self.outputs, self.stats) if self.render else None
        for alias, reader in self.readers.items():
            reader.start(self._queue.put)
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
                    if start < deadline:  # early start: the grid restarts at this frame
                        t0 = start - frame_time(0, k, self.fps)
                        deadline = start
                elif now - deadline > period_ns:  # late by more than a frame: skip, never pile up
                    missed = int((now - deadline) // period_ns)
                    self.stats.frames_missed(missed)
                    k += missed
                    deadline = frame_time(t0, k, self.fps)
                due = self._drain(deadline)
                if due:
                    last_input_frame = deadline
                self._apply(due)
                self.pipeline.tick(deadline)
                vertices = self.pipeline.vertices()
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
            for reader in self.readers.values():
                reader.stop()
            self._apply(self._drain(2**63 - 1))  # what arrived before the stop is kept
            if worker is not None:
                worker.close()
            self._stop_log()
            for out in self.outputs:
                out.close()
            if self.status_stream is not None:
                self._print_status(final=True)
        return LiveSummary((time.monotonic_ns() - t0) / 1e9, self.stats.as_dict(),
                           [r.status() for r in self.readers.values()], self._logs)

    def _print_status(self, final: bool) -> None:
        """Rewrite one line on a terminal; one line per second into a file or pipe."""
        tty = getattr(self.status_stream, "isatty", lambda: False)()
        end = "\n" if final or not tty else ""
        print(("\r" if tty else "") + self.status_line(), end=end, file=self.status_stream, flush=True)

    def status_line(self) -> str:
        return status_line(self.stats, [r.status() for r in self.readers.values()])

    def status(self) -> dict:
        return {**self.stats.as_dict(), "devices": {a: vars(r.status()) for a, r in self.readers.items()}}
