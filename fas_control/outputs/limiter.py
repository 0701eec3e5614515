"""Pure motion limits for a bank of actuators (vectorised numpy): every step stays inside [lo, hi], moves
at most max_speed * dt and speeds up or slows down by at most max_accel * dt, braking so that it stops
on its target (where its speed drops to zero)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

MAX_STEP_S = 0.1  # a longer gap between steps (a stall) is treated as this long: no jump after a hiccup


@dataclass
class Limits:
    """Per-actuator arrays: hard range, rest position, speed (units/s) and acceleration (units/s²)."""

    lo: np.ndarray
    hi: np.ndarray
    default: np.ndarray
    max_speed: np.ndarray
    max_accel: np.ndarray


def step(position: np.ndarray, velocity: np.ndarray, target: np.ndarray, dt: float, limits: Limits
         ) -> tuple[np.ndarray, np.ndarray]:
    """(position, velocity) after dt seconds of moving toward target under the limits (NaN targets hold)."""
    dt = min(max(float(dt), 0.0), MAX_STEP_S)
    target = np.where(np.isfinite(target), target, position)
    target = _clip(target, limits.lo, limits.hi)
    if dt < 1e-9:  # no time has passed (events at the same instant): nothing moves
        return position.copy(), velocity.copy()
    gap = target - position
    # the fastest speed toward the target that can still brake to a stop on it, and that lands there this step
    reach = np.minimum(np.abs(gap) / dt, np.sqrt(2.0 * limits.max_accel * np.abs(gap)))
    wanted = np.sign(gap) * np.minimum(reach, limits.max_speed)
    dv_max = limits.max_accel * dt
    dv = _clip(wanted - velocity, -dv_max, dv_max)
    new_velocity = _clip(velocity + dv, -limits.max_speed, limits.max_speed)
    moved = new_velocity * dt
    new_position = position + moved
    overshot = np.sign(target - new_position) * np.sign(gap) < 0  # passed the target: stop on it
    new_position = np.where(overshot, target, new_position)
    new_position = _clip(new_position, limits.lo, limits.hi)
    arrived = overshot | (new_position == target)
    new_velocity = np.where(arrived, 0.0, new_velocity)  # it stops on its target
    return new_position, new_velocity


def _clip(x, lo, hi):
    """np.clip for a few values: the same numbers, without np.clip's per-call overhead (this runs per input event)."""
    return np.minimum(np.maximum(x, lo), hi)


def source_to_output(value: np.ndarray, in_min, in_max, lo, hi, invert, curves) -> np.ndarray:
    """Source values -> output units: calibrated to 0..1 over [in_min, in_max], curved, inverted, onto [lo, hi]."""
    x = np.clip((np.asarray(value, dtype=float) - in_min) / (in_max - in_min), 0.0, 1.0)
    x = np.array([float(c(v)) for c, v in zip(curves, x)]) if curves is not None else x
    x = np.where(invert, 1.0 - x, x)
    return lo + x * (hi - lo)
