"""The take log format: JSON Lines, one header line, then one record per line (docs/logs.md)."""
from __future__ import annotations

import hashlib
import json
import math
import os
import platform
import time
from datetime import datetime, timezone
from pathlib import Path

from fas_control import __version__
from fas_control.errors import FasError
from fas_control.events import ABS, ControlEvent

FORMAT_NAME = "fas-control-take"
FORMAT_VERSION = "1.0"  # major.minor: a reader accepts any minor of its major, refuses a newer major
SUPPORTED_MAJOR = 1

HEADER, EVENT, FRAME, ACTION, END = "header", "event", "frame", "action", "end"
EVENT_FIELDS = ("t_ns", "device", "control", "raw", "value", "kind")


def make_header(*, devices=(), mapping_path=None, mapping_text=None, face="default", rig=None,
                start_ns: int | None = None, **extra) -> dict:
    """A take header: format version, devices {alias: spec}, mapping (path, sha256, text),
    face spec, rig identity, monotonic start time and wall-clock start; extra fields ride along."""
    return normalize_header({"devices": devices, "mapping": mapping_path, "mapping_text": mapping_text,
                             "face": face, "rig": rig, "start_ns": start_ns, **extra})


def normalize_header(given: dict) -> dict:
    """Fill a caller's header (e.g. the live loop's) into a full header record: format fields,
    start times, program identity; devices as {alias: spec}; the mapping file embedded."""
    given = dict(given)
    mapping_text = given.pop("mapping_text", None)
    header = {"type": HEADER, "format": FORMAT_NAME, "version": FORMAT_VERSION}
    header.update({k: v for k, v in given.items() if k not in ("type", "format", "version")})
    if header.get("start_ns") is None:
        header["start_ns"] = time.monotonic_ns()
    header.setdefault("wall_start", datetime.now(timezone.utc).isoformat(timespec="milliseconds"))
    header["devices"] = _devices_table(header.get("devices") or ())
    header["mapping"] = _mapping_entry(header.get("mapping"), mapping_text)
    header.setdefault("face", "default")
    header.setdefault("rig", None)
    header.setdefault("program", {"name": "fas-control", "version": __version__,
                                  "python": platform.python_version(), "host": platform.node(),
                                  "pid": os.getpid()})
    return header


def _devices_table(devices) -> dict:
    """{alias: spec} from a dict, (alias, spec) pairs, {alias, spec} dicts or DeviceReaders."""
    if isinstance(devices, dict):
        return {str(a): str(s) for a, s in devices.items()}
    table = {}
    for d in devices:
        if isinstance(d, dict):
            table[str(d["alias"])] = str(d["spec"])
        elif isinstance(d, (tuple, list)):
            table[str(d[0])] = str(d[1])
        else:
            table[str(getattr(d, "alias", d))] = str(getattr(d, "spec", d))
    return table


def _mapping_entry(mapping, text: str | None):
    """The mapping used, as {path, sha256, text}, so a replay has it even if the file changed."""
    if isinstance(mapping, dict) or (mapping is None and text is None):
        return mapping
    path = None if mapping is None else str(mapping)
    if text is None:
        try:
            text = Path(path).read_text(encoding="utf-8")
        except OSError:
            return {"path": path, "sha256": None, "text": None}
    return {"path": path, "sha256": hashlib.sha256(text.encode("utf-8")).hexdigest(), "text": text}


def face_files(pipeline) -> dict:
    """What decides the face besides the mapping (issue 14.8): the AU library, the rig and the
    emotion presets a pipeline was built from, each as {path, sha256, text}, for the take header,
    so a replay uses what was recorded even after `au set` or an edited rig."""
    files = {"library": getattr(pipeline, "library_path", None),
             "rig": getattr(getattr(pipeline, "rig", None), "path", None),
             "emotions": getattr(pipeline, "emotions_path", None)}
    out = {}
    for kind, path in files.items():
        if path is None or str(path).startswith("<"):
            continue
        try:
            data = Path(path).read_bytes()
        except OSError:
            continue
        out[kind] = {"path": str(path), "sha256": hashlib.sha256(data).hexdigest(),
                     "text": data.decode("utf-8", errors="replace")}
    return out


