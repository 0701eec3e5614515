"""Pure parsers for the serial protocols (docs/protocols.md): text lines and COBS frames.

Each parser is fed raw bytes as they arrive (`feed(data, t_ns) -> list[ControlEvent]`) and keeps
`counters` (bad-input kind -> count). No I/O happens here, so the parsers can be fuzzed.
"""
from __future__ import annotations

import binascii
import logging
import re
import struct
import time
from collections import Counter

from cobs import cobs

from fas_control.events import ABS, ControlEvent

LOG = logging.getLogger("fas_control.devices")

MAX_LINE = 256  # bytes; a longer text line is "overlong" and skipped up to its newline
COBS_VERSION = 1
MAX_CHANNELS = 255
MAX_FRAME = 3 + 3 * MAX_CHANNELS + 2  # decoded bytes of the largest valid frame
MAX_ENCODED_FRAME = MAX_FRAME + MAX_FRAME // 254 + 1  # COBS adds one byte per 254, at least one

_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_.\-]*\Z")
_SEPARATORS = re.compile(r"[\s,;]+")
_PRINTABLE = re.compile(rb"[\x20-\x7e\t]*\Z")


def crc16_ccitt_false(data: bytes) -> int:
    """CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection, no xor-out)."""
    return binascii.crc_hqx(data, 0xFFFF)


def normaliser(lo: float, hi: float, bipolar: bool = False):
    """A function raw -> 0..1 (or -1..1 when bipolar) for the range lo..hi."""
    span = float(hi - lo) or 1.0
    if bipolar:
        return lambda raw: 2.0 * (raw - lo) / span - 1.0
    return lambda raw: (raw - lo) / span


class BadInputLog:
    """Logs bad input on logger "fas_control.devices", at most one line per second per kind."""

    def __init__(self, device: str, interval_s: float = 1.0):
        self.device, self.interval_ns = device, int(interval_s * 1e9)
        self._last: dict[str, int] = {}
        self._suppressed: Counter = Counter()

    def report(self, kind: str, detail: str) -> None:
        now = time.monotonic_ns()
        last = self._last.get(kind)
        if last is not None and now - last < self.interval_ns:
            self._suppressed[kind] += 1
            return
        more = self._suppressed.pop(kind, 0)
        self._last[kind] = now
        LOG.warning("%s: %s: %s%s", self.device, kind, detail, f" (+{more} more since last report)" if more else "")


MAX_CONTROLS = 4096  # distinct control names a parser remembers the last value of


class _Parser:
    """Shared bits: the device alias, per-control last raw values (events on change), counters."""

    def __init__(self, device: str, lo: float, hi: float, bipolar=frozenset(), on_bad=None):
        if hi <= lo:
            raise ValueError(f"range {lo}..{hi}: max must be above min")
        self.device, self.lo, self.hi = device, lo, hi
        self.counters: Counter = Counter()
        self._last: dict[str, float] = {}
        self._unipolar = normaliser(lo, hi)
        self._bipolar_norm = normaliser(lo, hi, bipolar=True)
        self._bipolar = frozenset(bipolar)
        self._on_bad = on_bad

    def _bad(self, kind: str, detail: str, n: int = 1) -> None:
        self.counters[kind] += n
        if self._on_bad is not None:
            self._on_bad(kind, detail, n)

    def _event(self, t_ns: int, control: str, raw, out: list) -> None:
        if self._last.get(control) == raw:
            return
        if len(self._last) >= MAX_CONTROLS and control not in self._last:
            self._last.clear()  # a box inventing names cannot grow memory (a repeat may pass once more)
        self._last[control] = raw
        norm = self._bipolar_norm if control in self._bipolar else self._unipolar
        out.append(ControlEvent(t_ns, self.device, control, raw, norm(raw), ABS))

    def reset(self) -> None:
        """Forget partial input and last values (after the device was lost and found again)."""
        self._last.clear()


