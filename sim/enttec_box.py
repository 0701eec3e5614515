"""An Enttec DMX USB Pro twin on a real pty: decodes widget messages and keeps every DMX frame it got."""
from __future__ import annotations

import threading

from .pty_device import PtyDevice

START, END, SEND_DMX = 0x7E, 0xE7, 6


class EnttecBox(PtyDevice):
    """`frames`: [(t_ns, 512 slot levels as bytes)] from Send DMX messages; `errors`: malformed messages."""

    def __init__(self):
        self._buf = bytearray()
        self.frames: list[tuple[int, bytes]] = []
        self.errors = 0
        self.lock = threading.Lock()
        super().__init__("ttyDMX")

    def on_bytes(self, data: bytes, t_ns: int) -> None:
        with self.lock:
            self._buf += data
            while self._buf:
                if self._buf[0] != START:
                    self.errors += 1
                    del self._buf[0]
                    continue
                if len(self._buf) < 4:
                    return
                label, n = self._buf[1], self._buf[2] | self._buf[3] << 8
                if len(self._buf) < 5 + n:
                    return
                body, end = bytes(self._buf[4:4 + n]), self._buf[4 + n]
                del self._buf[:5 + n]
                if end != END:
                    self.errors += 1
                elif label == SEND_DMX and body[:1] == b"\x00":
                    self.frames.append((t_ns, (body[1:] + bytes(512))[:512]))