def event_record(event: ControlEvent) -> dict:
    """The record of one control event."""
    return {"type": EVENT, "t_ns": event.t_ns, "device": event.device, "control": event.control,
            "raw": event.raw, "value": event.value, "kind": event.kind}


def _plain(value):
    """numpy scalars and arrays (a device may hand them over) as plain JSON values."""
    if hasattr(value, "tolist"):
        return value.tolist()
    raise TypeError(f"{type(value).__name__} is not JSON serialisable")


def encode(record: dict) -> bytes:
    """One record as a compact JSON line (floats keep their exact repr, so replays are bit-exact)."""
    return (json.dumps(record, separators=(",", ":"), ensure_ascii=False, allow_nan=False, default=_plain)
            + "\n").encode("utf-8")


_QUOTED: dict[str, str] = {}  # device, control and kind names as JSON strings (bounded cache)


def _quoted(text: str) -> str:
    found = _QUOTED.get(text)
    if found is None:
        if len(_QUOTED) > 4096:
            _QUOTED.clear()
        found = _QUOTED[text] = json.dumps(text, ensure_ascii=False)
    return found


def _number(x) -> str:
    """A plain int or a finite float as JSON (float repr, as json.dumps writes it); else ValueError."""
    kind = type(x)
    if kind is int:
        return str(x)
    if kind is float and math.isfinite(x):
        return repr(x)
    raise ValueError(f"not a plain finite number: {x!r}")


def encode_events(events) -> tuple[bytes, int]:
    """A batch of control events as JSON lines, the same bytes encode(event_record(e)) gives, about
    four times faster; returns (bytes, events that could not be encoded and were left out)."""
    lines = []
    bad = 0
    quoted, isfinite = _QUOTED, math.isfinite
    for e in events:
        try:
            raw, value = e.raw, e.value
            names = (quoted.get(e.device), quoted.get(e.control), quoted.get(e.kind))
            if None in names:
                if type(e.device) is not str or type(e.control) is not str or type(e.kind) is not str:
                    raise ValueError("not a plain event")
                names = (_quoted(e.device), _quoted(e.control), _quoted(e.kind))
            if type(e.t_ns) is not int:
                raise ValueError("not a plain event")
            raw_text = str(raw) if type(raw) is int else _number(raw)
            value_text = repr(value) if type(value) is float and isfinite(value) else _number(value)
            lines.append(f'{{"type":"event","t_ns":{e.t_ns},"device":{names[0]},"control":{names[1]},'
                         f'"raw":{raw_text},"value":{value_text},"kind":{names[2]}}}\n')
        except ValueError:
            try:
                lines.append(encode(event_record(e)).decode("utf-8"))
            except (ValueError, TypeError):
                bad += 1
    return "".join(lines).encode("utf-8"), bad


# What a value read from a log may be (issue 15.5: a log is input like any other)
MAX_AHEAD_NS = 7 * 24 * 3600 * 1_000_000_000  # a take lasts at most a week
MAX_BEHIND_NS = 3600 * 1_000_000_000  # an event may be stamped up to an hour before the header's start
MAX_FPS = 1000.0
MAX_NAME = 256  # characters in a device alias or control id
MAX_RAW = 2 ** 53  # raw values are device integers (or floats), far below this
KINDS = ("abs", "rel", "button")


def check_time(t_ns, start_ns: int, field: str = "t_ns") -> int:
    """An integer ns time within the take's possible span; ValueError saying what is wrong."""
    if not isinstance(t_ns, int) or isinstance(t_ns, bool):
        raise ValueError(f"{field} must be an integer, got {_short_repr(t_ns)}")
    if not start_ns - MAX_BEHIND_NS <= t_ns <= start_ns + MAX_AHEAD_NS:
        raise ValueError(f"{field} {_short_repr(t_ns)} is {(t_ns - start_ns) / 1e9:.3g} s from the take's start "
                         f"(a take spans at most {MAX_AHEAD_NS // 1_000_000_000 // 86400} days)")
    return t_ns


