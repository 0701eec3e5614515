"""OpenFace 2.0 CSV as a replay source: AU intensities (0-5) become events AUnn = intensity/5.

Some tools (FACSvatar's filter among them) divide the `AUxx_r` columns by 5 but keep the names. A file
whose intensities never exceed 1 while several AUs move is read as already scaled (one line says so);
`scale=1` or `scale=5` (`--openface-scale`) sets it.
"""
from __future__ import annotations

import csv
import re
from decimal import Decimal, InvalidOperation
from pathlib import Path

from fas_control.errors import FasError
from fas_control.events import ABS, ControlEvent

from .format import END, make_header
from .reader import Take

OPENFACE_DEVICE = "openface"
DEFAULT_MIN_CONFIDENCE = 0.75  # OpenFace's own tracking is unreliable below about this
_AU_COLUMN = re.compile(r"AU(\d+)(_r)?\Z")
NS_PER_S = 1_000_000_000
SCALES = (1, 5)  # the top of the file's intensity scale: 5 for OpenFace, 1 for pre-scaled files
ACTIVE_AUS_FOR_DETECTION = 3  # AUs that must move before "nothing above 1" means the file is pre-scaled


def au_control(number: int) -> str:
    """The control id of an AU in an OpenFace stream: AU01, AU12, AU45."""
    return f"AU{number:02d}"


def seconds_to_ns(text: str) -> int:
    """An exact decimal seconds string ("19.560") as integer nanoseconds, no float rounding."""
    return int((Decimal(text.strip()) * NS_PER_S).to_integral_value())


def au_columns(columns: list[str]) -> dict[int, int]:
    """AU number -> column index: the `AUnn_r` intensity columns, or bare `AUnn` in a cleaned file."""
    found = {int(m.group(1)): (i, bool(m.group(2))) for i, c in enumerate(columns) if (m := _AU_COLUMN.match(c))}
    if any(r for _, r in found.values()):
        return {n: i for n, (i, r) in found.items() if r}
    return {n: i for n, (i, _) in found.items()}


def read_openface(path, known_aus=None, min_confidence: float = DEFAULT_MIN_CONFIDENCE,
                  device: str = OPENFACE_DEVICE, fps: float = 30.0, scale: int | None = None) -> Take:
    """An OpenFace CSV (raw, `", "`-separated, or cleaned) as a Take of AU events.

    scale: the top of the file's intensity scale, 5 (OpenFace) or 1 (pre-scaled); None detects it.

    Frames with success 0 or confidence below min_confidence hold the last good values (no events).
    AUs not in known_aus (a set of AU numbers; None = keep all) are reported once and dropped.
    Events are emitted when a value changes; an end record marks the last frame's time.
    """
    path = Path(path)
    try:
        with open(path, newline="", encoding="utf-8-sig") as fh:
            rows = csv.reader(fh, skipinitialspace=True)
            columns = [c.strip() for c in next(rows, [])]
            table = list(rows)
    except FileNotFoundError:
        raise FasError(f"{path}: no such OpenFace CSV") from None
    except (UnicodeDecodeError, csv.Error) as exc:
        raise FasError(f"{path}: not a readable CSV ({exc})") from None
    aus = au_columns(columns)
    if not aus:
        raise FasError(f"{path}:1: no AU intensity columns (AU01_r .. AU45_r); not an OpenFace CSV")
    index = {c: i for i, c in enumerate(columns)}
    if "timestamp" not in index and "frame" not in index:
        raise FasError(f"{path}:1: timestamp: no `timestamp` (or `frame`) column, so frames have no time")
    problems: list[str] = []
    dropped = sorted(n for n in aus if known_aus is not None and n not in known_aus)
    for n in dropped:
        problems.append(f"{path}:1: {columns[aus[n]]}: AU{n} is not in the face's AU library; ignored")
    used = {n: i for n, i in aus.items() if n not in dropped}
    events: list[ControlEvent] = []
    last: dict[int, float] = {}
    held = bad_cells = 0
    t_ns = first_ns = None
    frame_times: list[int] = []
    for line, row in enumerate(table, start=2):
        if not row or all(not c.strip() for c in row):
            continue
        if len(row) < len(columns):
            problems.append(f"{path}:{line}: {len(row)} of {len(columns)} columns; frame skipped")
            continue
        try:
            t_ns = (seconds_to_ns(row[index["timestamp"]]) if "timestamp" in index
                    else int(round((int(row[index["frame"]]) - 1) * NS_PER_S / fps)))
        except (InvalidOperation, ValueError):
            problems.append(f"{path}:{line}: timestamp: {row[index.get('timestamp', index.get('frame'))]!r} "
                            f"is not a number; frame skipped")
            continue
        first_ns = t_ns if first_ns is None else first_ns
        frame_times.append(t_ns)
        if not _good(row, index, min_confidence):
            held += 1
            continue
        for n, col in used.items():
            try:
                intensity = float(row[col])
            except ValueError:
                bad_cells += 1
                continue
            if intensity != intensity:  # NaN holds too
                bad_cells += 1
                continue
            if last.get(n) != intensity:
                last[n] = intensity
                events.append(ControlEvent(t_ns, device, au_control(n), intensity, intensity, ABS))
    if held:
        problems.append(f"{path}: {held} frames with success 0 or confidence < {min_confidence} "
                        f"held the last good values")
    if bad_cells:
        problems.append(f"{path}: {bad_cells} AU cells were not numbers and held their last values")
    if scale is not None and scale not in SCALES:
        raise FasError(f"{path}: OpenFace scale {scale!r}: expected 1 or 5")
    detected = detect_scale(events) if scale is None else scale
    if scale is None and detected == 1:
        active = len({e.control for e in events if e.raw > 0})
        problems.append(f"{path}: no AU intensity above 1 while {active} AUs move: read as already scaled to "
                        f"0-1 (as FACSvatar writes); --openface-scale 5 reads it as OpenFace's 0-5")
    events = [ControlEvent(e.t_ns, e.device, e.control, e.raw, min(1.0, max(0.0, e.raw / detected)), ABS)
              for e in events]
    start = 0 if first_ns is None else min(0, first_ns)
    extra = {"fps": video_fps(frame_times)} if len(frame_times) > 1 else {}
    header = make_header(devices={device: f"openface:{path.name}"}, face=None, start_ns=start, **extra,
                         source={"kind": "openface", "path": str(path), "aus": sorted(used),
                                 "min_confidence": min_confidence, "scale": detected})
    records = [{"type": END, "t_ns": t_ns}] if t_ns is not None else []
    return Take(header, events, records, problems, path)


def detect_scale(events: list[ControlEvent]) -> int:
    """1 when no intensity exceeds 1 while at least ACTIVE_AUS_FOR_DETECTION AUs are active, else 5."""
    active = {e.control for e in events if e.raw > 0}
    if len(active) >= ACTIVE_AUS_FOR_DETECTION and max(e.raw for e in events) <= 1.0:
        return 1
    return 5


def video_fps(frame_times: list[int]) -> float | None:
    """The source video's frame rate: one over the median step between frame timestamps."""
    steps = sorted(b - a for a, b in zip(frame_times, frame_times[1:]) if b > a)
    return round(NS_PER_S / steps[len(steps) // 2], 3) if steps else None


def _good(row, index, min_confidence: float) -> bool:
    """A frame OpenFace tracked: success 1 and confidence at least min_confidence (when the columns exist)."""
    try:
        if "success" in index and int(float(row[index["success"]])) != 1:
            return False
        if "confidence" in index and float(row[index["confidence"]]) < min_confidence:
            return False
    except ValueError:
        return False
    return True
