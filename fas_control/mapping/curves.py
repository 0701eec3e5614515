"""Response curves on 0..1 -> 0..1 (vectorised; scalars work too) and the static input chain."""
from __future__ import annotations

from typing import Callable, Sequence

import numpy as np

Curve = Callable[[np.ndarray | float], np.ndarray | float]
CURVE_NAMES = ("linear", "gamma", "s-curve")


def linear(x):
    """y = x."""
    return np.clip(x, 0.0, 1.0)


def gamma_curve(gamma: float) -> Curve:
    """y = x ** gamma (gamma > 1: fine control near zero; < 1: fast start)."""
    return lambda x: np.clip(x, 0.0, 1.0) ** gamma


def s_curve(gamma: float = 2.0) -> Curve:
    """Symmetric S: each half is a gamma curve mirrored about (0.5, 0.5); gamma 1 is linear."""
    def curve(x):
        x = np.clip(x, 0.0, 1.0)
        return np.where(x < 0.5, 0.5 * (2.0 * x) ** gamma, 1.0 - 0.5 * (2.0 - 2.0 * x) ** gamma)
    return curve


def points_curve(points: Sequence[Sequence[float]]) -> Curve:
    """Piecewise linear through [x, y] points (x strictly increasing, covering 0..1 by holding the ends)."""
    xs = np.array([p[0] for p in points], dtype=float)
    ys = np.array([p[1] for p in points], dtype=float)
    return lambda x: np.interp(np.clip(x, 0.0, 1.0), xs, ys)


def make_curve(curve: str | Sequence[Sequence[float]], gamma: float | None = None) -> Curve:
    """The curve a binding names: "linear", "gamma" (gamma, default 2.2), "s-curve" (gamma, default 2) or points."""
    if not isinstance(curve, str):
        return points_curve(curve)
    if curve == "linear":
        return linear
    if curve == "gamma":
        return gamma_curve(2.2 if gamma is None else gamma)
    if curve == "s-curve":
        return s_curve(2.0 if gamma is None else gamma)
    raise ValueError(f"unknown curve {curve!r}")


def calibrate(x, lo: float, hi: float):
    """Map the calibrated input range [lo, hi] onto 0..1, clipped."""
    return np.clip((np.asarray(x, dtype=float) - lo) / (hi - lo), 0.0, 1.0)


def to_output(y, lo: float, hi: float):
    """Curve output 0..1 -> the binding's output range."""
    return lo + np.asarray(y, dtype=float) * (hi - lo)
