"""FaceState: what the mapping produces and the FACS layer resolves into muscle activations."""
from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class FaceState:
    """AU intensities ("12", "L12", "R12" -> 0..1), emotion amounts (0..1),
    direct muscle values (0..2) and a direct jaw value (0..4)."""

    aus: dict[str, float] = field(default_factory=dict)
    emotions: dict[str, float] = field(default_factory=dict)
    muscles: dict[str, float] = field(default_factory=dict)
    jaw: float = 0.0

    def copy(self) -> "FaceState":
        return FaceState(dict(self.aus), dict(self.emotions), dict(self.muscles), self.jaw)
