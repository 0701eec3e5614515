"""A soundtrack read whole through soundfile (WAV, FLAC, OGG...): samples as float32, its rate,
and the header entry a take records for it."""
from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fas_control.errors import FasError


@dataclass
class Soundtrack:
    """Samples (frames x channels, float32 -1..1) at `rate` Hz, from `path`."""

    path: Path
    samples: np.ndarray
    rate: int

    @classmethod
    def load(cls, path) -> "Soundtrack":
        import soundfile

        path = Path(path)
        try:
            samples, rate = soundfile.read(str(path), dtype="float32", always_2d=True)
        except (OSError, RuntimeError, soundfile.LibsndfileError) as exc:
            raise FasError(f"{path}: cannot read the audio file: {exc}") from None
        if not len(samples):
            raise FasError(f"{path}: the audio file holds no samples")
        return cls(path, samples, int(rate))

    @property
    def seconds(self) -> float:
        return len(self.samples) / self.rate

    def mono(self) -> np.ndarray:
        return self.samples.mean(axis=1)

    def square_sums(self) -> np.ndarray:
        """Running sums of the mono samples' squares (0 first), kept: RMS over any span in O(1)."""
        if getattr(self, "_square_sums", None) is None:
            mono = self.mono().astype(np.float64)
            self._square_sums = np.concatenate([[0.0], np.cumsum(mono * mono)])
        return self._square_sums

    def header_entry(self, offset_s: float = 0.0) -> dict:
        """What a take records: the file (path and sha256), its length and rate, and where on the
        take's timeline its first sample plays (offset_s)."""
        digest = hashlib.sha256(self.path.read_bytes()).hexdigest()
        return {"path": str(self.path), "sha256": digest, "rate": self.rate, "seconds": round(self.seconds, 6),
                "channels": int(self.samples.shape[1]), "offset_s": offset_s}

    def first_sound_s(self, threshold: float = 1e-3) -> float | None:
        """The time of the first sample louder than threshold (None: silent)."""
        loud = np.flatnonzero(np.abs(self.samples).max(axis=1) > threshold)
        return None if not len(loud) else float(loud[0]) / self.rate