class TextLineParser(_Parser):
    """One sample a line: `pot0=512 pot1=1023`, or CSV rows after a header line `pot0,pot1`.

    `fields` names the CSV columns up front (for a board whose header line was missed).
    """

    def __init__(self, device: str, lo: float = 0, hi: float = 1023, fields=None, bipolar=frozenset(),
                 max_line: int = MAX_LINE, on_bad=None):
        super().__init__(device, lo, hi, bipolar, on_bad)
        self.header: list[str] | None = list(fields) if fields else None
        self.max_line = max_line
        self._buf = bytearray()
        self._skipping = False  # inside an over-long line, dropping bytes up to the next newline

    def reset(self) -> None:
        super().reset()
        self._buf.clear()
        self._skipping = False

    def feed(self, data: bytes, t_ns: int) -> list[ControlEvent]:
        """Bytes as they arrived at t_ns -> the events of every complete line."""
        out: list[ControlEvent] = []
        start = 0
        while True:
            nl = data.find(b"\n", start)
            chunk = data[start:] if nl < 0 else data[start:nl]
            if self._skipping:
                if nl >= 0:
                    self._skipping = False
            elif len(self._buf) + len(chunk) > self.max_line:
                self._bad("overlong", f"line longer than {self.max_line} bytes")
                self._buf.clear()
                self._skipping = nl < 0
            elif nl < 0:
                self._buf += chunk
            else:
                line = bytes(self._buf + chunk) if self._buf else bytes(chunk)
                self._buf.clear()
                self._parse_line(line, t_ns, out)
            if nl < 0:
                return out
            start = nl + 1

    def _parse_line(self, line: bytes, t_ns: int, out: list) -> None:
        line = line.rstrip(b"\r")
        if not _PRINTABLE.match(line):
            self._bad("garbage", f"non-text bytes in line {line[:40]!r}")
            return
        text = line.decode("ascii").strip()
        if not text or text.startswith("#"):
            return
        tokens = [t for t in _SEPARATORS.split(text) if t]
        if "=" in text:
            pairs = [t.partition("=") for t in tokens]
            if any(not sep or not _NAME.match(name) for name, sep, _ in pairs):
                self._bad("bad_line", f"expected name=value pairs: {text[:60]!r}")
                return
            samples = [(name, value) for name, _, value in pairs]
        elif all(_NAME.match(t) for t in tokens):
            self.header = tokens
            return
        elif self.header is None:
            self._bad("bad_line", f"values before a header line: {text[:60]!r}")
            return
        elif len(tokens) != len(self.header):
            self._bad("bad_line", f"{len(tokens)} values for {len(self.header)} header fields: {text[:60]!r}")
            return
        else:
            samples = list(zip(self.header, tokens))
        values = []
        for name, token in samples:
            if "_" in token:  # int() and float() would read 1_000 as 1000; a device never sends that
                self._bad("bad_line", f"{name}: not a number: {token[:20]!r}")
                return
            try:
                raw = int(token)
            except ValueError:
                try:
                    raw = float(token)
                except ValueError:
                    self._bad("bad_line", f"{name}: not a number: {token[:20]!r}")
                    return
            values.append((name, raw))
        for name, raw in values:
            if not (self.lo <= raw <= self.hi):  # also rejects nan
                self._bad("out_of_range", f"{name}={raw} outside {self.lo}..{self.hi}")
                continue
            self._event(t_ns, name, raw, out)


def encode_cobs_frame(seq: int, samples: list[tuple[int, int]], version: int = COBS_VERSION) -> bytes:
    """A binary-protocol frame ready for the wire: COBS(payload + CRC) + b"\\0" (what the firmware sends)."""
    payload = struct.pack("<BBB", version, seq & 0xFF, len(samples))
    payload += b"".join(struct.pack("<BH", ch, value) for ch, value in samples)
    payload += struct.pack("<H", crc16_ccitt_false(payload))
    return cobs.encode(payload) + b"\x00"


