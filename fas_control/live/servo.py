"""The servo thread: actuator commands at input events and on their own steady grid, never behind a frame.

An input event is applied (under the session's lock, so the take log keeps the order a replay needs)
and the actuators stepped at once: on the reader's own thread where that thread runs real-time (one
hand-over of the interpreter lock fewer), else on the servo thread, which it wakes. Between events
the servo thread sends servo frames on the bank's grid (default 50 Hz). The frame loop and the
render thread never hold it up for longer than their short sections under the lock."""
from __future__ import annotations

import logging
import os
import threading
import time

log = logging.getLogger("fas_control.live")
OUTPUT_NICE = -10  # the servo thread asks for this nice value; without the right to, it keeps its own
OUTPUT_RT_PRIORITY = 10  # or, where allowed, this SCHED_FIFO priority (as JACK's clients run): it preempts the renderer
READER_RT_PRIORITY = 9  # the input readers' threads, with actuators: just below the servo thread they wake


def raise_priority(nice: int = OUTPUT_NICE, realtime: bool = False, rt_priority: int = OUTPUT_RT_PRIORITY) -> bool:
    """Give the calling thread a higher CPU priority where the system allows it: SCHED_FIFO at
    `rt_priority` when `realtime` (unless FAS_CONTROL_RT=0), else (or without the right to) a lower
    nice value. A thread that already runs real-time (a JACK client's) keeps its own policy.

    Why real-time: on a busy machine (llvmpipe's raster threads on every core), a woken thread at
    nice -10 still waited up to 4-8 ms for a core (EEVDF lets the running task finish its slice,
    seen at the next 4 ms tick); a SCHED_FIFO thread gets one at once."""
    if not hasattr(os, "setpriority"):
        return False
    tid = threading.get_native_id()
    if hasattr(os, "sched_getscheduler") and os.sched_getscheduler(tid) in (os.SCHED_FIFO, os.SCHED_RR):
        return True
    if realtime and os.environ.get("FAS_CONTROL_RT", "1") != "0" and hasattr(os, "sched_setscheduler"):
        try:  # a real-time thread that only ever runs for a few hundred microseconds at a time
            os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(rt_priority))
            return True
        except OSError:  # no CAP_SYS_NICE / RLIMIT_RTPRIO: try a nice value instead
            pass
    try:  # Linux: a thread is a task with its own nice value
        if os.getpriority(os.PRIO_PROCESS, tid) > nice:
            os.setpriority(os.PRIO_PROCESS, tid, nice)
        return True
    except OSError:  # no CAP_SYS_NICE and no RLIMIT_NICE for it: normal priority
        return False


def runs_realtime() -> bool:
    """Whether the calling thread runs SCHED_FIFO or SCHED_RR."""
    if not hasattr(os, "sched_getscheduler"):
        return False
    return os.sched_getscheduler(threading.get_native_id()) in (os.SCHED_FIFO, os.SCHED_RR)


def is_reader_thread() -> bool:
    """A device reader's own thread (`reader:ALIAS`) or one a C library started and calls us on (a MIDI
    stack's callback thread), not a Python thread with other work (the stage's event loop)."""
    thread = threading.current_thread()
    return thread.name.startswith("reader:") or isinstance(thread, getattr(threading, "_DummyThread", ()))


def raise_reader_priority() -> bool:
    """An input reader's thread, with actuators (input to servo command is one path): SCHED_FIFO
    just below the servo thread where allowed, else nice -10. Its work per wake is short: a read, a
    parse, an emit; a flood of events is bounded by the device's own rate."""
    return raise_priority(realtime=True, rt_priority=READER_RT_PRIORITY)


class ServoThread:
    """Runs `session._servo_events()` when input arrives (`on_event`: on a reader's real-time thread, else
    here after `wake`) and `session._servo_tick(t)` on the grid."""

    def __init__(self, session, rate_hz: float, priority: bool = True):
        self.session, self.period_ns = session, int(1e9 / rate_hz)
        self.priority = priority
        self.next_tick: int | None = None
        self.raised = False
        self._stop = threading.Event()
        self._wake = threading.Event()
        self._thread = threading.Thread(target=self._run, name="fas-servo", daemon=True)
        self._failures: set[str] = set()
        self._steps_here: dict[int, bool] = {}  # thread ident -> it steps the actuators itself (on_event)

    def start(self, t0: int) -> None:
        self.next_tick = t0 + self.period_ns
        self._thread.start()

    def wake(self) -> None:
        """An input event arrived (any thread)."""
        self._wake.set()

    def on_event(self) -> None:
        """An input event was buffered (the readers' thread): step the actuators here if this is a
        device reader's own thread (`reader:ALIAS`) that runs real-time by our doing, else wake the
        servo thread. A reader's thread is raised at its first event (SCHED_FIFO 9 where allowed); a
        thread already real-time (JACK's) keeps its own priority."""
        here = self._steps_here.get(threading.get_ident())
        if here is None:
            here = self._steps_here[threading.get_ident()] = self._adopt_thread()
        if here and self._thread.is_alive() and not self._stop.is_set():
            try:
                self.session._servo_events()
            except Exception as exc:  # noqa: BLE001 - a reader never stops because of an actuator
                self._failed(exc)
        else:
            self._wake.set()

    def _adopt_thread(self) -> bool:
        if not self.priority or threading.current_thread() is threading.main_thread():
            return False
        if not is_reader_thread():
            raise_priority()  # e.g. the stage's event loop: nice -10, no real-time
            return False
        already = runs_realtime()
        raise_reader_priority()
        # a MIDI stack's callback thread is raised too but only wakes us: no step inside JACK's process callback
        own = threading.current_thread().name.startswith("reader:")
        return own and not already and runs_realtime()

    def _failed(self, exc: BaseException) -> None:
        message = f"{type(exc).__name__}: {exc}"
        if message not in self._failures:
            self._failures.add(message)
            log.error("servo thread: %s (the actuators go on)", message)

    def _run(self) -> None:
        if self.priority:
            self.raised = raise_priority(realtime=True)  # it runs a few hundred microseconds at a time
        session = self.session
        while not self._stop.is_set():
            try:
                now = time.monotonic_ns()
                if now >= self.next_tick:
                    t = self.next_tick
                    self.next_tick = t + self.period_ns if now - t < self.period_ns else now + self.period_ns
                    session._servo_tick(t)  # late: the grid moves on, frames never pile up
                    continue
                self._wake.clear()  # cleared before taking: an event that comes meanwhile wakes the wait at once
                session._servo_events()
                self._wake.wait((self.next_tick - now) / 1e9)
            except Exception as exc:  # noqa: BLE001 - the servos keep their grid whatever one step did
                self._failed(exc)

    def stop(self, timeout: float = 5.0) -> None:
        self._stop.set()
        self._wake.set()
        if self._thread.is_alive() and self._thread is not threading.current_thread():
            self._thread.join(timeout)
