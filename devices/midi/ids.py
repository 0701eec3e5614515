"""MIDI control ids (docs/midi.md), the one grammar the decoder, profiles, mappings and MIDI files share.

    ch{C}.cc{N}  ch{C}.cc14:{N}  ch{C}.nrpn{P}  ch{C}.rpn{P}  ch{C}.pb  ch{C}.note{N}

`MidiControlId.parse(text)` checks ranges (channel 1-16, CC and note 0-127, 14-bit MSB 0-31, parameter
0-16383) and raises ValueError with the reason; `parse_midi_id(text)` returns None instead; `str(cid)`
formats it back.
"""
from __future__ import annotations

import re
from dataclasses import dataclass

KINDS = ("cc", "cc14", "nrpn", "rpn", "pb", "note")
_GRAMMAR = re.compile(r"ch(?P<ch>\d{1,2})\.(?:(?P<cc14>cc14:)(?P<n14>\d{1,2})|(?P<cc>cc)(?P<ncc>\d{1,3})"
                      r"|(?P<param>nrpn|rpn)(?P<np>\d{1,5})|(?P<pb>pb)|(?P<note>note)(?P<nnote>\d{1,3}))\Z")
_TOP = {"cc": 127, "note": 127, "cc14": 31, "nrpn": 16383, "rpn": 16383, "pb": 0}
EXPECTED = "expected ch{C}.cc{N}, ch{C}.cc14:{N}, ch{C}.nrpn{P}, ch{C}.rpn{P}, ch{C}.pb or ch{C}.note{N}"


@dataclass(frozen=True, order=True)
class MidiControlId:
    """One MIDI control: channel 1-16, kind (cc, cc14, nrpn, rpn, pb, note) and number (0 for pb)."""

    channel: int
    kind: str
    number: int = 0

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"MIDI control kind {self.kind!r}: expected one of {', '.join(KINDS)}")
        if not 1 <= self.channel <= 16:
            raise ValueError(f"{self}: channel must be 1-16")
        top = _TOP[self.kind]
        if not 0 <= self.number <= top:
            what = {"cc14": "a 14-bit CC's MSB is on CC 0-31", "nrpn": "parameter number must be 0-16383",
                    "rpn": "parameter number must be 0-16383", "pb": "pitch bend has no number"}
            raise ValueError(f"{self}: {what.get(self.kind, 'number must be 0-127')}")

    @classmethod
    def parse(cls, text: str) -> "MidiControlId":
        """`ch1.rpn0` -> MidiControlId(1, "rpn", 0); ValueError naming what is wrong."""
        m = _GRAMMAR.match(str(text).strip())
        if m is None:
            raise ValueError(f"id {text!r}: {EXPECTED}")
        ch = int(m["ch"])
        for kind, number in (("cc14", "n14"), ("cc", "ncc"), ("note", "nnote")):
            if m[kind]:
                return cls._checked(text, ch, kind, int(m[number]))
        if m["param"]:
            return cls._checked(text, ch, m["param"], int(m["np"]))
        return cls._checked(text, ch, "pb", 0)

    @classmethod
    def _checked(cls, text, ch, kind, number) -> "MidiControlId":
        try:
            return cls(ch, kind, number)
        except ValueError as exc:
            raise ValueError(f"id {text!r}: {str(exc).partition(': ')[2]}") from None

    def __str__(self) -> str:
        if self.kind == "pb":
            return f"ch{self.channel}.pb"
        if self.kind == "cc14":
            return f"ch{self.channel}.cc14:{self.number}"
        return f"ch{self.channel}.{self.kind}{self.number}"

    @property
    def is_fourteen_bit(self) -> bool:
        """A value sent as MSB+LSB (14-bit CC or (N)RPN data entry)."""
        return self.kind in ("cc14", "nrpn", "rpn")


def parse_midi_id(text: str) -> MidiControlId | None:
    """The id, or None when `text` is not a valid MIDI control id."""
    try:
        return MidiControlId.parse(text)
    except ValueError:
        return None
