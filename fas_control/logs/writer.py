"""TakeWriter: a background thread writes the take log; `write` only puts on a queue."""
from __future__ import annotations

import gzip
import logging
import os
import queue
import shutil
import threading
import time
from pathlib import Path

from fas_control.errors import FasError
from fas_control.events import ControlEvent
from fas_control.outfiles import make_parent

from .format import END, MAX_AHEAD_NS, check_header, encode, encode_events, event_record, normalize_header

log = logging.getLogger("fas_control.logs")
FLUSH_INTERVAL_S = 0.1  # at most this much of a take is lost on kill -9 or power loss
_CLOSE = object()


class TakeWriter:
    """Writes a take log (JSON Lines) from a background thread.

    `write(event)` and `write_record(type, **fields)` never block (a SimpleQueue put). The thread
    flushes and fsyncs whenever data is pending and FLUSH_INTERVAL_S has passed since the last
    flush, so at most the last 100 ms are lost, and fsync runs at most every 100 ms.
    """

    def __init__(self, path, header: dict, *, compress: bool = False, flush_interval: float = FLUSH_INTERVAL_S,
                 exclusive: bool = False):
        self.path = Path(path)
        self.header = check_header(normalize_header(header), str(self.path))
        self.compress = compress
        self.flush_interval = flush_interval
        self.final_path = self.path
        self.events_written = 0
        self.records_written = 0
        self.flushes = 0
        self.skipped = 0  # records that could not be encoded (e.g. a NaN value); see skip_reason
        self.skip_reason = ""
        self.error: BaseException | None = None
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        self._closed = False
        self._wrote_end = False
        make_parent(self.path)
        try:  # opened here so a bad path fails at once; the thread writes
            self._file = self._open_exclusive() if exclusive else open(self.path, "wb")
        except OSError as exc:
            raise FasError(f"{self.path}: cannot write the take log: {exc.strerror or exc}") from None
        self._thread = threading.Thread(target=self._run, name=f"take-writer:{self.path.name}", daemon=True)
        self._thread.start()

    def _open_exclusive(self):
        """Create the log, never opening a file that exists (another take that took the name between
        the check and now): the next free NAME-N.EXT instead, said in the log."""
        from fas_control.paths import unused_path

        while True:
            try:
                return open(self.path, "xb")
            except FileExistsError:
                taken, (self.path, _) = self.path, unused_path(self.path)
                self.final_path = self.path
                log.warning("%s was created meanwhile; recording to %s instead", taken, self.path)

    # --- producer side (frame loop, reader threads) ------------------------------------------
    def write(self, event: ControlEvent) -> None:
        """Queue one control event for the log; never blocks."""
        self._queue.put(event)

    def write_many(self, events: list[ControlEvent]) -> None:
        """Queue a batch of control events (one frame's) for the log; never blocks. The list is
        handed over: the caller must not change it afterwards."""
        self._queue.put(events if type(events) is list else list(events))  # the caller hands it over

    def write_record(self, type: str, **fields) -> None:
        """Queue another record, e.g. write_record("frame", k=k, t_ns=deadline)."""
        self._wrote_end = self._wrote_end or type == END
        self._queue.put({"type": type, **fields})

    def close(self, *, compress: bool | None = None) -> Path:
        """Write the end record, flush, stop the thread; gzip the file if asked. Returns the final path."""
        if self._closed:
            return self.final_path
        self._closed = True
        if not self._wrote_end:  # (kept within the span a reader accepts, for a header with a made-up start)
            end = min(time.monotonic_ns(), self.header["start_ns"] + MAX_AHEAD_NS)
            self._queue.put({"type": END, "t_ns": end})
        self._queue.put(_CLOSE)
        self._thread.join()
        try:
            self._file.close()  # flushes what is still buffered: a full disk can fail here too
        except OSError as exc:
            if self.error is None:
                self.error = exc
        if self.error is not None:
            raise FasError(f"{self.path}: writing the take failed: {self.error}")
        if self.skipped:
            log.warning("%s: %d records could not be written (%s)", self.path, self.skipped, self.skip_reason)
        if self.compress if compress is None else compress:
            self.final_path = compress_file(self.path)
        return self.final_path

    def __enter__(self) -> "TakeWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # --- the writer thread -------------------------------------------------------------------
    def _run(self) -> None:
        last_flush = time.monotonic() - self.flush_interval
        pending = self._write_item(self.header)
        self.records_written = 0
        while True:
            try:
                if pending:
                    item = self._queue.get(timeout=max(0.0, last_flush + self.flush_interval - time.monotonic()))
                else:
                    item = self._queue.get()
            except queue.Empty:
                item = None
            if item is _CLOSE:
                self._sync()
                return
            if item is not None:
                pending = self._write_item(item) or pending
            if pending and time.monotonic() - last_flush >= self.flush_interval:
                self._sync()
                self.flushes += 1
                last_flush = time.monotonic()
                pending = False

    def _write_item(self, item) -> bool:
        if self.error is not None:
            return False
        if isinstance(item, list):  # a frame's events, encoded in one go
            if self.error is not None:
                return False
            data, bad = encode_events(item)
            if bad:
                self.skipped += bad
                self.skip_reason = "an event value that is not a finite number"
            try:
                self._file.write(data)
            except OSError as exc:
                self._fail(exc)
                return False
            self.events_written += len(item) - bad
            self.records_written += len(item) - bad
            return bool(data)
        try:
            if isinstance(item, ControlEvent):
                self._file.write(encode(event_record(item)))
                self.events_written += 1
            else:
                self._file.write(encode(item))
            self.records_written += 1
            return True
        except (ValueError, TypeError) as exc:  # one unwritable record (a NaN value): skipped and counted
            self.skipped += 1
            self.skip_reason = f"{type(exc).__name__}: {exc}"
            return False
        except OSError as exc:  # disk full, device gone: reported at once, the take goes on
            self._fail(exc)
            return False

    def _sync(self) -> None:
        try:
            self._file.flush()
            os.fsync(self._file.fileno())
        except OSError as exc:
            self._fail(exc)

    def _fail(self, exc: OSError) -> None:
        """The first write failure: say so at once, naming the file; later records are not written."""
        if self.error is None:
            self.error = exc
            log.error("%s: writing the take log failed: %s; the take goes on, unrecorded from here",
                      self.path, exc.strerror or exc)


def compress_file(path) -> Path:
    """Gzip a finished take to PATH.gz (atomically) and remove the plain file."""
    path = Path(path)
    target = path.with_name(path.name + ".gz")
    tmp = target.with_name(target.name + ".part")
    with open(path, "rb") as src, gzip.open(tmp, "wb", compresslevel=6) as dst:
        shutil.copyfileobj(src, dst, 1 << 20)
    os.replace(tmp, target)
    path.unlink()
    return target


def write_take(path, take, *, compress: bool = False) -> Path:
    """Write a whole Take (an imported OpenFace CSV or MIDI file, or a log to copy or compress) as a
    take log: in its file order when it has one, else records placed by time among the events."""
    writer = TakeWriter(path, take.header, compress=compress)
    for item in take.iter_items():  # streamed from a log, placed by time for an import
        if isinstance(item, ControlEvent):
            writer.write(item)
        else:
            fields = dict(item)
            writer.write_record(fields.pop("type"), **fields)
    return writer.close()
