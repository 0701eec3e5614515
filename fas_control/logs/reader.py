"""read_take: a take log back as a header, the control events, the other records and any problems."""
from __future__ import annotations

import json
import zlib
from dataclasses import dataclass, field
from pathlib import Path

from fas_control.errors import FasError
from fas_control.events import ControlEvent

from .format import (END, EVENT, FRAME, HEADER, check_fps, check_header, check_time, event_from_record,
                     header_problems)

START = "start"


@dataclass
class Take:
    """A recorded (or imported) take: `events` in file order, `records` the non-event records
    (start, frame, action, end and unknown types, as dicts), `problems` one line each
    (file:line: what), `stream` events and records interleaved in file order (when read from a file)."""

    header: dict
    events: list[ControlEvent]
    records: list[dict] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)
    path: Path | None = None
    stream: list | None = None

    def frame_marks(self) -> list:
        """The live loop's frame records as fas_control.pipeline.FrameMark, in file order."""
        from fas_control.pipeline import FrameMark

        return [FrameMark(int(r["k"]), int(r["t_ns"])) for r in self.records
                if r.get("type") == FRAME and isinstance(r.get("k"), int) and isinstance(r.get("t_ns"), int)]

    def marked_items(self) -> list:
        """Events, FrameMarks and BatchMarks (actuator evaluations) in the order the live loop logged them
        (for frames_from_marks)."""
        from fas_control.pipeline import BatchMark, FrameMark

        items = []
        for item in self.stream if self.stream is not None else self.events:
            if isinstance(item, ControlEvent):
                items.append(item)
            elif item.get("type") == FRAME and isinstance(item.get("k"), int) and isinstance(item.get("t_ns"), int):
                items.append(FrameMark(item["k"], item["t_ns"]))
            elif item.get("type") == "actuate" and isinstance(item.get("t_ns"), int):
                items.append(BatchMark(item["t_ns"]))
        return items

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


CHUNK = 1 << 20  # bytes read at a time
SLICE = 1 << 14  # compressed bytes decompressed at a time


def iter_lines(path: Path, problems: list[str]):
    """The file's lines (bytes, with their newline), gunzipped when it is gzip, read in chunks so a
    long take never sits in memory whole; a cut-off gzip stream gives what it holds and a problem."""
    with open(path, "rb") as fh:
        if fh.read(2) != b"\x1f\x8b":
            fh.seek(0)
            yield from fh
            return
        fh.seek(0)
        decomp = zlib.decompressobj(wbits=31)
        rest = b""
        size = 0
        corrupt = False
        while not corrupt and not decomp.eof and (chunk := fh.read(CHUNK)):
            for at in range(0, len(chunk), SLICE):  # small slices: a damaged block loses little before it
                try:
                    data = rest + decomp.decompress(chunk[at:at + SLICE])
                except zlib.error as exc:
                    problems.append(f"{path}: compressed data is corrupt near byte {size + at} ({exc}); "
                                    f"read what came before")
                    corrupt, rest = True, b""
                    break
                *lines, rest = data.split(b"\n")
                for line in lines:
                    yield line + b"\n"
                if decomp.eof:
                    break
            size += len(chunk)
        if not decomp.eof and not corrupt:
            problems.append(f"{path}: compressed file is cut off after {size} bytes; read what it holds")
        if rest:
            yield rest


def read_take(path) -> Take:
    """Read a take log (.jsonl or .jsonl.gz). A truncated last record or corrupted line is skipped
    and listed in `problems`; unknown record types and fields are kept/ignored; a newer major
    format version raises FasError."""
    path = Path(path)
    problems: list[str] = []
    try:
        lines = iter_lines(path, problems)
        first = next(lines, b"")
    except FileNotFoundError:
        raise FasError(f"{path}: no such take log") from None
    if not first.strip():
        raise FasError(f"{path}: empty file, not a take log")
    try:
        header = json.loads(first)
    except (ValueError, UnicodeDecodeError, RecursionError):
        raise FasError(f"{path}:1: the header line is not JSON; not a take log (or its start is damaged)") from None
    check_header(header, str(path))
    problems.extend(header_problems(header, str(path)))
    start_ns = header["start_ns"]
    events: list[ControlEvent] = []
    records: list[dict] = []
    stream: list = []
    skipped: list[str] = []  # one line per skipped record, the first MAX_PROBLEMS of them
    skipped_count = 0

    def bad(line: str) -> None:
        nonlocal skipped_count
        skipped_count += 1
        if skipped_count <= MAX_PROBLEMS:
            skipped.append(line)

    for number, line in enumerate(lines, start=2):
        if not line.strip():
            continue
        try:
            if len(line) > MAX_LINE:
                raise ValueError(f"a record of {len(line)} bytes (at most {MAX_LINE})")
            rec = json.loads(line)
            if not isinstance(rec, dict):
                raise ValueError("not a JSON object")
        except RecursionError:
            bad(f"{path}:{number}: corrupted record skipped (nested too deeply)")
            continue
        except (ValueError, UnicodeDecodeError) as exc:
            if not line.endswith(b"\n"):  # only the last line can lack its newline
                bad(f"{path}:{number}: truncated last record ({len(line)} bytes, no newline) skipped; "
                                f"the take ends at the record before it")
            else:
                bad(f"{path}:{number}: corrupted record skipped ({_short(exc)})")
            continue
        kind = rec.get("type")
        if kind == EVENT:
            try:
                event = event_from_record(rec, start_ns)
            except (KeyError, TypeError, ValueError) as exc:
                bad(f"{path}:{number}: event record skipped: {_short(exc)}")
                continue
            events.append(event)
            stream.append(event)
        elif kind == HEADER:
            bad(f"{path}:{number}: a second header record ignored")
        else:
            try:
                check_record(rec, start_ns)
            except (TypeError, ValueError) as exc:
                bad(f"{path}:{number}: {str(kind)[:20]} record skipped: {_short(exc)}")
                continue
            records.append(rec)  # start, frame, action, end, or a type from a newer minor version
            stream.append(rec)
    if skipped_count > MAX_PROBLEMS:
        skipped.append(f"{path}: ... and {skipped_count - MAX_PROBLEMS} more records skipped")
    return Take(header, events, records, skipped + problems, path, stream)


MAX_LINE = 1 << 20  # bytes in one record: a mapping text rides in the header, never in a record
MAX_PROBLEMS = 50  # problem lines kept; the rest are counted in one line


def check_record(rec: dict, start_ns: int) -> None:
    """Range-check the fields replay reads from a non-event record (a time, a frame index, an fps)."""
    if "t_ns" in rec:
        check_time(rec["t_ns"], start_ns)
    if rec.get("type") == FRAME and "k" in rec:
        k = rec["k"]
        if not isinstance(k, int) or isinstance(k, bool) or not 0 <= k <= 10 ** 9:
            raise ValueError(f"k must be a frame index from 0 to 1e9, got {k!r:.40}")
    if rec.get("type") == START and rec.get("fps") is not None:
        check_fps(rec["fps"])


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
