"""The take log format: JSON Lines, one header line, then one record per line (docs/logs.md)."""
from __future__ import annotations

import hashlib
import json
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
    """A take header: format version, devices [{alias, spec}], mapping (path, text, sha256),
    face spec, rig identity, monotonic start time and wall-clock start."""
    mapping = None
    if mapping_path is not None or mapping_text is not None:
        if mapping_text is None:
            mapping_text = Path(mapping_path).read_text(encoding="utf-8")
        mapping = {"path": str(mapping_path) if mapping_path is not None else None,
                   "sha256": hashlib.sha256(mapping_text.encode("utf-8")).hexdigest(),
                   "text": mapping_text}
    header = {
        "type": HEADER,
        "format": FORMAT_NAME,
        "version": FORMAT_VERSION,
        "start_ns": time.monotonic_ns() if start_ns is None else int(start_ns),
        "wall_start": datetime.now(timezone.utc).isoformat(timespec="milliseconds"),
        "devices": [_device_entry(d) for d in devices],
        "mapping": mapping,
        "face": face,
        "rig": rig,
        "program": {"name": "fas-control", "version": __version__, "python": platform.python_version(),
                    "host": platform.node(), "pid": os.getpid()},
    }
    header.update(extra)
    return header


def _device_entry(d) -> dict:
    """A device as {alias, spec}: from a dict, an (alias, spec) pair or a DeviceReader."""
    if isinstance(d, dict):
        return dict(d)
    if isinstance(d, (tuple, list)):
        return {"alias": d[0], "spec": d[1]}
    return {"alias": getattr(d, "alias", str(d)), "spec": getattr(d, "spec", str(d))}


def event_record(event: ControlEvent) -> dict:
    """The record of one control event."""
    return {"type": EVENT, "t_ns": event.t_ns, "device": event.device, "control": event.control,
            "raw": event.raw, "value": event.value, "kind": event.kind}


def encode(record: dict) -> bytes:
    """One record as a compact JSON line (floats keep their exact repr, so replays are bit-exact)."""
    return (json.dumps(record, separators=(",", ":"), ensure_ascii=False, allow_nan=False) + "\n").encode("utf-8")


def event_from_record(rec: dict) -> ControlEvent:
    """A ControlEvent from its record; raises KeyError/TypeError/ValueError on a bad record."""
    raw = rec["raw"]
    if not isinstance(raw, (int, float)) or isinstance(raw, bool):
        raise ValueError(f"raw must be a number, got {raw!r}")
    t_ns = rec["t_ns"]
    if not isinstance(t_ns, int) or isinstance(t_ns, bool):
        raise ValueError(f"t_ns must be an integer, got {t_ns!r}")
    return ControlEvent(t_ns, str(rec["device"]), str(rec["control"]), raw, float(rec["value"]),
                        str(rec.get("kind", ABS)))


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
    if not isinstance(header.get("start_ns"), int):
        raise FasError(f"{where}:1: start_ns: must be an integer (monotonic ns at the start of the take)")
    return header
