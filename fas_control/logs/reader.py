"""read_take / open_take: a take log back as a header, the control events, the other records and any
problems; every value range-checked, a bad record skipped and counted."""
from __future__ import annotations

import json
import zlib
from pathlib import Path

from fas_control.errors import FasError
from fas_control.events import ControlEvent

from .format import (EVENT, FRAME, HEADER, check_fps, check_header, check_time, event_from_record,
                     header_problems)
from .take import Take

START = "start"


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


def read_header(path, problems: list[str]):
    """(header, lines): the checked header of a take log and an iterator over its remaining lines."""
    path = Path(path)
    try:
        lines = iter_lines(path, problems)
        first = next(lines, b"")
    except FileNotFoundError:
        raise FasError(f"{path}: no such take log") from None
    except IsADirectoryError:
        raise FasError(f"{path}: is a folder, not a take log") from None
    if not first.strip():
        raise FasError(f"{path}: empty file, not a take log")
    try:
        if len(first) > MAX_HEADER:
            raise ValueError("header too long")
        header = json.loads(first)
    except (ValueError, UnicodeDecodeError, RecursionError):
        raise FasError(f"{path}:1: the header line is not JSON; not a take log (or its start is damaged)") from None
    check_header(header, str(path))
    problems.extend(header_problems(header, str(path)))
    return header, lines


class Problems:
    """Skipped-record lines: the first MAX_PROBLEMS kept, the rest counted in one closing line."""

    def __init__(self, path):
        self.path, self.lines, self.count = path, [], 0
        self.read = 0  # records parsed (by parse_items)

    def __call__(self, line: str) -> None:
        self.count += 1
        if self.count <= MAX_PROBLEMS:
            self.lines.append(line)

    def summary(self) -> list[str]:
        more = self.count - MAX_PROBLEMS
        return self.lines + ([f"{self.path}: ... and {more} more records skipped"] if more > 0 else [])


_decode = json.JSONDecoder().decode  # json.loads on bytes would detect the encoding for every line


def parse_items(lines, path, start_ns: int, bad):
    """ControlEvents and record dicts (start, frame, action, end, unknown types) in file order from
    a take's lines after the header; a record that fails its checks is skipped and passed to `bad`."""
    for number, line in enumerate(lines, start=2):
        if not line.strip():
            continue
        try:
            if len(line) > MAX_LINE:
                raise ValueError(f"a record of {len(line)} bytes (at most {MAX_LINE})")
            rec = _decode(line.decode("utf-8"))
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
        bad.read += 1
        if kind == EVENT:
            try:
                event = event_from_record(rec, start_ns)
            except (KeyError, TypeError, ValueError) as exc:
                bad(f"{path}:{number}: event record skipped: {_short(exc)}")
                continue
            yield event
        elif kind == HEADER:
            bad(f"{path}:{number}: a second header record ignored")
        else:
            try:
                check_record(rec, start_ns)
            except (TypeError, ValueError) as exc:
                bad(f"{path}:{number}: {str(kind)[:20]} record skipped: {_short(exc)}")
                continue
            yield rec


def read_take(path) -> Take:
    """Read a whole take log (.jsonl or .jsonl.gz) into memory (open_take streams it instead).
    A truncated last record or corrupted line is skipped and listed in `problems`; unknown record
    types and fields are kept/ignored; a newer major format version raises FasError."""
    path = Path(path)
    problems: list[str] = []
    header, lines = read_header(path, problems)
    bad = Problems(path)
    stream = list(parse_items(lines, path, header["start_ns"], bad))
    events = [item for item in stream if isinstance(item, ControlEvent)]
    records = [item for item in stream if not isinstance(item, ControlEvent)]
    return Take(header, events, records, bad.summary() + problems, path, stream)


def open_take(path) -> "TakeFile":
    """A take log opened for streaming: the header now, the records as they are read (TakeFile)."""
    from .take import TakeFile

    return TakeFile(Path(path))


MAX_LINE = 1 << 20  # bytes in one record: a mapping text rides in the header, never in a record
MAX_HEADER = 64 << 20  # bytes in the header line (it embeds the mapping, AU library, rig and emotions)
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


def read_source(path, **options):
    """Any replay source by its extension: a take log (streamed, a TakeFile), an OpenFace CSV (.csv)
    or a MIDI file (.mid) (read whole, a Take)."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".csv":
        from .openface import read_openface
        return read_openface(path, **{k: v for k, v in options.items() if k in ("known_aus", "min_confidence")})
    if suffix in (".mid", ".midi", ".smf"):
        from .midifile import read_midi_file
        return read_midi_file(path, **{k: v for k, v in options.items() if k in ("device",)})
    return open_take(path)
