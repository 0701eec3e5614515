"""Take logs: write/read round trip, flushing, truncated and corrupted files, version refusal."""
from __future__ import annotations

import gzip
import json
import threading
import time

import pytest
from hypothesis import given, settings, strategies as st

from fas_control.errors import FasError
from fas_control.events import ControlEvent
from fas_control.logs import FORMAT_VERSION, TakeWriter, make_header, read_take
from fas_control.logs.format import encode


def _events(n: int, start_ns: int = 1_000_000_000) -> list[ControlEvent]:
    return [ControlEvent(start_ns + i * 1_234_567, "faders", f"ch1.cc{i % 8}", i % 128, (i % 128) / 127,
                         "abs" if i % 5 else "button") for i in range(n)]


def _write(path, events, **header_extra):
    header = make_header(devices=[("faders", "sim:midi")], face="default", start_ns=events[0].t_ns if events else 0,
                         **header_extra)
    with TakeWriter(path, header) as w:
        for e in events:
            w.write(e)
    return header


def test_round_trip_every_event_and_header(tmp_path):
    events = _events(500)
    header = _write(tmp_path / "take.jsonl", events, mapping_text="[bindings]\n")
    take = read_take(tmp_path / "take.jsonl")
    assert take.events == events
    assert take.problems == []
    assert take.header["devices"] == {"faders": "sim:midi"}
    assert take.header["mapping"]["text"] == "[bindings]\n"
    assert take.header["version"] == FORMAT_VERSION
    assert take.start_ns == header["start_ns"]
    assert [r["type"] for r in take.records] == ["end"]


@settings(max_examples=30, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 7 * 86400 * 10**9), st.text(min_size=1, max_size=8), st.integers(-2**31, 2**31),
                          st.floats(allow_nan=False, allow_infinity=False)), max_size=20))
def test_values_survive_bit_exact(tmp_path_factory, rows):
    path = tmp_path_factory.mktemp("h") / "t.jsonl"
    events = [ControlEvent(t, "d", c, raw, v, "abs") for t, c, raw, v in rows]
    with TakeWriter(path, make_header(start_ns=0)) as w:
        for e in events:
            w.write(e)
    assert read_take(path).events == events


def test_compressed_take_reads_the_same(tmp_path):
    events = _events(300)
    header = make_header(start_ns=events[0].t_ns)
    w = TakeWriter(tmp_path / "take.jsonl", header, compress=True)
    for e in events:
        w.write(e)
    final = w.close()
    assert final.name == "take.jsonl.gz" and not (tmp_path / "take.jsonl").exists()
    assert gzip.decompress(final.read_bytes()).splitlines()[0].startswith(b'{"type":"header"')
    assert read_take(final).events == events


def test_other_records_kept_in_order(tmp_path):
    header = make_header(start_ns=0)
    with TakeWriter(tmp_path / "t.jsonl", header) as w:
        w.write_record("frame", index=0, t_ns=10)
        w.write(ControlEvent(11, "a", "x", 1, 0.5))
        w.write_record("action", t_ns=12, name="snapshot")
        w.write_record("frame", index=1, t_ns=20)
    take = read_take(tmp_path / "t.jsonl")
    assert [(r["type"], r.get("index")) for r in take.records] == [("frame", 0), ("action", None), ("frame", 1), ("end", None)]
    assert len(take.events) == 1


def test_flushes_while_the_take_runs(tmp_path):
    path = tmp_path / "live.jsonl"
    w = TakeWriter(path, make_header(start_ns=0))
    w.write(ControlEvent(5, "a", "ch1.cc1", 3, 3 / 127))
    time.sleep(0.3)  # the writer must have flushed without close()
    visible = read_take(path)
    assert visible.events == [ControlEvent(5, "a", "ch1.cc1", 3, 3 / 127)]
    w.close()


def test_write_does_not_block_when_the_disk_stalls(tmp_path, monkeypatch):
    w = TakeWriter(tmp_path / "t.jsonl", make_header(start_ns=0))
    stall = threading.Event()
    real_write = w._write_item
    monkeypatch.setattr(w, "_write_item", lambda item: stall.wait() and real_write(item))
    for e in _events(5000):
        w.write(e)  # would hang here if write() waited for the (stalled) writer thread
    assert w.events_written == 0
    stall.set()
    w.close()
    assert w.events_written == 5000 and len(read_take(w.path).events) == 5000


