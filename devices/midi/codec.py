"""MIDI byte codecs: running-status framing (with bad-input accounting), relative encoders, bipolar values."""
from __future__ import annotations

from typing import Iterable

ENCODINGS = ("twos_complement", "binary_offset", "sign_magnitude")


def decode_relative(raw: int, encoding: str) -> int:
    """A relative encoder's 7-bit CC value -> signed step count."""
    if encoding == "twos_complement":  # 1..63 up, 127..65 = -1..-63, 64 = -64
        return raw - 128 if raw >= 64 else raw
    if encoding == "binary_offset":  # 64 = no change, 65 = +1, 63 = -1
        return raw - 64
    if encoding == "sign_magnitude":  # bit 6 is the sign: 1..63 up, 65..127 = -1..-63
        return -(raw & 0x3F) if raw & 0x40 else raw
    raise ValueError(f"unknown relative encoding {encoding!r} (one of {', '.join(ENCODINGS)})")


def encode_relative(steps: int, encoding: str) -> int:
    """Signed step count (clipped to what one message carries) -> 7-bit CC value."""
    if encoding == "twos_complement":
        return max(-64, min(63, steps)) & 0x7F
    if encoding == "binary_offset":
        return max(-64, min(63, steps)) + 64
    if encoding == "sign_magnitude":
        steps = max(-63, min(63, steps))
        return (0x40 | -steps) if steps < 0 else steps
    raise ValueError(f"unknown relative encoding {encoding!r} (one of {', '.join(ENCODINGS)})")


def bipolar(raw: int, bits: int) -> float:
    """An n-bit value around its centre -> -1..1 (centre 0, ends exactly -1 and +1)."""
    centre = 1 << (bits - 1)
    return (raw - centre) / (centre if raw < centre else centre - 1)


_DATA_LEN = {0x8: 2, 0x9: 2, 0xA: 2, 0xB: 2, 0xC: 1, 0xD: 1, 0xE: 2}
_SYSTEM_COMMON_LEN = {0xF1: 1, 0xF2: 2, 0xF3: 1, 0xF6: 0}
MAX_SYSEX = 65536  # longer sysex is counted "overlong" (its bytes are skipped either way)


class _Framer:
    """Splits a raw MIDI byte stream into complete channel messages.

    mido 1.3's Parser drops running status and swallows bad bytes silently; this keeps running status
    (cleared by system common, kept across realtime) and counts what it skips. Pure state, no I/O.
    """

    __slots__ = ("running", "msg", "need", "in_sysex", "sysex_len")

    def __init__(self):
        self.reset()

    def reset(self) -> None:
        self.running, self.msg, self.need, self.in_sysex, self.sysex_len = 0, [], 0, False, 0

    def feed(self, data: Iterable[int], out: list, problems: dict) -> None:
        """Append complete channel messages (lists of ints, status first) to `out`."""
        for byte in data:
            if byte >= 0xF8:  # realtime: allowed anywhere, never breaks a message
                if byte in (0xF9, 0xFD):
                    problems["garbage"] = problems.get("garbage", 0) + 1
                continue
            if byte >= 0x80:
                self._status(byte, problems)
            elif self.in_sysex:
                self.sysex_len += 1
                if self.sysex_len == MAX_SYSEX + 1:
                    problems["overlong"] = problems.get("overlong", 0) + 1
            elif self.msg:
                self.msg.append(byte)
                if len(self.msg) > self.need:
                    if self.msg[0] < 0xF0:
                        out.append(self.msg)
                    self.msg = []
            elif self.running:
                if self.need == 1:
                    out.append([self.running, byte])
                else:
                    self.msg = [self.running, byte]
            else:
                problems["garbage"] = problems.get("garbage", 0) + 1

    def _status(self, byte: int, problems: dict) -> None:
        if self.in_sysex:
            self.in_sysex = False
            problems["sysex"] = problems.get("sysex", 0) + 1
            if byte == 0xF7:
                return
            problems["truncated"] = problems.get("truncated", 0) + 1  # sysex cut short by a new status
        elif self.msg:
            problems["truncated"] = problems.get("truncated", 0) + 1
            self.msg = []
        if byte < 0xF0:
            self.running, self.need, self.msg = byte, _DATA_LEN[byte >> 4], [byte]
            return
        self.running = 0
        if byte == 0xF0:
            self.in_sysex, self.sysex_len = True, 0
        elif byte in _SYSTEM_COMMON_LEN:
            self.need = _SYSTEM_COMMON_LEN[byte]
            self.msg = [byte] if self.need else []
        else:  # 0xF4, 0xF5 undefined, 0xF7 without a sysex
            problems["garbage"] = problems.get("garbage", 0) + 1


