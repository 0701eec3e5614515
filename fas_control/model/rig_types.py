"""Rig data types shared by the rig loader and the face readers (no imports of either)."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

DEFAULT_MARGIN = 0.1


@dataclass(frozen=True)
class PointRef:
    """A rig point: `offset` from a landmark (or the mean of several), or the position `offset` if landmark is None."""

    landmark: str | tuple[str, ...] | None
    offset: np.ndarray


@dataclass
class Muscle:
    """One muscle: type-specific `params` (points are PointRef before alignment, arrays after)."""

    name: str
    type: str
    side: str
    params: dict
    margin: float = DEFAULT_MARGIN
    line: int = 0
    field_lines: dict = field(default_factory=dict)
    blend: str = ""  # linear: overlap blend group (smooth variant, deformer.py); "" sums as before


@dataclass
class Jaw:
    """Jaw rotation and its region/weight rule (lengths in rig units before alignment)."""

    pivot: object
    axis: np.ndarray
    up: np.ndarray
    forward: np.ndarray
    degrees_per_unit: float
    below: str
    margin_length: float
    corners: tuple[str, str]
    middle: tuple[str, ...]
    falloff: float
    overrides: list[tuple[int, float]]
    line: int = 0
    roundness: float = 0.0  # weight rule: 0 the paper's rays (a V), 1 a parabolic lower lip (jaw.py)
    floor: object = None    # region.floor: below this point's height the weight fades out (the neck)
    back: object = None     # region.back: behind this point the weight fades out (the back of the head)
    fade: float = 1.5       # region.fade: the length of both fades
    corner_drop: float = 0.0  # weight.corner_drop: the lip corners' share of the jaw's motion (jaw.py)
    sphincter_give: float = 0.0  # the jaw region's give to the mouth sphincter at the jaw's full range (smooth)
