"""A serial device twin's side of a real pseudo-terminal: a stable link to the slave (like udev's
/dev/serial/by-id), a reader thread that hands the bytes the host wrote to `on_bytes`, unplug/replug."""
from __future__ import annotations

import os
import select
import shutil
import tempfile
import threading
import time

from .pty_link import plug_pty, unplug_pty


class PtyDevice:
    """Subclasses implement `on_bytes(data, t_ns)` and may `reply(data)`."""

    def __init__(self, name: str = "ttySIM0"):
        self._dir = tempfile.mkdtemp(prefix="fas-twin-")
        self.path = os.path.join(self._dir, name)
        self.master: int | None = None
        self._slave: int | None = None
        self.plugged = False
        self._lock = threading.RLock()
        self._stop = threading.Event()
        self.replug()
        self._thread = threading.Thread(target=self._read_loop, name=f"twin:{type(self).__name__}", daemon=True)
        self._thread.start()

    def replug(self) -> None:
        with self._lock:
            if self.plugged:
                return
            self.master, self._slave = plug_pty(self.path, raw_master=True)
            self.plugged = True

    def unplug(self) -> None:
        """Pull the cable: the link disappears and the host's port fails."""
        with self._lock:
            if not self.plugged:
                return
            self.plugged = False
            unplug_pty(self.path, self.master, self._slave)
            self.master = self._slave = None

    def reply(self, data: bytes) -> None:
        with self._lock:
            if self.plugged:
                os.write(self.master, data)

    def _read_loop(self) -> None:
        while not self._stop.is_set():
            fd = self.master
            if fd is None:
                time.sleep(0.005)
                self.idle(time.monotonic_ns())
                continue
            try:
                ready, _, _ = select.select([fd], [], [], 0.005)
                data = os.read(fd, 4096) if ready else b""
            except OSError:  # unplugged under us, or the host closed its side
                data = b""
                time.sleep(0.002)
            now = time.monotonic_ns()
            if data:
                self.on_bytes(data, now)
            self.idle(now)

    def on_bytes(self, data: bytes, t_ns: int) -> None:
        raise NotImplementedError

    def idle(self, t_ns: int) -> None:
        """Called after each read or timeout (about every 5 ms): simulate what the device does meanwhile."""

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2)
        self.unplug()
        shutil.rmtree(self._dir, ignore_errors=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