def test_truncated_last_record_skipped_and_reported(tmp_path):
    path = tmp_path / "t.jsonl"
    events = _events(50)
    _write(path, events)
    data = path.read_bytes()
    lines = data.split(b"\n")
    # drop the end record and cut the last event in half
    cut = b"\n".join(lines[:-3]) + b"\n" + lines[-3][: len(lines[-3]) // 2]
    path.write_bytes(cut)
    take = read_take(path)
    assert take.events == events[:-1]
    assert len(take.problems) == 1 and "truncated last record" in take.problems[0]
    assert f"t.jsonl:{len(lines) - 2}:" in take.problems[0]


def test_corrupted_lines_reported_with_line_number(tmp_path):
    path = tmp_path / "t.jsonl"
    events = _events(10)
    _write(path, events)
    lines = path.read_bytes().split(b"\n")
    lines[3] = b"\x00\x00garbage{"
    lines[5] = b'{"type":"event","t_ns":"soon","device":"a","control":"b","raw":1,"value":1}'
    path.write_bytes(b"\n".join(lines))
    take = read_take(path)
    assert take.events == [e for i, e in enumerate(events) if i + 2 not in (4, 6)]
    assert any(":4: corrupted record" in p for p in take.problems)
    assert any(":6: event record skipped" in p and "t_ns" in p for p in take.problems)


def test_cut_off_gzip_still_reads(tmp_path):
    events = _events(2000)
    w = TakeWriter(tmp_path / "t.jsonl", make_header(start_ns=0), compress=True)
    for e in events:
        w.write(e)
    final = w.close()
    data = final.read_bytes()
    final.write_bytes(data[: len(data) * 2 // 3])
    take = read_take(final)
    assert 0 < len(take.events) < len(events)
    assert take.events == events[: len(take.events)]
    assert any("cut off" in p for p in take.problems)


def test_newer_major_version_refused(tmp_path):
    path = tmp_path / "t.jsonl"
    header = make_header(start_ns=0)
    header["version"] = "2.0"
    path.write_bytes(encode(header))
    with pytest.raises(FasError, match=r"t\.jsonl:1: version: take format 2\.0 is newer .* \(1\.x\)"):
        read_take(path)


def test_newer_minor_with_unknown_fields_and_types_accepted(tmp_path):
    path = tmp_path / "t.jsonl"
    header = make_header(start_ns=0)
    header["version"] = "1.7"
    header["future_header_thing"] = {"a": 1}
    lines = [encode(header),
             encode({"type": "event", "t_ns": 3, "device": "a", "control": "c", "raw": 1, "value": 0.5,
                     "kind": "abs", "pressure": 0.3}),
             encode({"type": "hologram", "t_ns": 4, "payload": [1, 2]})]
    path.write_bytes(b"".join(lines))
    take = read_take(path)
    assert take.events == [ControlEvent(3, "a", "c", 1, 0.5, "abs")]
    assert take.records == [{"type": "hologram", "t_ns": 4, "payload": [1, 2]}]
    assert take.problems == []


@pytest.mark.parametrize("first", [b"", b"hello\n", b'{"type":"header","format":"other","version":"1.0","start_ns":0}\n',
                                   b'{"type":"event","t_ns":1}\n'])
def test_not_a_take_refused(tmp_path, first):
    path = tmp_path / "t.jsonl"
    path.write_bytes(first)
    with pytest.raises(FasError, match="t.jsonl"):
        read_take(path)


def test_missing_file_is_a_user_error(tmp_path):
    with pytest.raises(FasError, match="no such take log"):
        read_take(tmp_path / "nope.jsonl")


def test_header_is_plain_json(tmp_path):
    _write(tmp_path / "t.jsonl", _events(3))
    first = json.loads((tmp_path / "t.jsonl").read_text().splitlines()[0])
    assert first["format"] == "fas-control-take" and first["type"] == "header"
    assert isinstance(first["wall_start"], str) and first["program"]["name"] == "fas-control"


def test_live_style_header_is_completed_and_mapping_embedded(tmp_path):
    mapping = tmp_path / "m.toml"
    mapping.write_text("[devices]\nfaders = 'midi:x'\n")
    given = {"mapping": str(mapping), "face": "default", "devices": {"faders": "midi:x"}, "fps": 60.0, "start_ns": 7}
    with TakeWriter(tmp_path / "t.jsonl", given):
        pass
    mapping.write_text("changed later")
    header = read_take(tmp_path / "t.jsonl").header
    assert (header["format"], header["version"], header["start_ns"], header["fps"]) == ("fas-control-take", FORMAT_VERSION, 7, 60.0)
    assert header["mapping"]["path"] == str(mapping)
    assert header["mapping"]["text"] == "[devices]\nfaders = 'midi:x'\n"
    assert len(header["mapping"]["sha256"]) == 64


def test_an_unwritable_record_is_skipped_not_the_rest(tmp_path):
    import numpy as np

    path = tmp_path / "t.jsonl"
    w = TakeWriter(path, make_header(start_ns=0))
    w.write(ControlEvent(1, "a", "x", np.int64(5), 0.5))
    w.write(ControlEvent(2, "a", "x", 1, float("nan")))
    w.write(ControlEvent(3, "a", "x", 2, 0.25))
    w.close()
    assert w.skipped == 1 and "not JSON compliant" in w.skip_reason
    assert read_take(path).events == [ControlEvent(1, "a", "x", 5, 0.5), ControlEvent(3, "a", "x", 2, 0.25)]


class _FullDisk:
    """A file whose writes fail the way a full disk does."""

    def __init__(self, real):
        self.real = real

    def write(self, data):
        raise OSError(28, "No space left on device")

    def flush(self):
        pass

    def fileno(self):
        return self.real.fileno()

    def close(self):
        self.real.close()


def test_disk_errors_are_reported_at_close(tmp_path):
    w = TakeWriter(tmp_path / "t.jsonl", make_header(start_ns=0))
    w._file = _FullDisk(w._file)
    w.write(ControlEvent(1, "a", "x", 1, 1.0))
    with pytest.raises(FasError, match=r"t\.jsonl: writing the take failed: .*No space left"):
        w.close()


def test_write_take_copies_a_log_in_its_order_and_compresses(tmp_path):
    from fas_control.logs import write_take

    path = tmp_path / "t.jsonl"
    with TakeWriter(path, make_header(start_ns=0, fps=30.0)) as w:
        w.write_record("start", t_ns=0, fps=30.0)
        w.write(ControlEvent(50, "a", "x", 1, 0.5))
        w.write_record("frame", k=0, t_ns=40)  # logged after an event stamped later: order matters
        w.write(ControlEvent(60, "a", "x", 2, 0.75))
    take = read_take(path)
    final = write_take(tmp_path / "copy.jsonl", take, compress=True)
    copy = read_take(final)
    assert final.name == "copy.jsonl.gz"
    assert copy.stream == take.stream and copy.header["fps"] == 30.0
    assert [type(x).__name__ for x in copy.marked_items()] == ["ControlEvent", "FrameMark", "ControlEvent"]


def test_fsync_at_most_every_100_ms_and_every_event_synced_within_it(tmp_path, monkeypatch):
    import fas_control.logs.writer as writer_module

    syncs: list[float] = []
    real_fsync = writer_module.os.fsync
    monkeypatch.setattr(writer_module.os, "fsync", lambda fd: (syncs.append(time.monotonic()), real_fsync(fd)))
    w = TakeWriter(tmp_path / "t.jsonl", make_header(start_ns=0))
    put_times = []
    for i in range(120):  # 0.6 s of a 200 Hz fader
        put_times.append(time.monotonic())
        w.write(ControlEvent(i, "a", "x", i, i / 120))
        time.sleep(0.005)
    time.sleep(0.25)
    during = list(syncs)
    w.close()
    gaps = [b - a for a, b in zip(during, during[1:])]
    assert len(during) >= 4 and min(gaps) >= 0.1 - 1e-3  # never more often than every 100 ms
    # each event reached the disk at the first sync after it, no later than 100 ms (+ scheduling slack)
    for t in put_times:
        first_sync = min(s for s in during if s >= t)
        assert first_sync - t <= 0.1 + 0.15


def test_corrupt_gzip_reads_what_came_before(tmp_path):
    events = _events(3000)
    w = TakeWriter(tmp_path / "t.jsonl", make_header(start_ns=0), compress=True)
    for e in events:
        w.write(e)
    final = w.close()
    data = bytearray(final.read_bytes())
    middle = len(data) // 2
    data[middle:middle + 64] = bytes(64)  # a zeroed block, as a bad sector leaves
    final.write_bytes(bytes(data))
    take = read_take(final)  # deflate decodes damage into other text until its checksum fails: reported
    assert take.events[:500] == events[:500]
    assert any("compressed data is corrupt near byte" in p for p in take.problems)
