"""A speech-like test soundtrack, generated (nothing to download): voiced syllables of 0.1-0.3 s on
a gliding pitch with a few formant-like harmonics, in words with pauses between them, so the
README's audio commands and a first talking-jaw pass have something to follow."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from fas_control.errors import FasError


def speech_like(seconds: float = 4.0, rate: int = 22050, seed: int = 12) -> np.ndarray:
    """Mono float32 samples in -1..1: silence for the first 0.25 s, then words of 1-4 syllables."""
    rng = np.random.default_rng(seed)
    n = int(seconds * rate)
    t = np.arange(n) / rate
    pitch = 140.0 * (1.0 + 0.15 * np.sin(2 * np.pi * 0.7 * t))  # a gliding voice
    phase = 2 * np.pi * np.cumsum(pitch) / rate
    harmonics = [(1, 1.0), (2, 0.6), (3, 0.45), (5, 0.3), (8, 0.15)]
    voice = sum(a * np.sin(h * phase) for h, a in harmonics) / sum(a for _, a in harmonics)
    level = np.zeros(n)
    at = 0.25
    while at < seconds - 0.2:
        for _ in range(int(rng.integers(1, 5))):  # a word
            length = float(rng.uniform(0.1, 0.3))
            a, b = int(at * rate), min(n, int((at + length) * rate))
            if b - a < 2:
                break
            level[a:b] = np.sin(np.linspace(0, np.pi, b - a)) ** 0.7 * rng.uniform(0.5, 1.0)
            at += length + float(rng.uniform(0.02, 0.06))
        at += float(rng.uniform(0.25, 0.5))  # the pause between words
    return (0.6 * voice * level).astype(np.float32)


def write_speech_like(path, seconds: float = 4.0, rate: int = 22050) -> Path:
    """Write speech_like() as a WAV (soundfile); the path returned."""
    import soundfile

    if not 0.5 <= seconds <= 3600:
        raise FasError(f"--seconds {seconds:g}: expected 0.5 to 3600")
    path = Path(path)
    try:
        soundfile.write(str(path), speech_like(seconds, rate), rate)
    except (OSError, RuntimeError) as exc:
        raise FasError(f"{path}: cannot write the audio file: {exc}") from None
    return path
