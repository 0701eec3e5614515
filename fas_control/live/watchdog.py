"""The shutdown watchdog (issue 15.10): once a take starts to stop, a clean shutdown gets `timeout`
seconds; past that every thread's stack is dumped (faulthandler) and the process exits, so a hang
leaves evidence instead of a stuck show."""
from __future__ import annotations

import faulthandler
import os
import sys
import threading

EXIT_HUNG = 3
SHUTDOWN_TIMEOUT_S = 5.0


class ShutdownWatchdog:
    """Watches `stop_event`: `timeout` seconds after it is set, dumps all stacks to `stream` and
    calls os._exit(EXIT_HUNG), unless `finished()` was called first. A daemon thread; no signals."""

    def __init__(self, stop_event: threading.Event, timeout: float = SHUTDOWN_TIMEOUT_S, stream=None):
        self.stop_event, self.timeout = stop_event, float(timeout)
        self.stream = stream if stream is not None else sys.stderr
        self._finished = threading.Event()
        self._thread = threading.Thread(target=self._watch, name="shutdown-watchdog", daemon=True)
        self._thread.start()

    def finished(self) -> None:
        """The shutdown completed (or the process goes on with other work): stand down."""
        self._finished.set()
        self.stop_event.set()  # wakes the watch thread so it can end

    def _watch(self) -> None:
        self.stop_event.wait()
        if self._finished.wait(self.timeout):
            return
        try:
            print(f"fas-control: error: the shutdown did not finish within {self.timeout:g} s; "
                  f"every thread's stack follows, then the program exits", file=self.stream, flush=True)
            faulthandler.dump_traceback(file=self.stream, all_threads=True)
            self.stream.flush()
        finally:
            os._exit(EXIT_HUNG)
