"""Gesture primitives for the simulated boxes: pure functions of time -> control value 0..1.

    script = Script([
        Ramp("fader1", 0.0, 1.0, t0=0.0, duration=1.0),
        Jitter(Hold("fader2", 0.5, t0=0.0, duration=2.0), amplitude=0.01, seed=3),
        *together(["knob1", "knob2"], Sine(None, 0.5, 0.4, freq=2.0, t0=1.0, duration=1.0)),
        Unplug(t0=1.2, duration=0.5),                       # faults: each twin decides what they mean
    ])
    for t, control, value in script.samples(rate=100.0): ...

Times are seconds from the start of the script. `value_at(t)` takes a float or an ndarray.
A gesture is active on [t0, t0 + duration]; `Script.samples` yields every active gesture's value on a
`rate` Hz grid plus its exact end, sorted by time (at equal times, later gestures in the list win).
Faults (`Unplug`, `Garbage`, `Drop`, `Flood`) are plain data the twins interpret.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Iterable, Iterator

import numpy as np


class Gesture:
    """Base: subclasses have `control`, `t0`, `duration` (seconds) and implement `_raw(t)`."""

    control: str | None
    t0: float
    duration: float

    @property
    def t_end(self) -> float:
        return self.t0 + self.duration

    def value_at(self, t):
        """The value (0..1) at time t (float or ndarray), clipped into [0, 1]."""
        return np.clip(self._raw(np.asarray(t, dtype=float)), 0.0, 1.0)

    def _raw(self, t: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def sample_times(self, rate: float) -> np.ndarray:
        """The grid times k/rate inside [t0, t_end], plus t0 and t_end themselves."""
        first, last = np.ceil(self.t0 * rate - 1e-9), np.floor(self.t_end * rate + 1e-9)
        grid = np.arange(first, last + 1) / rate
        return np.unique(np.concatenate([[self.t0], grid, [self.t_end]]))


@dataclass(frozen=True)
class Ramp(Gesture):
    """Linear from `start` to `end` over [t0, t0 + duration]."""

    control: str | None
    start: float = 0.0
    end: float = 1.0
    t0: float = 0.0
    duration: float = 1.0

    def _raw(self, t):
        if self.duration <= 0:
            return np.full_like(t, self.end)
        return self.start + (self.end - self.start) * np.clip((t - self.t0) / self.duration, 0.0, 1.0)


@dataclass(frozen=True)
class Step(Gesture):
    """Jump to `value` at t0 (one sample; the control then stays there)."""

    control: str | None
    value: float = 1.0
    t0: float = 0.0
    duration: float = 0.0

    def _raw(self, t):
        return np.full_like(t, self.value)


@dataclass(frozen=True)
class Hold(Gesture):
    """Stay at `value` over [t0, t0 + duration] (a twin sends it once, unless jittered)."""

    control: str | None
    value: float = 0.5
    t0: float = 0.0
    duration: float = 1.0

    def _raw(self, t):
        return np.full_like(t, self.value)


@dataclass(frozen=True)
class Sine(Gesture):
    """centre + amplitude * sin(2 pi freq (t - t0) + phase) over [t0, t0 + duration]."""

    control: str | None
    centre: float = 0.5
    amplitude: float = 0.5
    freq: float = 1.0
    t0: float = 0.0
    duration: float = 1.0
    phase: float = 0.0

    def _raw(self, t):
        return self.centre + self.amplitude * np.sin(2 * np.pi * self.freq * (t - self.t0) + self.phase)


@dataclass(frozen=True)
class Jitter(Gesture):
    """Another gesture plus deterministic uniform noise in [-amplitude, amplitude], new every 1/rate_hz s."""

    inner: Gesture
    amplitude: float = 0.01
    seed: int = 0
    rate_hz: float = 1000.0

    control = property(lambda self: self.inner.control)
    t0 = property(lambda self: self.inner.t0)
    duration = property(lambda self: self.inner.duration)

    def _raw(self, t):
        return self.inner._raw(t) + self.amplitude * noise(t, self.seed, self.rate_hz)


def noise(t, seed: int = 0, rate_hz: float = 1000.0) -> np.ndarray:
    """Uniform noise in [-1, 1], a pure function of (time bucket, seed): a splitmix64 hash."""
    bucket = np.floor(np.asarray(t, dtype=float) * rate_hz).astype(np.int64).astype(np.uint64)
    with np.errstate(over="ignore"):
        z = bucket + np.uint64(0x9E3779B97F4A7C15) * np.uint64(seed + 1)
        z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        z = z ^ (z >> np.uint64(31))
    return (z >> np.uint64(11)).astype(np.float64) / float(1 << 53) * 2.0 - 1.0


def replace_control(gesture: Gesture, control: str) -> Gesture:
    """The same gesture on another control."""
    if isinstance(gesture, Jitter):
        return replace(gesture, inner=replace_control(gesture.inner, control))
    return replace(gesture, control=control)


def together(controls: Iterable[str], gesture: Gesture) -> list[Gesture]:
    """The same gesture on several controls at once."""
    return [replace_control(gesture, c) for c in controls]


# --- faults: data only; each twin implements them for its transport ------------------------------
@dataclass(frozen=True)
class Fault:
    t0: float = 0.0


@dataclass(frozen=True)
class Unplug(Fault):
    """The device disappears at t0 and comes back `duration` seconds later."""

    duration: float = 0.5


@dataclass(frozen=True)
class Garbage(Fault):
    """A burst of `nbytes` random bytes (seeded) on the wire at t0."""

    nbytes: int = 32
    seed: int = 0


@dataclass(frozen=True)
class Drop(Fault):
    """Messages in [t0, t0 + duration] are lost with `probability` (seeded)."""

    duration: float = 0.1
    probability: float = 1.0
    seed: int = 0


@dataclass(frozen=True)
class Flood(Fault):
    """`count` messages on `control` as fast as the transport takes them, starting at t0."""

    control: str = ""
    count: int = 1000


class Script:
    """Gestures and faults over time."""

    def __init__(self, items: Iterable[Gesture | Fault]):
        self.items = list(items)
        self.gestures = [g for g in self.items if isinstance(g, Gesture)]
        self.faults = sorted((f for f in self.items if isinstance(f, Fault)), key=lambda f: f.t0)

    @property
    def duration(self) -> float:
        ends = [g.t_end for g in self.gestures] + [f.t0 + getattr(f, "duration", 0.0) for f in self.faults]
        return max(ends, default=0.0)

    def controls(self) -> list[str]:
        return list(dict.fromkeys(g.control for g in self.gestures))

    def sample_arrays(self, rate: float = 100.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(times, control index into controls(), values), sorted by time (stable in script order). Where
        two gestures of one control sample the same instant, the later one in the script wins: a box
        sends one value per control per tick."""
        names = self.controls()
        index = {name: i for i, name in enumerate(names)}
        times, ids, values = [], [], []
        for gesture in self.gestures:
            t = gesture.sample_times(rate)
            times.append(t)
            ids.append(np.full(t.shape, index[gesture.control]))
            values.append(gesture.value_at(t))
        if not times:
            return np.zeros(0), np.zeros(0, dtype=int), np.zeros(0)
        t, c, v = np.concatenate(times), np.concatenate(ids), np.concatenate(values)
        order = np.argsort(t, kind="stable")
        t, c, v = t[order], c[order], v[order]
        ticks = np.round(t * rate * 1e6).astype(np.int64)  # same instant, up to float noise
        keys = np.stack([ticks, c], axis=1)
        _, last_from_end = np.unique(keys[::-1], axis=0, return_index=True)
        keep = np.sort(len(t) - 1 - last_from_end)  # the last sample of each (instant, control)
        return t[keep], c[keep], v[keep]

    def samples(self, rate: float = 100.0) -> Iterator[tuple[float, str, float]]:
        """Yield (t, control, value 0..1) for every active gesture on the rate grid, in time order."""
        names = self.controls()
        t, c, v = self.sample_arrays(rate)
        for ti, ci, vi in zip(t.tolist(), c.tolist(), v.tolist()):
            yield ti, names[ci], vi
