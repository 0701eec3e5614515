"""A take as replay sees it: `Take` (everything in memory: imports, tests) and `TakeFile` (a log
streamed from disk, so a long take never sits in memory); `FrameMark`, a live frame in the log.

Both offer the streaming interface replay uses: `iter_items(until_ns)`, `start_record()`,
`has_frame_marks()`, `first_frame_ns()`, `start_ns`, `end_ns`."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

from fas_control.events import ControlEvent

from .format import END, FRAME

REORDER_NS = 1_000_000_000  # a log's events are in time order to within this (a frame, in practice)
HEAD_ITEMS = 2000  # records read from the start of a log for its start record and first frame
TAIL_BYTES = 1 << 16  # bytes read from the end of a plain log for its end


@dataclass(frozen=True)
class FrameMark:
    """A frame the live loop computed: its index and deadline (logged between the events)."""

    k: int
    t_ns: int


@dataclass(frozen=True)
class BatchMark:
    """Where the live loop applied a batch of events between frames (an `actuate` record: with actuators,
    events are applied as they arrive); frames_from_marks feeds the same batches."""

    t_ns: int


def is_frame_mark(rec) -> bool:
    return (isinstance(rec, dict) and rec.get("type") == FRAME and isinstance(rec.get("k"), int)
            and isinstance(rec.get("t_ns"), int))


def stop_after(items, until_ns: int | None) -> Iterator:
    """Items in file order up to `until_ns`: ends at the first frame record past it, or at an event
    more than REORDER_NS past it (so --to never reads the rest of a long take)."""
    for item in items:
        if until_ns is not None:
            if isinstance(item, ControlEvent):
                if item.t_ns > until_ns + REORDER_NS:
                    return
            elif item.get("type") == FRAME and isinstance(item.get("t_ns"), int) and item["t_ns"] > until_ns:
                yield item
                return
        yield item


class _Streaming:
    """The streaming interface in terms of iter_items and the header."""

    header: dict

    @property
    def start_ns(self) -> int:
        return int(self.header["start_ns"])

    @property
    def duration_s(self) -> float:
        return (self.end_ns - self.start_ns) / 1e9

    def start_record(self) -> dict | None:
        """The live loop's `start` record (it comes before the first event)."""
        for item in self._head():
            if isinstance(item, dict) and item.get("type") == "start":
                return item
        return None

    def has_frame_marks(self) -> bool:
        return self.first_frame_ns() is not None

    def first_frame_ns(self) -> int | None:
        return next((item["t_ns"] for item in self._head() if is_frame_mark(item)), None)

    def _head(self) -> list:
        head = getattr(self, "_head_items", None)
        if head is None:
            head = self._head_items = []
            for item in self.iter_items():
                head.append(item)
                if len(head) >= HEAD_ITEMS or is_frame_mark(item):
                    break
        return head

    def marked_items(self, until_ns: int | None = None) -> Iterator:
        """Events, FrameMarks and BatchMarks (actuator evaluations) in the order the live loop logged
        them (for frames_from_marks)."""
        for item in self.iter_items(until_ns):
            if isinstance(item, ControlEvent):
                yield item
            elif is_frame_mark(item):
                yield FrameMark(item["k"], item["t_ns"])
            elif item.get("type") == "actuate" and isinstance(item.get("t_ns"), int):
                yield BatchMark(item["t_ns"])

    def frame_marks(self) -> list[FrameMark]:
        """The live loop's frame records as FrameMarks, in file order."""
        return [item for item in self.marked_items() if isinstance(item, FrameMark)]

    def iter_events(self, until_ns: int | None = None) -> Iterator[ControlEvent]:
        return (item for item in self.iter_items(until_ns) if isinstance(item, ControlEvent))


@dataclass
class Take(_Streaming):
    """A recorded (or imported) take in memory: `events` in file order, `records` the non-event
    records (start, frame, action, end and unknown types, as dicts), `problems` one line each
    (file:line: what), `stream` events and records interleaved in file order (when read from a file)."""

    header: dict
    events: list[ControlEvent]
    records: list[dict] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)
    path: Path | None = None
    stream: list | None = None

    def iter_items(self, until_ns: int | None = None) -> Iterator:
        if self.stream is not None:
            return stop_after(iter(self.stream), until_ns)
        return stop_after(_by_time(self.events, self.records), until_ns)

    def _head(self) -> list:
        if self.stream is None:  # an import: records are not interleaved, look at all of them
            return list(self.records)
        return super()._head()

    @property
    def end_ns(self) -> int:
        """The end of the take: its end record, else its last event or record."""
        ends = [r["t_ns"] for r in self.records if r.get("type") == END and isinstance(r.get("t_ns"), int)]
        times = [e.t_ns for e in self.events] + [r["t_ns"] for r in self.records if isinstance(r.get("t_ns"), int)]
        return max(ends) if ends else max(times, default=self.start_ns)


