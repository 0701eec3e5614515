"""Audio to jaw (issue 12.5): the soundtrack's envelope drives a channel (the jaw by default), the
classic animatronic talking jaw: per frame the RMS of the samples heard while the frame shows, an
attack/release follower, then threshold and gain, limited to the channel's range."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fas_control.errors import FasError

from .soundtrack import Soundtrack


@dataclass(frozen=True)
class JawSettings:
    """gain (channel units per unit of envelope above threshold), threshold (envelope, 0..1),
    attack and release time constants in seconds."""

    gain: float = 8.0
    threshold: float = 0.02
    attack_s: float = 0.01
    release_s: float = 0.08

    def __post_init__(self):
        for name in ("gain", "threshold", "attack_s", "release_s"):
            value = getattr(self, name)
            if not math.isfinite(value) or value < 0:
                raise FasError(f"--{name.replace('_s', '')} {value}: must be a number, 0 or more")


def frame_rms(soundtrack: Soundtrack, times_s: np.ndarray, frame_s: float) -> np.ndarray:
    """RMS of the samples in [t, t + frame_s) for each frame time (0 past the end), vectorized."""
    mono = soundtrack.mono().astype(np.float64)
    squares = np.concatenate([[0.0], np.cumsum(mono * mono)])
    a = np.clip(np.round(times_s * soundtrack.rate).astype(np.int64), 0, len(mono))
    b = np.clip(np.round((times_s + frame_s) * soundtrack.rate).astype(np.int64), 0, len(mono))
    count = np.maximum(b - a, 1)
    return np.sqrt(np.maximum(squares[b] - squares[a], 0.0) / count) * (b > a)


def follow(levels: np.ndarray, frame_s: float, attack_s: float, release_s: float) -> np.ndarray:
    """Attack/release envelope follower over per-frame levels (one step per frame)."""
    up = 1.0 - math.exp(-frame_s / attack_s) if attack_s > 0 else 1.0
    down = 1.0 - math.exp(-frame_s / release_s) if release_s > 0 else 1.0
    out = np.empty_like(levels)
    value = 0.0
    for i, x in enumerate(levels.tolist()):  # one step per frame (not per sample, not per vertex)
        value += (x - value) * (up if x > value else down)
        out[i] = value
    return out


def jaw_values(soundtrack: Soundtrack, times_s: np.ndarray, fps: float, settings: JawSettings,
               top: float = 4.0) -> np.ndarray:
    """The channel's value per frame: (envelope - threshold) * gain, within 0..top."""
    frame_s = 1.0 / fps
    env = follow(frame_rms(soundtrack, times_s, frame_s), frame_s, settings.attack_s, settings.release_s)
    return np.clip((env - settings.threshold) * settings.gain, 0.0, top)


def audio_track(soundtrack: Soundtrack, fps: float, settings: JawSettings, target: str = "jaw"):
    """A Track with one channel (`target`) driven by the soundtrack, over its whole length."""
    from fas_control.takes.tracks import RANGES, Track, canonical, channel_kind

    target = canonical(target)
    n = int(math.floor(soundtrack.seconds * fps)) + 1
    k = np.arange(n, dtype=np.int64)
    times_ns = (k * 1_000_000_000) // int(fps) if float(fps).is_integer() else np.round(k * 1e9 / fps).astype(np.int64)
    values = jaw_values(soundtrack, times_ns / 1e9, fps, settings, RANGES[channel_kind(target)][1])
    source = {"from": "audio", "file": str(soundtrack.path), "gain": settings.gain, "threshold": settings.threshold,
              "attack_s": settings.attack_s, "release_s": settings.release_s}
    return Track(fps, times_ns, {target: values}, k, {target: source}, {"audio": soundtrack.header_entry()})
