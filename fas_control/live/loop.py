"""The frame loop: deadline scheduling on a monotonic clock, the frame driver (sinks, render thread,
actuators), the take log."""
from __future__ import annotations

import dataclasses
import gc
import logging
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from fas_control.events import ControlEvent
from fas_control.events_buffer import EventBuffer
from fas_control.outputs.driver import output_failed  # noqa: F401 (kept importable from here)
from fas_control.pipeline import Pipeline, frame_time

from .cadence import InputCadence
from .stats import LiveStats, status_line

log = logging.getLogger("fas_control.live")
SWITCH_INTERVAL_S = 0.0001  # a thread woken by input waits about this long for the GIL (CPython: 5 ms)
PARK_TIMEOUT_S = 5.0  # at the end of a take, the actuators get this long to ease home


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


class LiveSession:
    """Device readers feed a queue; a frame loop at `fps` drains it, maps, resolves, deforms and renders."""

    def __init__(self, pipeline: Pipeline, readers: dict, fps: float = 60.0, outputs=(),
                 record_path=None, header: dict | None = None, size: tuple[int, int] = (512, 512),
                 render: bool | None = None, status_every: float = 1.0, status_stream=None, takes_dir="takes",
                 frame_taps=(), early_start: bool = True, actuators=(), lost_device_s: float | None = None,
                 arm: bool = False, timeline=None):
        self.pipeline, self.readers, self.fps = pipeline, dict(readers), float(fps)
        self.outputs, self.size, self.render = list(outputs), size, render
        self.record_path = Path(record_path) if record_path else None
        self.header = dict(header or {})
        self.status_every, self.status_stream = status_every, status_stream
        self.takes_dir = Path(takes_dir)
        self.frame_taps = list(frame_taps)  # callables (k, t_ns, vertices), on the frame loop thread
        self.early_start = early_start
        self.actuators = list(actuators)  # servo sinks (fas_control.outputs.actuators): own rate, input-driven
        self.servo_hz = max((a.rate_hz for a in self.actuators), default=0.0)
        self.lost_device_s = lost_device_s  # a device lost this long sends the actuators home (None: never)
        self.arm = arm  # arm the actuators at the start (else an action:arm binding does)
        self.timeline = timeline  # live --audio: events and frames stamped on the soundtrack's clock (audio/timeline.py)
        self._early: list[ControlEvent] = []  # applied on arrival (actuators), not yet shown in a frame
        self._driver = None
        self._servo = None  # the servo thread (live/servo.py), with actuators
        self._lock = threading.RLock()  # the pipeline, the take log and the actuators: one thread at a time
        self._frame_wake = threading.Event()  # input to show, the renderer went idle, or stop
        self._lost_since: int | None = None
        self.servo_lateness_ns: list[int] = []  # per servo frame: sent - its grid time (bench/outputs.py)
        self.stats = LiveStats()
        self.stop_event = threading.Event()
        self._buffer = EventBuffer()  # bounded: a flood is dropped and counted past its capacity
        self._cadence = InputCadence(1e9 / self.fps)  # a steady stream's next event (live/cadence.py)
        self.cadence_holds = 0  # frames that waited in their slot for a stream's next event
        self._dropped_logged = 0
        self.pipeline_errors = 0  # frames whose computation raised (the last good face was shown)
        self.write_errors: list[str] = []  # take logs that could not be written whole
        self.output_errors: dict[str, str] = {}  # outputs (a video on a full disk...) that failed
        self._reported: set[str] = set()
        self._writer = None
        self._logs: list[Path] = []
        self._frame_t = 0

    # --- the take log --------------------------------------------------------------------------
    def _start_log(self, path: Path | None = None) -> None:
        from fas_control.logs import TakeWriter

        if self._writer is not None:
            return
        if path is None:
            self.takes_dir.mkdir(parents=True, exist_ok=True)
            from fas_control.paths import unused_path  # two takes in one second: take-...-2.jsonl

            path = unused_path(self.takes_dir / time.strftime("take-%Y%m%d-%H%M%S.jsonl"))[0]
        from fas_control.logs.format import face_files

        header = {"face_files": face_files(self.pipeline), **self.header,
                  "devices": {a: r.spec for a, r in self.readers.items()}, "fps": self.fps, "start_ns": self._t0}
        self._writer = TakeWriter(path, header, exclusive=True)  # never over a take that appeared meanwhile
        path = self._writer.path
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
        if name in ("estop", "arm", "disarm"):
            self._actuate(time.monotonic_ns(), name)
        elif name == "record_start":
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
                from fas_control.paths import writable_config  # never into the install tree

                self.pipeline.library_path, note = writable_config(self.pipeline.library_path)
                if note:
                    log.info(note)
                record_au(self.pipeline.library_path, int(params["slot"]), activations, jaw)
                self.pipeline.reload_library()
                log.info("stored the current face as AU %s in %s", params["slot"], self.pipeline.library_path)
            except Exception as exc:  # the loop keeps running
                log.warning("record AU %s failed: %s", params.get("slot"), exc)
        if self._writer is not None:
            self._writer.write_record("action", name=name, params=params)

    @property
    def lock(self):
        """Held while the pipeline, the take log or the actuators change (other threads take it too)."""
        return self._lock

    def record_action(self, name: str, params: dict) -> None:
        """Log an action done beside the loop (the stage's AU editor saved an AU) in the take, if recording."""
        with self._lock:
            if self._writer is not None:
                self._writer.write_record("action", name=name, params=params)

    # --- the loop ------------------------------------------------------------------------------
    def _drain(self, deadline_ns: int) -> list[ControlEvent]:
        """Events that arrived by the deadline, in arrival order; later ones wait for the next frame."""
        return self._buffer.take(deadline_ns)

    def _wait_for_frame(self, deadline: int, driver, slot_start: int | None = None) -> int | None:
        """Wait for the frame's deadline and return its time (None when stopped).

        Early start: input that arrives while the renderer is idle starts the frame at once, so it
        shows after one render, not after up to a frame period more; the deadline grid stays (rate
        <= fps): an early start never leaves its own slot (after `slot_start`, the previous frame's
        grid time). While a steady stream of events comes faster than frames, the start waits, in
        its slot, for the stream's next event when that is due before the slot ends (live/cadence.py):
        a sample then waits about one input interval for its frame, not up to a frame period.
        With actuators the servo thread applies events as they arrive (live/servo.py).
        """
        held = None  # (the arrival count when the frame began to wait for the stream's next event, until when)
        while True:
            now = time.monotonic_ns()
            if now >= deadline:
                return deadline
            if self.stop_event.is_set():
                return None
            self._frame_wake.clear()  # cleared before looking: a later wake is never lost
            waiting = bool(self._early) or (self._servo is None and bool(self._buffer))
            in_slot = slot_start is None or now > slot_start
            until = deadline if in_slot or not waiting else slot_start + 1
            if self.early_start and waiting and in_slot and driver.idle:
                if held is None:
                    due = self._cadence.next_due(now)
                    if due is None or due <= now or due >= deadline:
                        return now
                    held = (self._cadence.arrivals, due)  # the stream's next event comes in this slot:
                    self.cadence_holds += 1               # show it in this frame too (once a frame)
                elif self._cadence.arrivals > held[0] or now >= held[1]:
                    return now
                until = held[1]
            self._frame_wake.wait(min(until - now, 50_000_000) / 1e9)

    def _emit(self, event: ControlEvent) -> None:
        """The readers' callback (any thread): buffer the event and hand it on. With actuators the
        servo side takes it (live/servo.py `on_event`): a reader's real-time thread steps the
        actuators itself, others wake the servo thread."""
        self._buffer.put(event)
        self._cadence.arrived(time.monotonic_ns())
        if self._servo is None:
            self._frame_wake.set()
            return
        self._servo.on_event()

    def _servo_events(self) -> None:
        """On the servo thread (or a reader's real-time thread): apply what arrived and step the actuators at once."""
        if not self._buffer:
            return
        with self._lock:
            events = self._buffer.take(time.monotonic_ns())
            if not events:
                return
            self._apply_guarded(events)
            self._early += events
            self._actuate(time.monotonic_ns(), "step")
        self._frame_wake.set()

    # --- actuators -------------------------------------------------------------------------------
    def _actuate(self, t_ns: int, op: str) -> None:
        """Evaluate the actuators at t_ns (op: step, arm, disarm, estop), logged so a replay sends the same."""
        if not self.actuators or self._driver is None:
            return
        if self._writer is not None:
            self._writer.write_record("actuate", t_ns=t_ns, op=op)
        self._driver.actuate(self.pipeline, t_ns, op)

    def _servo_tick(self, t: int) -> None:
        """One servo frame on the steady grid (time t); a device lost for too long sends the actuators home."""
        now = time.monotonic_ns()
        if self.lost_device_s is not None:
            lost = any(r.status().state in ("lost", "retrying") for r in self.readers.values())
            if not lost:
                self._lost_since = None
            elif self._lost_since is None:
                self._lost_since = now
            elif self._lost_since >= 0 and now - self._lost_since >= self.lost_device_s * 1e9:
                log.warning("a device was lost for %.1f s: actuators go home and disarm", self.lost_device_s)
                self._lost_since = -1  # once per loss
                with self._lock:
                    self._actuate(t, "estop")
                return
        with self._lock:
            self._actuate(t, "step")
        if len(self.servo_lateness_ns) < 100_000:
            self.servo_lateness_ns.append(time.monotonic_ns() - t)

    def _park(self, timeout_s: float = PARK_TIMEOUT_S) -> None:
        """Send every actuator home at its limited speed and disarm, stepping until they are there."""
        if not self.actuators or self._driver is None:
            return
        self._actuate(time.monotonic_ns(), "estop")
        period = 1e9 / self.servo_hz
        end = time.monotonic_ns() + timeout_s * 1e9
        t = time.monotonic_ns()
        while not all(a.at_rest for a in self.actuators) and t < end:
            t += int(period)
            time.sleep(max(0.0, (t - time.monotonic_ns()) / 1e9))
            self._actuate(t, "step")

    def _apply(self, events: list[ControlEvent]) -> None:
        """Log every event, then feed the batch coalesced (one value per moved control)."""
        if self.timeline is not None:  # the take's time is the soundtrack's (stamped once, logged and fed alike)
            events = [dataclasses.replace(e, t_ns=self.timeline.stamp(e.t_ns)) for e in events]
        if self._writer is not None and events:
            self._writer.write_many(events)
        for action in self.pipeline.feed_frame(events):
            self._perform(action)
        self.stats.events_applied(len(events))

    def _apply_guarded(self, events: list[ControlEvent]) -> None:
        try:
            self._apply(events)
        except Exception as exc:  # noqa: BLE001 - a bad value must never end the take
            self._pipeline_error(exc)

    def _pipeline_error(self, exc: BaseException) -> None:
        self.pipeline_errors += 1
        message = f"{type(exc).__name__}: {exc}"
        if message not in self._reported:
            self._reported.add(message)
            log.error("frame %d: %s (the face keeps its last good state; the take goes on)",
                      self.stats.frames_computed, message)

    def _compute(self, deadline: int, last_frame):
        """Apply the frame's events and sample its face: (frame, the events it is the first to show).

        Under the lock: the events, the filters' tick, the sampled state and the frame's log record,
        so a replay sees the same order; the mesh is deformed outside it (the servo thread goes on).
        An error in the pipeline is counted and reported once per kind, and the face keeps its last
        good shape (the show goes on)."""
        driver = self._driver
        resolved = None
        with self._lock:
            drained = self._drain(deadline)
            due, self._early = self._early + drained, []
            try:
                self._apply(drained)
                if drained and self.actuators:
                    self._actuate(time.monotonic_ns(), "step")
                self.pipeline.tick(self._frame_t)  # the frame's time on the take's timeline
                frame = driver.sample(self.pipeline, self._k, deadline, vertices=False)
                if driver.wants_vertices:
                    resolved = (frame.activations, frame.jaw) if driver.wants_activations else self.pipeline.activations()
            except Exception as exc:  # noqa: BLE001 - a bad value must never end the take
                frame = self._failed_frame(exc, deadline, last_frame)
            if self._writer is not None:
                self._writer.write_record("frame", k=self._k, t_ns=self._frame_t)
        if resolved is not None:
            try:
                frame.vertices = self.pipeline.vertices(resolved)
            except Exception as exc:  # noqa: BLE001
                frame = self._failed_frame(exc, deadline, last_frame)
        dropped = self._buffer.dropped_total
        if dropped != self._dropped_logged:
            if self._dropped_logged == 0:
                log.warning("input flood: the event buffer is full (%d events); newer events are dropped "
                            "and counted", self._buffer.capacity)
            self._dropped_logged = dropped
            if self._writer is not None:
                with self._lock:
                    self._writer.write_record("input_dropped", t_ns=deadline, devices=dict(self._buffer.dropped))
        return frame, due

    def _failed_frame(self, exc: BaseException, deadline: int, last_frame):
        self._pipeline_error(exc)
        if last_frame is not None:
            import dataclasses

            return dataclasses.replace(last_frame, k=self._k, t_ns=deadline)
        from fas_control.outputs import Frame

        return Frame(self._k, deadline, vertices=self.pipeline.face.vertices if self._driver.wants_vertices else None)

    def run(self, duration_s: float | None = None) -> LiveSummary:
        """Run until stop_event is set (Ctrl-C, SIGTERM, a window closed) or for duration_s seconds."""
        from fas_control.outputs.driver import FrameDriver

        from .priority import restore, show_priority

        switch_interval = sys.getswitchinterval()
        sys.setswitchinterval(SWITCH_INTERVAL_S)  # a busy render thread hands the GIL over within 0.1 ms, not 5
        self._t0 = time.monotonic_ns()
        if self.record_path is not None:
            self._start_log(self.record_path)
        # render None: GL only when a sink wants an image; True: always (timing a render); False: never
        sinks = [o for o in self.outputs if self.render is not False or "image" not in getattr(o, "needs", {"image"})]
        if self.render and not any("image" in getattr(o, "needs", {"image"}) for o in sinks):
            from fas_control.outputs.base import Output

            sinks.append(Output())  # renders and drops the picture
        driver = self._driver = FrameDriver(self.pipeline.face, sinks + self.actuators, self.size, stats=self.stats,
                                            want_vertices=bool(self.frame_taps), errors=self.output_errors,
                                            renderer_options=_moving_options(self.pipeline), show_priority=True)
        own_nice = show_priority()  # the frame loop, and the readers it starts, run ahead of a browser (live/priority.py)
        driver.on_idle(self._frame_wake.set)  # an early start may go once the renderer is free
        if self.actuators:
            from .servo import ServoThread

            self._servo = ServoThread(self, self.servo_hz)
        gc.collect()
        gc.freeze()  # what exists now (face, renderer, pipeline) is never scanned again: a full collection
        for alias, reader in self.readers.items():  # in the take takes well under a millisecond, not 50-150 ms
            reader.start(self._emit)
        period_ns = 1e9 / self.fps
        t0 = self._t0 = time.monotonic_ns()
        if self.timeline is not None:
            self.timeline.start(t0)  # the soundtrack starts with frame 0
        if self._writer is not None:
            self._writer.write_record("start", t_ns=t0 if self.timeline is None else self.timeline.stamp(t0), fps=self.fps)
        if self.actuators:
            with self._lock:
                self._actuate(t0, "arm" if self.arm else "step")
            self._servo.start(t0)
        end_ns = None if duration_s is None else t0 + int(duration_s * 1e9)
        next_status = t0 + int(self.status_every * 1e9)
        k = 0
        frame = None
        try:
            while not self.stop_event.is_set():
                deadline = frame_time(t0, k, self.fps)
                if end_ns is not None and deadline > end_ns:
                    break
                now = time.monotonic_ns()
                if now < deadline:
                    start = self._wait_for_frame(deadline, driver, frame_time(t0, k - 1, self.fps) if k else None)
                    if start is None:
                        break
                    if start < deadline:  # early start: this frame moves ahead within its slot; the
                        deadline = start  # grid stays, so the rate never exceeds fps (issue 15.8)
                elif now - deadline > period_ns:  # late by more than a frame: skip, never pile up
                    missed = int((now - deadline) // period_ns)
                    self.stats.frames_missed(missed)
                    k += missed
                    deadline = frame_time(t0, k, self.fps)
                self._k = k
                self._frame_t = deadline if self.timeline is None else self.timeline.stamp(deadline)
                frame, due = self._compute(deadline, frame)
                self.stats.frame_computed()
                for tap in self.frame_taps:
                    tap(k, deadline, frame.vertices)
                driver.push(frame, arrivals=[e.t_ns for e in due])
                k += 1
                if self.status_stream is not None and time.monotonic_ns() >= next_status:
                    next_status += int(self.status_every * 1e9)
                    self._print_status(final=False)
                if driver.closed:  # a window was closed
                    break
        finally:
            self.stop_event.set()  # the take is stopping (a shutdown watchdog starts its clock)
            self._frame_wake.set()
            for reader in self.readers.values():
                reader.stop()
            if self._servo is not None:
                self._servo.stop()
            try:
                self._apply(self._drain(2**63 - 1))  # what arrived before the stop is kept
            except Exception as exc:  # noqa: BLE001 - the log still closes
                log.error("after the last frame: %s: %s", type(exc).__name__, exc)
            try:
                self._park()
            finally:
                try:
                    driver.close()
                finally:
                    self._stop_log()
                    for out in self.outputs:
                        if all(out is not sink for sink in sinks):
                            try:
                                out.close()
                            except Exception as exc:  # noqa: BLE001 - e.g. a video that cannot be finished
                                output_failed(out, exc, self.output_errors)
                    if self.status_stream is not None:
                        self._print_status(final=True)
                    sys.setswitchinterval(switch_interval)
                    gc.unfreeze()
                    restore(own_nice)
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
        """Rewrite one line on a terminal; one line per second into a file or pipe. Log lines, device
        reasons and feedback go above it as whole lines (live/console.py)."""
        from .console import LiveConsole

        if getattr(self, "_console", None) is None:
            self._console = LiveConsole(self.status_stream).attach()
        self._console.watch(self.readers.values(), getattr(self.pipeline, "engine", None))
        self._console.status(self.status_line(), final)
        if final:
            self._console.detach()
            self._console = None

    def status_line(self) -> str:
        line = status_line(self.stats, [r.status() for r in self.readers.values()])
        faults = self.faults()
        extra = [f"{name.replace('_', ' ')} {faults[name]}" for name in ("input_dropped", "non_finite_dropped",
                                                                          "pipeline_errors") if faults[name]]
        return " | ".join([line, *extra])

    def status(self) -> dict:
        status = {**self.stats.as_dict(), "devices": {a: vars(r.status()) for a, r in self.readers.items()}}
        if self.actuators:
            status["actuators"] = [a.status() for a in self.actuators]
        return status


def _moving_options(pipeline) -> dict:
    """Renderer options naming the skin vertices the rig can move (render/split.py), worked out on
    the render thread only if something renders: the renderer redraws just those each frame."""
    from functools import partial

    from fas_control.render.split import movable_vertices

    return {"moving": partial(movable_vertices, pipeline.deformer)}