def check_fps(fps, field: str = "fps") -> float:
    """A frame rate 0 < fps <= 1000; ValueError otherwise."""
    if isinstance(fps, bool) or not isinstance(fps, (int, float)) or not 0 < fps <= MAX_FPS:
        raise ValueError(f"{field} {_short_repr(fps)} must be a number above 0 and at most {MAX_FPS:g}")
    return float(fps)


def _short_repr(value) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _name(rec: dict, key: str) -> str:
    value = rec[key]
    if not isinstance(value, str) or not 0 < len(value) <= MAX_NAME:
        raise ValueError(f"{key} must be a name of 1 to {MAX_NAME} characters, got {_short_repr(value)}")
    return value


def event_from_record(rec: dict, start_ns: int | None = None) -> ControlEvent:
    """A ControlEvent from its record, every field range-checked (t_ns within the take's span when
    start_ns is given); raises KeyError/TypeError/ValueError on a bad record."""
    raw = rec["raw"]
    if not isinstance(raw, (int, float)) or isinstance(raw, bool) or not abs(raw) <= MAX_RAW:
        raise ValueError(f"raw must be a finite number up to 2**53, got {_short_repr(raw)}")
    t_ns = rec["t_ns"]
    if start_ns is not None:
        check_time(t_ns, start_ns)
    elif not isinstance(t_ns, int) or isinstance(t_ns, bool):
        raise ValueError(f"t_ns must be an integer, got {_short_repr(t_ns)}")
    value = rec["value"]
    if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
        raise ValueError(f"value must be a finite number, got {_short_repr(value)}")
    kind = rec.get("kind", ABS)
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {', '.join(KINDS)}, got {_short_repr(kind)}")
    return ControlEvent(t_ns, _name(rec, "device"), _name(rec, "control"), raw, float(value), kind)


def parse_version(version, where: str) -> tuple[int, int]:
    """'1.2' -> (1, 2); a FasError saying where when it is not major.minor."""
    try:
        major, _, minor = str(version).partition(".")
        return int(major), int(minor or 0)
    except ValueError:
        raise FasError(f"{where}: header: version {version!r} is not major.minor") from None


def check_header(header, where: str) -> dict:
    """Validate a header record: our format, a major version this program reads."""
    if not isinstance(header, dict) or header.get("type") != HEADER:
        raise FasError(f"{where}:1: not a fas-control take log (the first line must be a header record)")
    if header.get("format") != FORMAT_NAME:
        raise FasError(f"{where}:1: format: {header.get('format')!r} is not {FORMAT_NAME!r}")
    major, _ = parse_version(header.get("version"), f"{where}:1")
    if major > SUPPORTED_MAJOR:
        raise FasError(f"{where}:1: version: take format {header.get('version')} is newer than this program "
                       f"reads ({SUPPORTED_MAJOR}.x); upgrade fas-control to replay it")
    if major < 1:
        raise FasError(f"{where}:1: version: take format {header.get('version')} is not supported "
                       f"(this program reads {SUPPORTED_MAJOR}.x)")
    start = header.get("start_ns")
    if not isinstance(start, int) or isinstance(start, bool) or not 0 <= start < 2 ** 63:
        raise FasError(f"{where}:1: start_ns: must be an integer from 0 to 2**63 (monotonic ns at the start of the take)")
    return header


def header_problems(header: dict, where: str) -> list[str]:
    """Check the header fields a replay uses; a bad one is removed (as if absent) and named."""
    problems = []
    checks = {"fps": check_fps, "resolution": _check_resolution}
    for key, check in checks.items():
        if header.get(key) is not None:
            try:
                check(header[key], key)
            except ValueError as exc:
                problems.append(f"{where}:1: header: {exc}; ignored")
                header.pop(key)
    return problems


def _check_resolution(value, field: str) -> int:
    if not isinstance(value, int) or isinstance(value, bool) or not 100 <= value <= 4_000_000:
        raise ValueError(f"{field} {_short_repr(value)} must be a vertex count from 100 to 4000000")
    return value
