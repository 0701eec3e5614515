"""CPU priority of the show's own threads: the frame loop, the renderer (with the raster threads
Mesa starts from it) and the input readers run ahead of whatever else shares the machine (a browser
showing the stage, a video player), as an audio program's threads do. Where the system gives no
right to it (no CAP_SYS_NICE, no RLIMIT_NICE: docs/live.md) every thread keeps its own priority;
`FAS_CONTROL_PRIORITY=0` turns it off."""
from __future__ import annotations

import os
import threading

SHOW_NICE = -10  # nice value of the frame loop, the render thread and the readers during a take


def enabled() -> bool:
    return os.environ.get("FAS_CONTROL_PRIORITY", "1") != "0" and hasattr(os, "setpriority")


def set_thread_nice(nice: int) -> int | None:
    """Set the calling thread's nice value (Linux: a thread is a task of its own; threads it starts
    inherit it). Returns the value it had, or None when it was left alone (not allowed)."""
    tid = threading.get_native_id()
    try:
        before = os.getpriority(os.PRIO_PROCESS, tid)
        if before != nice:
            os.setpriority(os.PRIO_PROCESS, tid, nice)
        return before
    except OSError:  # no right to a lower nice value: keep the thread's own
        return None


def show_priority() -> int | None:
    """Raise the calling thread to the show's priority (never lower it); the old value, or None."""
    if not enabled():
        return None
    try:
        if os.getpriority(os.PRIO_PROCESS, threading.get_native_id()) <= SHOW_NICE:
            return None
    except OSError:
        return None
    return set_thread_nice(SHOW_NICE)


def restore(before: int | None) -> None:
    """Give the calling thread back the nice value show_priority returned (None: nothing to do)."""
    if before is not None:
        set_thread_nice(before)
