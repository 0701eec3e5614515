"""Serial input over a real pseudo-terminal: text and COBS protocols, bad input, hot-plug."""
from __future__ import annotations

import os
import threading
import time
from pathlib import Path

import pytest

from fas_control.devices import open_device
from fas_control.devices.protocols import CobsFrameParser, TextLineParser, crc16_ccitt_false, encode_cobs_frame
from fas_control.devices.serial import SerialReader, parse_usb_target
from fas_control.errors import FasError
from fas_control.sim.serial_box import SerialBox


def wait_until(predicate, timeout=2.0, step=0.005):
    """True once predicate() holds, False after timeout seconds."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(step)
    return predicate()


class Collector:
    """A thread-safe emit target."""

    def __init__(self):
        self.events, self._lock = [], threading.Lock()

    def __call__(self, event):
        with self._lock:
            self.events.append(event)

    def of(self, control):
        with self._lock:
            return [e for e in self.events if e.control == control]

    def __len__(self):
        with self._lock:
            return len(self.events)


@pytest.fixture
def rig(request):
    """A SerialBox (not running a script) and a started SerialReader on its stable link."""
    made = []

    def make(protocol="text", **reader_kw):
        box = SerialBox(protocol, "idle", csv=reader_kw.pop("csv", False))
        reader = SerialReader("test", "box", box.path, protocol=protocol, **reader_kw)
        got = Collector()
        reader.start(got)
        made.append((reader, box))
        assert wait_until(lambda: reader.status().state == "connected"), reader.status()
        return box, reader, got

    yield make
    for reader, box in made:
        reader.stop()
        box.close()


def test_text_pairs_over_pty_are_normalised_by_the_range(rig):
    box, reader, got = rig("text")
    box.write(b"pot0=0 pot1=1023 pot2=512\n")
    assert wait_until(lambda: len(got) == 3)
    values = {e.control: (e.raw, e.value, e.kind) for e in got.events}
    assert values == {"pot0": (0, 0.0, "abs"), "pot1": (1023, 1.0, "abs"), "pot2": (512, pytest.approx(512 / 1023), "abs")}
    assert all(e.device == "box" for e in got.events)


def test_text_emits_only_changes(rig):
    box, reader, got = rig("text")
    box.write(b"pot0=10 pot1=20\npot0=10 pot1=21\n")
    assert wait_until(lambda: len(got.of("pot1")) == 2)
    assert [e.raw for e in got.of("pot0")] == [10]
    assert [e.raw for e in got.of("pot1")] == [20, 21]


def test_text_custom_range_from_options(rig):
    box, reader, got = rig("text", lo=0, hi=4095)
    box.write(b"a=4095 b=1024\n")
    assert wait_until(lambda: len(got) == 2)
    assert {e.control: e.value for e in got.events} == {"a": 1.0, "b": pytest.approx(1024 / 4095)}


def test_csv_header_then_rows(rig):
    box, reader, got = rig("text")
    box.write(b"left,right\n100,200\n101,200\n")
    assert wait_until(lambda: len(got) == 3)
    assert [(e.control, e.raw) for e in got.events] == [("left", 100), ("right", 200), ("left", 101)]


def test_csv_fields_option_names_columns_without_a_header(rig):
    box, reader, got = rig("text", fields=["p", "q"])
    box.write(b"5,6\n")
    assert wait_until(lambda: len(got) == 2)
    assert [(e.control, e.raw) for e in got.events] == [("p", 5), ("q", 6)]


def test_timestamps_are_taken_at_arrival(rig):
    box, reader, got = rig("text")
    before = time.monotonic_ns()
    box.write(b"pot0=1\n")
    assert wait_until(lambda: len(got) == 1)
    after = time.monotonic_ns()
    assert before <= got.events[0].t_ns <= after


def test_cobs_frames_over_pty(rig):
    box, reader, got = rig("cobs")
    box.write(b"\x00" + encode_cobs_frame(7, [(0, 0), (3, 1023), (9, 300)]))
    assert wait_until(lambda: len(got) == 3)
    assert {e.control: e.raw for e in got.events} == {"ch0": 0, "ch3": 1023, "ch9": 300}
    assert got.of("ch3")[0].value == 1.0


def test_cobs_sequence_gap_counts_dropped_frames(rig):
    box, reader, got = rig("cobs")
    box.write(encode_cobs_frame(10, [(0, 1)]) + encode_cobs_frame(11, [(0, 2)]) + encode_cobs_frame(15, [(0, 3)]))
    assert wait_until(lambda: len(got) == 3)
    assert reader.status().counters == {"dropped": 3}
    assert [e.raw for e in got.events] == [1, 2, 3]


def test_cobs_corrupt_frame_is_skipped_and_the_next_delivered(rig):
    box, reader, got = rig("cobs")
    bad = bytearray(encode_cobs_frame(1, [(5, 100)]))
    assert bad[5] == 100  # [code][ver][seq][count][ch][value lo]...
    bad[5] ^= 0x01  # a bit error in the value: only the CRC can tell
    box.write(bytes(bad) + encode_cobs_frame(2, [(5, 200)]))
    assert wait_until(lambda: len(got) == 1)
    time.sleep(0.05)
    assert [e.raw for e in got.events] == [200]
    assert reader.status().counters == {"crc": 1}


def test_bad_text_input_is_counted_and_good_lines_still_arrive(rig):
    box, reader, got = rig("text")
    box.write(b"pot0=abc\n"            # bad_line: not a number
              b"\xff\xfe\x00\x01junk\n"  # garbage: non-text bytes
              + b"x" * 300 + b"\n"       # overlong
              b"pot1=5000\n"            # out_of_range
              b"pot2=7\n")
    assert wait_until(lambda: len(got) == 1)
    time.sleep(0.05)
    assert [(e.control, e.raw) for e in got.events] == [("pot2", 7)]
    assert reader.status().counters == {"bad_line": 1, "garbage": 1, "overlong": 1, "out_of_range": 1}
    assert reader.status().state == "connected"


def test_bad_input_is_logged_rate_limited(rig, caplog):
    box, reader, got = rig("text")
    with caplog.at_level("WARNING", logger="fas_control.devices"):
        box.write(b"nonsense=\n" * 50 + b"pot0=1\n")
        assert wait_until(lambda: len(got) == 1)
    lines = [r for r in caplog.records if "bad_line" in r.getMessage()]
    assert len(lines) == 1
    assert reader.status().counters["bad_line"] == 50


def test_hot_plug_reports_lost_and_resumes_within_a_second(rig):
    box, reader, got = rig("text")
    box.write(b"pot0=1\n")
    assert wait_until(lambda: len(got) == 1)
    box.unplug()
    assert wait_until(lambda: reader.status().state == "lost", 1.0), reader.status()
    time.sleep(0.7)  # let the backoff grow to its cap
    box.replug()
    t_back = time.monotonic()
    assert wait_until(lambda: reader.status().state == "connected", 1.0), reader.status()
    assert time.monotonic() - t_back < 1.0
    box.write(b"pot0=2\n")
    assert wait_until(lambda: len(got) == 2)
    assert [e.raw for e in got.of("pot0")] == [1, 2]


def test_sim_serial_spec_returns_the_real_reader_and_stop_stops_the_box():
    reader = open_device("sim:serial?protocol=cobs&script=sweep&rate=200", "sim")
    assert isinstance(reader, SerialReader)
    got = Collector()
    reader.start(got)
    try:
        assert wait_until(lambda: len(got) >= 5, 3.0)
        assert got.events[0].control.startswith("ch")
    finally:
        reader.stop()
    assert not os.path.exists(reader.box.path)
    assert reader.status().state == "closed"


def test_sim_serial_text_csv_finds_the_repeated_header():
    reader = open_device("sim:serial?protocol=text&csv=1&script=demo&rate=100", "sim")
    got = Collector()
    reader.start(got)
    try:
        assert wait_until(lambda: len(got.of("pot3")) >= 2, 3.0)
    finally:
        reader.stop()


@pytest.mark.parametrize("spec, message", [
    ("serial:/dev/null?protocol=morse", "protocol 'morse'"),
    ("serial:/dev/null?baud=fast", "baud='fast'"),
    ("serial:/dev/null?min=10&max=5", "max must be above min"),
    ("serial:/dev/null?profile=generic-hid-sliders", "for hid devices"),
    ("serial:", "no port"),
])
def test_bad_specs_raise_one_line_errors(spec, message):
    with pytest.raises(FasError, match=message.replace("(", r"\(")):
        open_device(spec)


def test_profile_and_usb_targets():
    reader = open_device("serial:/dev/null?profile=arduino-six-pots")
    assert isinstance(reader, SerialReader) and reader.path_target == "/dev/null"
    assert parse_usb_target("2341:0043:ABC") == (0x2341, 0x43, "ABC")
    assert parse_usb_target("/dev/ttyACM0") is None


def test_missing_port_is_retried_not_fatal(tmp_path):
    reader = SerialReader("t", "gone", str(tmp_path / "ttyNONE"))
    reader.start(Collector())
    try:
        assert wait_until(lambda: reader.status().state == "retrying")
        time.sleep(0.1)
        assert reader._thread.is_alive()
    finally:
        reader.stop()


def test_text_parser_joins_lines_split_across_reads_and_crlf():
    parser = TextLineParser("d")
    events = parser.feed(b"po", 1) + parser.feed(b"t0=3\r", 2) + parser.feed(b"\n# comment\n\n", 3)
    assert [(e.control, e.raw, e.t_ns) for e in events] == [("pot0", 3, 3)]
    assert not parser.counters


def test_cobs_parser_checks_crc_and_length():
    good = encode_cobs_frame(0, [(1, 2)])
    assert crc16_ccitt_false(b"123456789") == 0x29B1  # the CRC-16/CCITT-FALSE check value
    parser = CobsFrameParser("d")
    assert [e.raw for e in parser.feed(good, 1)] == [2]
    from cobs import cobs

    short = cobs.encode(bytes([1, 1, 2, 0, 5, 0])) + b"\x00"  # says 2 channels, carries 1
    assert parser.feed(short, 2) == [] and parser.counters["truncated"] == 1
    wrong_version = bytearray(bytes([9, 1, 0]))
    wrong_version += crc16_ccitt_false(bytes(wrong_version)).to_bytes(2, "little")
    assert parser.feed(cobs.encode(bytes(wrong_version)) + b"\x00", 3) == []
    assert parser.counters["bad_version"] == 1


class FakePort:
    def __init__(self, device, vid, pid, serial_number):
        self.device, self.vid, self.pid, self.serial_number = device, vid, pid, serial_number


def test_usb_ids_find_the_port_again_under_another_name(monkeypatch, tmp_path):
    from serial.tools import list_ports

    first = tmp_path / "ttyACM0"
    first.touch()
    ports = [FakePort("/dev/ttyS0", None, None, None), FakePort(str(first), 0x2341, 0x43, "ABC")]
    monkeypatch.setattr(list_ports, "comports", lambda: list(ports))
    by_ids = SerialReader("t", "b", "2341:0043:ABC")
    assert by_ids._resolve() == str(first)
    ports[1] = FakePort("/dev/ttyACM7", 0x2341, 0x43, "OTHER")  # same model, another board
    assert by_ids._resolve() is None
    by_path = SerialReader("t", "b", str(first))
    from fas_control.devices.serial import _usb_ids_of

    by_path.usb_ids = _usb_ids_of(str(first))
    assert by_path.usb_ids is None  # ports[1] is now another board
    ports[1] = FakePort(str(first), 0x2341, 0x43, "ABC")
    by_path.usb_ids = _usb_ids_of(str(first))
    assert by_path.usb_ids == (0x2341, 0x43, "ABC")
    first.unlink()  # replugged: the kernel gave it another name
    ports[1] = FakePort("/dev/ttyACM1", 0x2341, 0x43, "ABC")
    assert by_path._resolve() == "/dev/ttyACM1"


def test_profile_range_bipolar_maps_to_minus_one_one(tmp_path):
    profile = tmp_path / "pan.toml"
    profile.write_text('name = "Pan box"\ntransport = "serial"\n[controls]\npan = { id = "pan", range = "bipolar" }\n')
    reader = open_device(f"serial:/dev/null?profile={profile}")
    parser = reader.parser
    events = {e.control: e.value for e in parser.feed(b"pan=0 vol=0\npan=1023\n", 1)}
    assert events == {"pan": 1.0, "vol": 0.0}
    assert parser.feed(b"pan=0\n", 2)[0].value == -1.0


def test_the_largest_cobs_frame_fits_and_one_byte_more_is_overlong():
    from fas_control.devices.protocols import MAX_ENCODED_FRAME

    biggest = encode_cobs_frame(0, [(ch, 1023 - ch) for ch in range(255)])
    assert len(biggest) - 1 == MAX_ENCODED_FRAME
    parser = CobsFrameParser("d")
    assert len(parser.feed(biggest, 0)) == 255 and not parser.counters
    assert parser.feed(b"\x01" * (MAX_ENCODED_FRAME + 1) + b"\x00" + encode_cobs_frame(1, [(0, 5)]), 1)[0].raw == 5
    assert dict(parser.counters) == {"overlong": 1}


FIRMWARE = Path(__file__).resolve().parent.parent / "devices" / "firmware"


def test_cobs_firmware_crc_and_framing_match_the_parser(tmp_path):
    """Compile the sketch's crc16/cobs_encode (plain C) and check its frames against ours."""
    import re
    import shutil
    import subprocess

    cc = shutil.which("gcc") or shutil.which("cc")
    if cc is None:
        pytest.skip("no C compiler to build the firmware functions")
    sketch = (FIRMWARE / "cobs_pots" / "cobs_pots.ino").read_text()
    functions = re.findall(r"^(?:uint16_t|size_t) \w+\(.*?^}", sketch, flags=re.S | re.M)
    assert len(functions) == 2
    harness = tmp_path / "frame.c"
    harness.write_text("#include <stdint.h>\n#include <stdio.h>\n#include <stddef.h>\n" + "\n".join(functions) + r"""
int main(void) {  /* stdin: a payload without CRC -> stdout: the wire bytes, as the sketch's loop() builds them */
  uint8_t frame[800], wire[820]; size_t n = 0; int c;
  while ((c = getchar()) != EOF) frame[n++] = (uint8_t)c;
  uint16_t crc = crc16_ccitt_false(frame, n);
  frame[n++] = crc & 0xFF; frame[n++] = crc >> 8;
  size_t m = cobs_encode(frame, n, wire);
  fwrite(wire, 1, m, stdout); putchar(0);
  return 0;
}
""")
    exe = tmp_path / "frame"
    subprocess.run([cc, "-O1", "-o", str(exe), str(harness)], check=True, capture_output=True)
    rng = __import__("numpy").random.default_rng(5)
    for count in (0, 1, 6, 84, 85, 255):
        samples = [(int(ch), int(v)) for ch, v in zip(rng.permutation(256)[:count], rng.integers(0, 1024, count))]
        payload = bytes([1, count % 256, count]) + b"".join(bytes([ch]) + v.to_bytes(2, "little") for ch, v in samples)
        wire = subprocess.run([str(exe)], input=payload, capture_output=True, check=True).stdout
        assert wire == encode_cobs_frame(count % 256, samples), count
        parser = CobsFrameParser("fw")
        assert {e.control: e.raw for e in parser.feed(wire, 0)} == {f"ch{ch}": v for ch, v in samples}


def test_six_pots_sketch_prints_the_text_protocol():
    """The sketch prints `pot{i}=value` joined by spaces: rebuild its line and parse it."""
    sketch = (FIRMWARE / "six_pots" / "six_pots.ino").read_text()
    assert len(sketch.strip().splitlines()) <= 12  # "a ten-line sketch"
    assert 'Serial.print(i ? " pot" : "pot")' in sketch and "Serial.print('=')" in sketch
    assert "Serial.print('\\n')" in sketch and "Serial.begin(115200)" in sketch
    values = [512, 1023, 0, 7, 300, 1]
    line = "".join(("pot" if i == 0 else " pot") + f"{i}={v}" for i, v in enumerate(values)) + "\n"
    events = TextLineParser("fw").feed(line.encode(), 0)
    assert [(e.control, e.raw) for e in events] == [(f"pot{i}", v) for i, v in enumerate(values)]
