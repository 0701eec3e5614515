"""Stateful per-binding input filters: hysteresis against pot jitter and One Euro smoothing.

Both are driven only by event values and event times (t_ns), never by the wall clock.
"""
from __future__ import annotations

import copy

import numpy as np
from OneEuroFilter import OneEuroFilter  # the reference implementation by Casiez & Roussel

HOLD_MAX_SAMPLES = 2000   # at most this many held samples fill one gap (20 s at 100 Hz)
SETTLED = 1e-7            # a held input stops being fed once the output is this close to it


def end_deadband(x, low: float, high: float):
    """Snap the last `low` of travel to 0 and the last `high` to 1, stretching the rest over 0..1."""
    x = np.asarray(x, dtype=float)
    if low == 0.0 and high == 0.0:
        return x
    return np.clip((x - low) / (1.0 - low - high), 0.0, 1.0)


class Hysteresis:
    """Holds its output until the input moves more than `width` away; the ends 0 and 1 always pass."""

    def __init__(self, width: float):
        self.width = float(width)
        self.held: float | None = None

    def __call__(self, x: float) -> float:
        if self.held is None or x <= 0.0 or x >= 1.0 or abs(x - self.held) > self.width:
            self.held = float(x)
        return self.held

    def reset(self, x: float | None = None) -> None:
        self.held = None if x is None else float(x)


class OneEuro:
    """The 1€ filter (Casiez et al. 2012) on event times, with sample-and-hold between events.

    Gaps longer than 1/rate are filled with the last input repeated every 1/rate s (what a polled
    sensor would report), so a filter settles after the last move. The held samples depend only on
    the event times, so the output after any sequence of events is the same however often `advance`
    is called in between.
    """

    def __init__(self, min_cutoff: float = 1.0, beta: float = 0.0, d_cutoff: float = 1.0, rate: float = 100.0):
        self.params = (float(min_cutoff), float(beta), float(d_cutoff))
        self.period_ns = int(round(1e9 / rate))
        self.rate = float(rate)
        self.reset()

    def reset(self) -> None:
        self._filter = OneEuroFilter(self.rate, *self.params)
        self._t_ns: int | None = None   # time of the last sample fed (real or held)
        self._x: float | None = None    # last input
        self.value: float | None = None  # last output
        self._settled = True
        self._real: tuple | None = None  # state right after the last real sample, for late events

    # The reference code treats a timestamp of 0 as "none"; shifting by 1 s keeps t_ns = 0 usable.
    def _feed(self, x: float, t_ns: int) -> float:
        self.value = float(self._filter(x, t_ns * 1e-9 + 1.0))
        self._t_ns = t_ns
        return self.value

    def advance(self, t_ns: int, strictly_before: bool = False) -> float | None:
        """Feed the held input on the 1/rate grid after the last sample, up to t_ns; return the output."""
        if self._t_ns is None or self._settled:
            return self.value
        fed = 0
        while fed < HOLD_MAX_SAMPLES:
            t_next = self._t_ns + self.period_ns
            if t_next > t_ns or (strictly_before and t_next == t_ns):
                break
            self._feed(self._x, t_next)
            fed += 1
            if abs(self.value - self._x) < SETTLED:
                self._settled = True
                break
        if fed == HOLD_MAX_SAMPLES:
            self._settled = True
        return self.value

    def __call__(self, x: float, t_ns: int) -> float:
        """Filter one input sample taken at t_ns (held samples before it are fed first).

        An event older than held samples already fed (an `advance` ran ahead of it) rewinds to the
        last real sample first, so the result never depends on when `advance` was called."""
        if self._real is not None and self._t_ns is not None and self._t_ns >= t_ns > self._real[1]:
            self._filter, self._t_ns, self.value = copy.deepcopy(self._real[0]), self._real[1], self._real[2]
            self._settled = False
        self.advance(t_ns, strictly_before=True)
        self._x = float(x)
        self._settled = False
        out = self._feed(self._x, t_ns)
        self._real = (copy.deepcopy(self._filter), t_ns, out)
        return out
