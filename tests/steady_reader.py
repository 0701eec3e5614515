"""A test's input device: a box sending one new pot value every `period` seconds on its own thread."""
from __future__ import annotations

import os
import threading
import time

from fas_control.devices.base import DeviceStatus
from fas_control.events import ControlEvent


class SteadyReader:
    """The DeviceReader interface (start/stop/status); `thread_nice` is its thread's nice value."""

    alias, spec = "box", "steady:test"

    def __init__(self, period: float = 0.025):
        self.period, self.thread_nice = period, None
        self._stop = threading.Event()

    def start(self, emit):
        def run():
            self.thread_nice = os.getpriority(os.PRIO_PROCESS, threading.get_native_id())
            i = 0
            while not self._stop.wait(self.period):
                emit(ControlEvent(time.monotonic_ns(), "box", "pot0", i, (i % 100) / 100))
                i += 1

        threading.Thread(target=run, daemon=True).start()

    def stop(self):
        self._stop.set()

    def status(self):
        return DeviceStatus(self.alias, self.spec, "connected", 0)
