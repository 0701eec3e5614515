"""Edits of a take's channel (issue 12.6), pure functions on a Track: thin to keyframes
(Ramer-Douglas-Peucker), shift and scale in time, CSV export and import. Each returns a new Track."""
from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from fas_control.errors import FasError

from .tracks import Track, canonical


def _channel(track: Track, name: str) -> str:
    name = canonical(name)
    if name not in track.channels:
        raise FasError(f"channel {name}: not in the take (its channels: {', '.join(sorted(track.channels))})")
    return name


def rdp_keep(x: np.ndarray, y: np.ndarray, error: float) -> np.ndarray:
    """Ramer-Douglas-Peucker on (x, y) with the error measured along y (value units): a boolean mask
    of the keyframes; the line through them stays within `error` of every point."""
    n = len(x)
    keep = np.zeros(n, dtype=bool)
    if n == 0:
        return keep
    keep[0] = keep[-1] = True
    stack = [(0, n - 1)]
    while stack:
        a, b = stack.pop()
        if b - a < 2:
            continue
        xs, ys = x[a + 1:b], y[a + 1:b]
        line = y[a] + (y[b] - y[a]) * (xs - x[a]) / (x[b] - x[a]) if x[b] != x[a] else np.full_like(ys, y[a])
        dev = np.abs(ys - line)
        i = int(np.argmax(dev))
        if dev[i] > error:
            m = a + 1 + i
            keep[m] = True
            stack += [(a, m), (m, b)]
    return keep


def thin(track: Track, name: str, error: float) -> tuple[Track, int]:
    """The channel as keyframes within `error` (linear between them); returns (track, keyframes)."""
    name = _channel(track, name)
    if not math.isfinite(error) or error < 0:
        raise FasError(f"--error {error}: must be 0 or more")
    x = track.times_ns.astype(np.float64)
    y = track.channels[name]
    keep = rdp_keep(x, y, error)
    values = np.interp(x, x[keep], y[keep])
    values[keep] = y[keep]  # keyframes keep their exact values
    out = track.copy()
    out.channels[name] = values
    out.sources[name] = {**track.sources.get(name, {}), "edit": "thin", "error": error, "keyframes": int(keep.sum())}
    return out, int(keep.sum())


def _resample(track: Track, name: str, source_t: np.ndarray) -> np.ndarray:
    """The channel's value at each (float ns) time, holding the frame shown then (first before the start)."""
    i = np.searchsorted(track.times_ns, source_t, side="right") - 1
    return track.channels[name][np.clip(i, 0, len(track.times_ns) - 1)]


def shift(track: Track, name: str, seconds: float) -> Track:
    """The channel later by `seconds` (earlier when negative); the ends hold."""
    name = _channel(track, name)
    out = track.copy()
    out.channels[name] = _resample(track, name, track.times_ns - seconds * 1e9)
    out.sources[name] = {**track.sources.get(name, {}), "edit": "shift", "seconds": seconds}
    return out


def scale(track: Track, name: str, factor: float, about_s: float = 0.0) -> Track:
    """The channel stretched in time by `factor` (2: twice as slow) about `about_s`; the ends hold."""
    name = _channel(track, name)
    if not math.isfinite(factor) or factor <= 0:
        raise FasError(f"scale factor {factor}: must be above 0")
    about = about_s * 1e9
    out = track.copy()
    out.channels[name] = _resample(track, name, about + (track.times_ns - about) / factor)
    out.sources[name] = {**track.sources.get(name, {}), "edit": "scale", "factor": factor, "about_s": about_s}
    return out


def export_csv(track: Track, name: str, path) -> Path:
    """The channel as CSV: `t_s,value` per frame (values in full precision)."""
    name = _channel(track, name)
    path = Path(path)
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(["t_s", name])
        for t, v in zip(track.times_ns.tolist(), track.channels[name].tolist()):
            w.writerow([repr(t / 1e9), repr(v)])
    return path


def read_csv(path) -> tuple[np.ndarray, np.ndarray]:
    """(t_s, value) arrays from a two-column CSV with a header line; FasError file:line: field: why."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise FasError(f"{path}: cannot read: {exc}") from None
    rows = list(csv.reader(text.splitlines()))
    ts, vs = [], []
    for line, row in enumerate(rows[1:], start=2):
        if not row or not "".join(row).strip():
            continue
        if len(row) < 2:
            raise FasError(f"{path}:{line}: expected two columns t_s,value")
        for field, cell in (("t_s", row[0]), ("value", row[1])):
            try:
                number = float(cell)
            except ValueError:
                raise FasError(f"{path}:{line}: {field}: {cell!r} is not a number") from None
            if not math.isfinite(number):
                raise FasError(f"{path}:{line}: {field}: {cell!r} must be a finite number")
            (ts if field == "t_s" else vs).append(number)
        if len(ts) > 1 and ts[-1] < ts[-2]:
            raise FasError(f"{path}:{line}: t_s: {row[0]} is before the line above (times must not go back)")
    if not ts:
        raise FasError(f"{path}: no rows after the header")
    return np.array(ts), np.array(vs)


def import_csv(track: Track, name: str, path) -> Track:
    """Replace (or add) the channel with a CSV's values, linear between its rows, on the take's frames;
    values are limited to the channel's range."""
    from .tracks import RANGES, channel_kind

    name = canonical(name)
    ts, vs = read_csv(path)
    lo, hi = RANGES[channel_kind(name)]
    out = track.copy()
    values = np.interp(track.times_ns / 1e9, ts, vs)
    exact = np.isin(track.times_ns / 1e9, ts)  # rows on a frame keep their exact values
    if exact.any():
        lookup = dict(zip(ts.tolist(), vs.tolist()))
        values[exact] = [lookup[t] for t in (track.times_ns[exact] / 1e9).tolist()]
    out.channels[name] = np.clip(values, lo, hi)
    out.sources[name] = {"from": "csv", "file": str(path)}
    return out
