"""Export a take's AU intensities per frame as a CSV with OpenFace 2.0 column names (0-5)."""
from __future__ import annotations

import re
from pathlib import Path
from typing import Iterable, Iterator

from fas_control.outfiles import make_parent

OPENFACE_AUS = (1, 2, 4, 5, 6, 7, 9, 10, 12, 14, 15, 17, 20, 23, 25, 26, 45)
_AU_KEY = re.compile(r"([LR]?)(\d+)\Z")


def openface_intensities(aus: dict[str, float]) -> dict[int, float]:
    """FaceState AUs ("12", "L12", "R12" -> 0..1) as OpenFace intensities 0..5 per AU number:
    each side is min(1, both + that side), the two sides are averaged (OpenFace has no sides)."""
    both: dict[int, float] = {}
    sided: dict[int, list[float]] = {}
    for key, value in aus.items():
        m = _AU_KEY.match(str(key))
        if m is None:
            continue
        n = int(m.group(2))
        if m.group(1):
            sided.setdefault(n, [0.0, 0.0])[m.group(1) == "R"] += float(value)
        else:
            both[n] = both.get(n, 0.0) + float(value)
    out = {}
    for n in set(both) | set(sided):
        left, right = sided.get(n, (0.0, 0.0))
        base = both.get(n, 0.0)
        out[n] = 5.0 * (_unit(base + left) + _unit(base + right)) / 2.0
    return out


def _unit(x: float) -> float:
    return min(1.0, max(0.0, x))


def openface_rows(frames: Iterable[tuple[int, int, dict[str, float]]], start_ns: int,
                  extra_aus: Iterable[int] = ()) -> Iterator[list[str]]:
    """The CSV rows (header first) for (k, t_ns, aus) frames: frame (1-based), face_id, timestamp (s),
    confidence, success, then AUnn_r for OpenFace's 17 AUs plus `extra_aus`."""
    numbers = sorted(set(OPENFACE_AUS) | set(extra_aus))
    yield ["frame", "face_id", "timestamp", "confidence", "success"] + [f"AU{n:02d}_r" for n in numbers]
    for k, t_ns, aus in frames:
        values = openface_intensities(aus)
        yield ([str(k + 1), "0", f"{(t_ns - start_ns) / 1e9:.3f}", "0.98", "1"]
               + [f"{values.get(n, 0.0):.3f}" for n in numbers])


def write_openface_csv(path, frames, start_ns: int, extra_aus: Iterable[int] = ()) -> int:
    """Write the rows with OpenFace's own `", "` separator; returns the number of frames."""
    path = Path(path)
    make_parent(path)
    count = -1
    with open(path, "w", encoding="utf-8", newline="\n") as fh:
        for row in openface_rows(frames, start_ns, extra_aus):
            fh.write(", ".join(row) + "\n")
            count += 1
    return count