def _by_time(events, records):
    """Events in order, each timed record before the first event later than it (untimed last)."""
    timed = sorted((r for r in records if isinstance(r.get("t_ns"), int)), key=lambda r: r["t_ns"])
    i = 0
    for event in events:
        while i < len(timed) and timed[i]["t_ns"] < event.t_ns:
            yield timed[i]
            i += 1
        yield event
    yield from timed[i:]
    yield from (r for r in records if not isinstance(r.get("t_ns"), int))


class TakeFile(_Streaming):
    """A take log read as a stream: the header at once; `iter_items()` reads the file again each
    time, one record at a time, so memory does not grow with the take. `events`, `records` and
    `stream` read it all into memory (for the few uses that need every event at once).
    Problems found while streaming are appended to `problems`."""

    def __init__(self, path: Path):
        from .reader import Problems, read_header

        self.path = Path(path)
        self._header_problems: list[str] = []
        self.header, lines = read_header(self.path, self._header_problems)
        close = getattr(lines, "close", None)
        if close is not None:
            close()
        self._bad = Problems(self.path)
        self._full: Take | None = None
        self._end_ns: int | None = None
        self._furthest = -1  # items read by the pass whose problems are reported

    @property
    def problems(self) -> list[str]:
        """The header's problems and those of the pass that read furthest into the file."""
        if self._full is not None:
            return self._full.problems
        return self._bad.summary() + self._header_problems

    def iter_items(self, until_ns: int | None = None) -> Iterator:
        from .reader import Problems, parse_items, read_header

        bad = Problems(self.path)
        _, lines = read_header(self.path, [])  # its problems were noted when the take was opened
        try:
            items = parse_items(lines, self.path, self.start_ns, bad)
            yield from (items if until_ns is None else stop_after(items, until_ns))
        finally:
            if bad.read >= self._furthest:
                self._furthest, self._bad = bad.read, bad
            close = getattr(lines, "close", None)
            if close is not None:
                close()

    def _load(self) -> Take:
        if self._full is None:
            from .reader import read_take

            self._full = read_take(self.path)
        return self._full

    @property
    def events(self) -> list[ControlEvent]:
        return self._load().events

    @property
    def records(self) -> list[dict]:
        return self._load().records

    @property
    def stream(self) -> list:
        return self._load().stream

    @property
    def end_ns(self) -> int:
        """The end record's time, else the latest time in the log: from the file's last 64 KB when it
        is plain text (no need to read it all), else from one pass over it."""
        if self._end_ns is None:
            self._end_ns = self._tail_end() if not _is_gzip(self.path) else None
            if self._end_ns is None:
                ends, latest = [], self.start_ns
                for item in self.iter_items():
                    t = item.t_ns if isinstance(item, ControlEvent) else item.get("t_ns")
                    if isinstance(t, int):
                        latest = max(latest, t)
                        if isinstance(item, dict) and item.get("type") == END:
                            ends.append(t)
                self._end_ns = max(ends) if ends else latest
        return self._end_ns

    def _tail_end(self) -> int | None:
        from .reader import Problems, parse_items

        size = self.path.stat().st_size
        with open(self.path, "rb") as fh:
            fh.seek(max(0, size - TAIL_BYTES))
            tail = fh.read()
        lines = tail.split(b"\n")
        if size > TAIL_BYTES:
            lines = lines[1:]  # the first is cut
        items = list(parse_items((line + b"\n" for line in lines if line.strip()), self.path, self.start_ns,
                                 Problems(self.path)))
        ends = [i["t_ns"] for i in items if isinstance(i, dict) and i.get("type") == END and isinstance(i.get("t_ns"), int)]
        if ends:
            return max(ends)
        if size > TAIL_BYTES:
            return None  # a take without an end record (killed): one pass finds its latest time
        times = [i.t_ns if isinstance(i, ControlEvent) else i.get("t_ns") for i in items]
        return max((t for t in times if isinstance(t, int)), default=self.start_ns)


def _is_gzip(path: Path) -> bool:
    with open(path, "rb") as fh:
        return fh.read(2) == b"\x1f\x8b"
