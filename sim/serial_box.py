"""A simulated serial microcontroller behind a real pseudo-terminal.

The box writes the text or COBS protocol into a pty master; the reader opens the slave through a
stable symlink (`/tmp/fas-sim-XXXX/ttySIM0`, the way udev's /dev/serial/by-id links behave).
Unplug closes the pty and removes the link; replug makes a new pty and re-points the link.
"""
from __future__ import annotations

import os
import shutil
import tempfile

import numpy as np

from fas_control.devices.protocols import encode_cobs_frame

from .gestures import Flood, Garbage
from .pty_link import plug_pty, unplug_pty
from .scripts import BadReport, ScriptedBox


class SerialBox(ScriptedBox):
    """Six pots (by default) sent `rate_hz` times a second as text (`pot0=512 ...`), CSV or COBS."""

    def __init__(self, protocol: str = "text", script="idle", rate_hz: float = 100.0,
                 n_axes: int = 6, max_raw: int = 1023, csv: bool = False, names=None):
        super().__init__(script, rate_hz)
        if protocol not in ("text", "cobs"):
            raise ValueError(f"protocol {protocol!r}: expected text or cobs")
        self.protocol, self.n_axes, self.max_raw, self.csv = protocol, n_axes, max_raw, csv
        self.names = list(names) if names else [f"pot{i}" for i in range(n_axes)]
        # the script speaks of the controls by the ids the reader will report
        self.axis_names = self.names if protocol == "text" else [f"ch{i}" for i in range(n_axes)]
        self._dir = tempfile.mkdtemp(prefix="fas-sim-")
        self.path = os.path.join(self._dir, "ttySIM0")
        self.master: int | None = None
        self._slave: int | None = None
        self.seq = 0
        self.overruns = 0  # bytes the pty would not take (nobody reading): lost, as on a real UART
        self.plugged = False
        self.replug()

    # --- the cable ----------------------------------------------------------------------
    def replug(self) -> None:
        """Plug in: a new pty, the stable link pointed at its slave, and a CSV header if in CSV mode."""
        with self._lock:
            if self.plugged:
                return
            self.master, self._slave = plug_pty(self.path, blocking=False)
            self.plugged = True
            if self.protocol == "cobs":
                self.write(b"\x00")  # resynchronise the reader's framing
            elif self.csv:
                self.write(self.header())

    def unplug(self) -> None:
        """Pull the cable: the link disappears and the reader's port fails."""
        with self._lock:
            if not self.plugged:
                return
            self.plugged = False
            unplug_pty(self.path, self.master, self._slave)
            self.master = self._slave = None

    def close(self) -> None:
        self.unplug()
        shutil.rmtree(self._dir, ignore_errors=True)

    # --- the wire -----------------------------------------------------------------------
    def write(self, data: bytes) -> int:
        """Raw bytes onto the wire (dropped while unplugged or while the pty buffer is full)."""
        with self._lock:
            if not self.plugged:
                return 0
            try:
                n = os.write(self.master, data)
            except BlockingIOError:
                n = 0
            except OSError:
                return 0
            self.overruns += len(data) - n
            return n

    def encode(self, raw: list[int]) -> bytes:
        """One sample in the box's protocol."""
        if self.protocol == "cobs":
            frame = encode_cobs_frame(self.seq, list(enumerate(raw)))
            self.seq = (self.seq + 1) & 0xFF
            return frame
        if self.csv:
            return (",".join(map(str, raw)) + "\n").encode()
        return (" ".join(f"{n}={v}" for n, v in zip(self.names, raw)) + "\n").encode()

    def send_raw(self, raw: list[int]) -> None:
        if self.csv and self.samples_sent % max(1, int(self.rate_hz)) == 0:
            self.write(self.header())  # once a second, so a reader that joins mid-stream learns the columns
        self.write(self.encode(raw))

    def header(self) -> bytes:
        return (",".join(self.names) + "\n").encode()

    def send_state(self, axes: np.ndarray, buttons: np.ndarray) -> None:
        self.send_raw(np.rint(axes * self.max_raw).astype(int).tolist())

    def skip_sample(self) -> None:
        self.seq = (self.seq + 1) & 0xFF  # the board sent it; the wire lost it

    def fault(self, action) -> None:
        """Inject a fault: "unplug", "replug", Garbage, Flood, BadReport (a malformed line or frame)."""
        if action == "unplug":
            self.unplug()
        elif action == "replug":
            self.replug()
        elif isinstance(action, Garbage):
            junk = np.random.default_rng(action.seed).integers(0, 256, action.nbytes, dtype=np.uint8).tobytes()
            self.write(junk + (b"\x00" if self.protocol == "cobs" else b"\n"))
        elif isinstance(action, Flood):
            ch = self.axis_names.index(action.control) if action.control in self.axis_names else 0
            for i in range(action.count):
                raw = [self.max_raw // 2] * self.n_axes
                raw[ch] = i % (self.max_raw + 1)
                self.send_raw(raw)
        elif isinstance(action, BadReport):
            self.write(b"pot0=\n" if self.protocol == "text" else b"\x02\x01\x00")