class CobsFrameParser(_Parser):
    """COBS-framed packets `[ver][seq][count][count x (ch, u16 LE)][CRC-16 LE]`, 0x00-delimited.

    A corrupt frame (COBS, length, CRC) is skipped and counted; a sequence gap counts "dropped" frames.
    """

    def __init__(self, device: str, lo: float = 0, hi: float = 1023, bipolar=frozenset(), on_bad=None):
        super().__init__(device, lo, hi, bipolar, on_bad)
        self._buf = bytearray()
        self._skipping = False
        self._seq: int | None = None
        self.frames = 0

    def reset(self) -> None:
        super().reset()
        self._buf.clear()
        self._skipping = False
        self._seq = None

    def feed(self, data: bytes, t_ns: int) -> list[ControlEvent]:
        """Bytes as they arrived at t_ns -> the events of every complete valid frame."""
        out: list[ControlEvent] = []
        parts = data.split(b"\x00")
        for i, part in enumerate(parts):
            last = i == len(parts) - 1
            if self._skipping:
                if not last:
                    self._skipping = False
                continue
            if len(self._buf) + len(part) > MAX_ENCODED_FRAME:
                self._bad("overlong", f"no frame delimiter within {MAX_ENCODED_FRAME} bytes")
                self._buf.clear()
                self._skipping = last
                continue
            if last:
                self._buf += part
                break
            frame = bytes(self._buf + part) if self._buf else part
            self._buf.clear()
            if frame:
                self._decode(frame, t_ns, out)
        return out

    def _decode(self, frame: bytes, t_ns: int, out: list) -> None:
        try:
            payload = cobs.decode(frame)
        except cobs.DecodeError as exc:
            self._bad("garbage", f"not a COBS frame ({exc})")
            return
        if len(payload) < 5:
            self._bad("truncated", f"frame of {len(payload)} bytes, at least 5 expected")
            return
        version, seq, count = payload[0], payload[1], payload[2]
        expected = 3 + 3 * count + 2
        if len(payload) != expected:
            kind = "truncated" if len(payload) < expected else "garbage"
            self._bad(kind, f"frame of {len(payload)} bytes, {expected} expected for {count} channels")
            return
        (crc,) = struct.unpack_from("<H", payload, expected - 2)
        if crc != crc16_ccitt_false(payload[:-2]):
            self._bad("crc", f"CRC mismatch in frame seq {seq}")
            return
        if version != COBS_VERSION:
            self._bad("bad_version", f"protocol version {version}, expected {COBS_VERSION}")
            return
        if self._seq is not None:
            gap = (seq - self._seq - 1) & 0xFF
            if gap:
                self._bad("dropped", f"{gap} frames lost (sequence {self._seq} -> {seq})", gap)
        self._seq = seq
        self.frames += 1
        for ch, value in struct.iter_unpack("<BH", payload[3:expected - 2]):
            if not (self.lo <= value <= self.hi):
                self._bad("out_of_range", f"ch{ch}={value} outside {self.lo}..{self.hi}")
                continue
            self._event(t_ns, f"ch{ch}", value, out)


class Backoff:
    """Retry delays that double from `first` up to `cap` seconds (cap <= 0.5 s keeps resumption under 1 s)."""

    def __init__(self, first: float = 0.05, cap: float = 0.5):
        self.first, self.cap, self.delay = first, cap, first

    def next(self) -> float:
        delay, self.delay = self.delay, min(self.delay * 2, self.cap)
        return delay

    def reset(self) -> None:
        self.delay = self.first


class ReaderSupport:
    """Mixin for DeviceReader subclasses: bad-input counting with rate-limited logging."""

    def _init_support(self) -> None:
        self._bad_log = BadInputLog(self.alias)

    def _on_bad(self, kind: str, detail: str, n: int = 1) -> None:
        self._count(kind, n)
        self._bad_log.report(kind, detail)
