"""Soft takeover: what a fader does when it disagrees with the face's value (pure functions).

Modes: "jump" (the value follows the fader at once), "pickup" (the value stays until the fader
reaches it: within `tolerance`, or crossing it between two readings, so a fast move that jumps
past the value still picks up) and "scale" (the value moves proportionally toward the end of
travel the fader is heading for, so both meet at the end at the latest; it picks up as pickup).
"""
from __future__ import annotations

TAKEOVER_MODES = ("jump", "pickup", "scale")


def crossed(previous: float | None, current: float, value: float, tolerance: float) -> bool:
    """Whether the fader is at the value, or passed it between `previous` and `current`."""
    if abs(current - value) <= tolerance:
        return True
    return previous is not None and (previous - value) * (current - value) <= 0.0


def takeover_step(mode: str, value: float, engaged: bool, previous: float | None, current: float,
                  lo: float, hi: float, tolerance: float) -> tuple[float, bool]:
    """One fader reading (`current`, previous reading `previous`, both in output units) against the
    face's `value`; returns (new value, engaged)."""
    if engaged or mode == "jump":
        return current, True
    if crossed(previous, current, value, tolerance):
        return current, True
    if mode == "scale" and previous is not None and current != previous:
        end = hi if current > previous else lo
        if end != previous:
            value = value + (current - previous) * (end - value) / (end - previous)
            value = min(max(value, lo), hi)
        if abs(value - current) <= tolerance:
            return current, True
    return value, False
