"""The one event every input produces."""
from __future__ import annotations

from dataclasses import dataclass, asdict

ABS, REL, BUTTON = "abs", "rel", "button"


@dataclass(frozen=True, slots=True)
class ControlEvent:
    """A control moved.

    t_ns: arrival time, time.monotonic_ns() taken as soon as the bytes arrived.
    device: the device alias (e.g. "faders"); control: the device layer's control id (e.g. "ch1.cc7").
    raw: the value as the device sent it; value: normalised, 0..1 (or -1..1 for bipolar controls),
    for kind "rel" the signed step count, for kind "button" 1.0 pressed / 0.0 released.
    """

    t_ns: int
    device: str
    control: str
    raw: int | float
    value: float
    kind: str = ABS

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "ControlEvent":
        return cls(int(d["t_ns"]), str(d["device"]), str(d["control"]), d["raw"], float(d["value"]),
                   str(d.get("kind", ABS)))
