"""Audio to jaw (issue 12.5): the soundtrack's envelope drives a channel (the jaw by default), the
classic animatronic talking jaw: per block (a frame) the RMS of the samples heard during it, an
attack/release follower, then threshold and gain: a 0..1 control, which spans the channel's range.

One implementation for both uses: `take from-audio` runs `EnvelopeFollower` over the whole file
(offline), the `audio:` device (devices/audio.py) steps it block by block while the soundtrack plays."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fas_control.errors import FasError

from .soundtrack import Soundtrack

NS_PER_S = 1_000_000_000


@dataclass(frozen=True)
class JawSettings:
    """gain (the channel's whole range per unit of envelope above threshold: 2 opens the jaw fully at
    0.5 above it), threshold (envelope, 0..1), attack and release time constants in seconds."""

    gain: float = 2.0
    threshold: float = 0.02
    attack_s: float = 0.01
    release_s: float = 0.08

    def __post_init__(self):
        for name in ("gain", "threshold", "attack_s", "release_s"):
            value = getattr(self, name)
            if not math.isfinite(value) or value < 0:
                raise FasError(f"--{name.replace('_s', '')} {value}: must be a number, 0 or more")


def block_times_ns(first: int, count: int, fps: float) -> np.ndarray:
    """The times of blocks (frames) first .. first+count-1 at fps, in ns from 0 (exact for whole fps)."""
    k = np.arange(first, first + count, dtype=np.int64)
    if float(fps).is_integer():
        return (k * NS_PER_S) // int(fps)
    return np.round(k * 1e9 / fps).astype(np.int64)


def frame_rms(soundtrack: Soundtrack, times_s: np.ndarray, frame_s: float) -> np.ndarray:
    """RMS of the samples in [t, t + frame_s) for each frame time (0 outside the file), vectorized."""
    squares = soundtrack.square_sums()
    n = len(squares) - 1
    a = np.clip(np.round(np.asarray(times_s) * soundtrack.rate).astype(np.int64), 0, n)
    b = np.clip(np.round((np.asarray(times_s) + frame_s) * soundtrack.rate).astype(np.int64), 0, n)
    count = np.maximum(b - a, 1)
    return np.sqrt(np.maximum(squares[b] - squares[a], 0.0) / count) * (b > a)


class EnvelopeFollower:
    """Attack/release follower stepped once per block of block_s seconds; `control` is its 0..1 output."""

    def __init__(self, block_s: float, settings: "JawSettings"):
        self.settings = settings
        self.up = 1.0 - math.exp(-block_s / settings.attack_s) if settings.attack_s > 0 else 1.0
        self.down = 1.0 - math.exp(-block_s / settings.release_s) if settings.release_s > 0 else 1.0
        self.value = 0.0

    def step(self, level: float) -> float:
        """One block's level (RMS) in; the envelope out."""
        self.value += (level - self.value) * (self.up if level > self.value else self.down)
        return self.value

    def control(self, envelope):
        """(envelope - threshold) * gain within 0..1 (numbers or arrays)."""
        return np.clip((envelope - self.settings.threshold) * self.settings.gain, 0.0, 1.0)


def envelope_controls(soundtrack: Soundtrack, times_s: np.ndarray, fps: float, settings: "JawSettings") -> np.ndarray:
    """The 0..1 control per frame time: what the `audio:` device sends, block by block."""
    frame_s = 1.0 / fps
    follower = EnvelopeFollower(frame_s, settings)
    levels = frame_rms(soundtrack, times_s, frame_s).tolist()
    env = np.array([follower.step(x) for x in levels])  # one step per frame (not per sample)
    return follower.control(env)


def jaw_values(soundtrack: Soundtrack, times_s: np.ndarray, fps: float, settings: "JawSettings",
               top: float = 4.0) -> np.ndarray:
    """The channel's value per frame: the control over the channel's range 0..top."""
    return envelope_controls(soundtrack, times_s, fps, settings) * top


def audio_track(soundtrack: Soundtrack, fps: float, settings: "JawSettings", target: str = "jaw"):
    """A Track with one channel (`target`) driven by the soundtrack, over its whole length."""
    from fas_control.takes.tracks import RANGES, Track, canonical, channel_kind

    target = canonical(target)
    n = int(math.floor(soundtrack.seconds * fps)) + 1
    k = np.arange(n, dtype=np.int64)
    times_ns = block_times_ns(0, n, fps)
    values = jaw_values(soundtrack, times_ns / 1e9, fps, settings, RANGES[channel_kind(target)][1])
    source = {"from": "audio", "file": str(soundtrack.path), "gain": settings.gain, "threshold": settings.threshold,
              "attack_s": settings.attack_s, "release_s": settings.release_s}
    return Track(fps, times_ns, {target: values}, k, {target: source}, {"audio": soundtrack.header_entry()})
