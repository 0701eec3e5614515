"""read_take: a take log back as a header, the control events, the other records and any problems."""
from __future__ import annotations

import gzip
import json
import zlib
from dataclasses import dataclass, field
from pathlib import Path

from fas_control.errors import FasError
from fas_control.events import ControlEvent

from .format import END, EVENT, HEADER, check_header, event_from_record


@dataclass
class Take:
    """A recorded (or imported) take: `events` in file order, `records` the non-event records
    (frame, action, end and unknown types, as dicts), `problems` one line each (file:line: what)."""

    header: dict
    events: list[ControlEvent]
    records: list[dict] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)
    path: Path | None = None

    @property
    def start_ns(self) -> int:
        return int(self.header["start_ns"])

    @property
    def end_ns(self) -> int:
        """The end of the take: its end record, else its last event or record."""
        ends = [r["t_ns"] for r in self.records if r.get("type") == END and isinstance(r.get("t_ns"), int)]
        times = [e.t_ns for e in self.events] + [r["t_ns"] for r in self.records if isinstance(r.get("t_ns"), int)]
        return max(ends) if ends else max(times, default=self.start_ns)

    @property
    def duration_s(self) -> float:
        return (self.end_ns - self.start_ns) / 1e9


def read_bytes(path: Path) -> tuple[bytes, list[str]]:
    """The file's bytes, gunzipped when it is gzip; a cut-off gzip stream gives what it holds and a problem."""
    data = path.read_bytes()
    if not data.startswith(b"\x1f\x8b"):
        return data, []
    decomp = zlib.decompressobj(wbits=31)
    try:
        out = decomp.decompress(data)
    except zlib.error as exc:
        return b"", [f"{path}: compressed data is corrupt ({exc}); nothing could be read"]
    if not decomp.eof:
        return out, [f"{path}: compressed file is cut off after {len(data)} bytes; read what it holds"]
    return out, []


def read_take(path) -> Take:
    """Read a take log (.jsonl or .jsonl.gz). A truncated last record or corrupted line is skipped
    and listed in `problems`; unknown record types and fields are kept/ignored; a newer major
    format version raises FasError."""
    path = Path(path)
    try:
        data, problems = read_bytes(path)
    except FileNotFoundError:
        raise FasError(f"{path}: no such take log") from None
    lines = data.split(b"\n")
    complete_end = data.endswith(b"\n")
    if complete_end:
        lines.pop()  # the empty string after the final newline
    if not lines or not lines[0].strip():
        raise FasError(f"{path}: empty file, not a take log")
    try:
        header = json.loads(lines[0])
    except (ValueError, UnicodeDecodeError):
        raise FasError(f"{path}:1: the header line is not JSON; not a take log (or its start is damaged)") from None
    check_header(header, str(path))
    events: list[ControlEvent] = []
    records: list[dict] = []
    last = len(lines)
    for number, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        is_last_unterminated = number == last and not complete_end
        try:
            rec = json.loads(line)
            if not isinstance(rec, dict):
                raise ValueError("not a JSON object")
        except (ValueError, UnicodeDecodeError) as exc:
            if is_last_unterminated:
                problems.append(f"{path}:{number}: truncated last record ({len(line)} bytes, no newline) skipped; "
                                f"the take ends at the record before it")
            else:
                problems.append(f"{path}:{number}: corrupted record skipped ({_short(exc)})")
            continue
        kind = rec.get("type")
        if kind == EVENT:
            try:
                events.append(event_from_record(rec))
            except (KeyError, TypeError, ValueError) as exc:
                problems.append(f"{path}:{number}: event record skipped: {_short(exc)}")
        elif kind == HEADER:
            problems.append(f"{path}:{number}: a second header record ignored")
        else:
            records.append(rec)  # frame, action, end, or a type from a newer minor version
    return Take(header, events, records, problems, path)


def _short(exc: BaseException) -> str:
    text = str(exc) if not isinstance(exc, KeyError) else f"missing field {exc}"
    return text.splitlines()[0][:120]


def read_source(path, **options) -> Take:
    """Any replay source by its extension: a take log, an OpenFace CSV (.csv) or a MIDI file (.mid)."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".csv":
        from .openface import read_openface
        return read_openface(path, **{k: v for k, v in options.items() if k in ("known_aus", "min_confidence")})
    if suffix in (".mid", ".midi", ".smf"):
        from .midifile import read_midi_file
        return read_midi_file(path, **{k: v for k, v in options.items() if k in ("device",)})
    return read_take(path)
