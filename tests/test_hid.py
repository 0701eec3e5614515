"""HID: descriptor parsing, report decoding, the fake hidapi device through the real reader, hot-plug."""
from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from fas_control.devices import open_device
from fas_control.devices.hid import HidReader, backend_problem, list_devices, open_hid
from fas_control.devices.hid_descriptor import (DescriptorError, HidReportDecoder, build_report, parse_descriptor)
from fas_control.devices.profiles import load_profile
from fas_control.errors import FasError
from fas_control.sim.scripts import BadReport
from fas_control.sim.hid_box import AXES, SIM_PID, SIM_VID, SLIDER_BOX_DESCRIPTOR, FakeHidBus, HidBox

# No report id: X, Y signed 8-bit (-127..127), a relative 8-bit Wheel, two Sliders 0..255, 3 buttons + 5 padding.
SIGNED_DESCRIPTOR = bytes([
    0x05, 0x01, 0x09, 0x04, 0xA1, 0x01,
    0x09, 0x30, 0x09, 0x31, 0x15, 0x81, 0x25, 0x7F, 0x75, 0x08, 0x95, 0x02, 0x81, 0x02,
    0x09, 0x38, 0x15, 0x81, 0x25, 0x7F, 0x75, 0x08, 0x95, 0x01, 0x81, 0x06,
    0x09, 0x36, 0x09, 0x36, 0x15, 0x00, 0x26, 0xFF, 0x00, 0x75, 0x08, 0x95, 0x02, 0x81, 0x02,
    0x05, 0x09, 0x19, 0x01, 0x29, 0x03, 0x15, 0x00, 0x25, 0x01, 0x75, 0x01, 0x95, 0x03, 0x81, 0x02,
    0x75, 0x05, 0x95, 0x01, 0x81, 0x03,
    0xC0,
])


def wait_until(predicate, timeout=2.0, step=0.005):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(step)
    return predicate()


class Collector(list):
    def __init__(self):
        super().__init__()
        self.lock = threading.Lock()

    def __call__(self, event):
        with self.lock:
            self.append(event)

    def of(self, control):
        with self.lock:
            return [e for e in self if e.control == control]


def test_slider_box_descriptor_layout():
    layout = parse_descriptor(SLIDER_BOX_DESCRIPTOR)
    assert layout.numbered and list(layout.reports) == [1]
    report = layout.reports[1]
    assert report.size == 13  # id + 80 bits of sliders + 8 buttons + 8 bits padding
    axes = [f for f in report.fields if f.kind == "abs"]
    assert [f.control for f in axes] == list(AXES)
    assert [f.bit_offset for f in axes] == [8 + 10 * i for i in range(8)]
    assert {(f.bit_size, f.logical_min, f.logical_max) for f in axes} == {(10, 0, 1023)}
    buttons = [f for f in report.fields if f.kind == "button"]
    assert [(f.control, f.bit_offset, f.bit_size) for f in buttons] == [(f"button{i}", 87 + i, 1) for i in range(1, 9)]


def test_signed_relative_and_repeated_usages():
    layout = parse_descriptor(SIGNED_DESCRIPTOR)
    assert not layout.numbered
    fields = {f.control: f for f in layout.controls()}
    assert set(fields) == {"x", "y", "wheel", "slider", "slider2", "button1", "button2", "button3"}
    assert fields["x"].signed and fields["x"].logical_min == -127
    assert fields["wheel"].kind == "rel"
    assert fields["slider2"].bit_offset == fields["slider"].bit_offset + 8
    assert layout.reports[None].size == 6


def test_decoding_signed_bipolar_relative_and_buttons():
    decoder = HidReportDecoder("pad", parse_descriptor(SIGNED_DESCRIPTOR))
    report = bytes([0x81, 0x7F, 0xFD, 0, 255, 0b101])  # x=-127, y=127, wheel=-3, sliders 0 and 255
    events = {e.control: e for e in decoder.feed(report, 42)}
    assert (events["x"].raw, events["x"].value) == (-127, -1.0)
    assert (events["y"].raw, events["y"].value) == (127, 1.0)
    assert (events["wheel"].kind, events["wheel"].value) == ("rel", -3.0)
    assert (events["slider"].value, events["slider2"].value) == (0.0, 1.0)
    assert [events[b].value for b in ("button1", "button3")] == [1.0, 1.0] and "button2" in events
    assert events["button2"].kind == "button" and events["button2"].value == 0.0
    assert all(e.t_ns == 42 and e.device == "pad" for e in events.values())
    again = {e.control for e in decoder.feed(report, 43)}
    assert again == {"wheel"}  # absolute values unchanged: only the relative step repeats


def test_profile_can_make_a_signed_axis_unipolar():
    decoder = HidReportDecoder("pad", parse_descriptor(SIGNED_DESCRIPTOR), unipolar={"x"})
    events = {e.control: e.value for e in decoder.feed(bytes([0, 0, 0, 0, 0, 0]), 1)}
    assert events["x"] == pytest.approx(0.5) and events["y"] == 0.0  # x now 0..1, y still -1..1


def test_build_and_decode_round_trip_random_values():
    layout = parse_descriptor(SLIDER_BOX_DESCRIPTOR)
    rng = np.random.default_rng(3)
    for _ in range(20):
        values = dict(zip(AXES, rng.integers(0, 1024, 8).tolist()))
        values.update({f"button{i}": int(rng.integers(0, 2)) for i in range(1, 9)})
        decoder = HidReportDecoder("b", layout)
        events = decoder.feed(build_report(layout.reports[1], values), 0)
        assert {e.control: e.raw for e in events} == values
        assert {e.control: e.value for e in events if e.kind == "abs"} == \
            pytest.approx({k: v / 1023 for k, v in values.items() if k in AXES})


def test_wrong_length_and_unknown_id_are_counted_and_the_next_report_decoded():
    layout = parse_descriptor(SLIDER_BOX_DESCRIPTOR)
    decoder = HidReportDecoder("b", layout)
    good = build_report(layout.reports[1], {"x": 100})
    assert decoder.feed(good[:-1], 1) == [] and decoder.feed(good + b"\0", 2) == []
    assert decoder.feed(bytes([5]) + good[1:], 3) == []
    assert dict(decoder.counters) == {"bad_report_length": 2, "unknown_report_id": 1}
    assert [e.raw for e in decoder.feed(good, 4) if e.control == "x"] == [100]


def test_out_of_range_value_is_counted_and_skipped():
    desc = bytearray(SLIDER_BOX_DESCRIPTOR)
    i = desc.index(bytes([0x26, 0xFF, 0x03]))
    desc[i:i + 3] = bytes([0x26, 0xE8, 0x03])  # logical maximum 1000
    layout = parse_descriptor(bytes(desc))
    decoder = HidReportDecoder("b", layout)
    events = decoder.feed(build_report(layout.reports[1], {"x": 1020, "y": 1000}), 1)
    assert {e.control for e in events if e.kind == "abs"} == set(AXES) - {"x"}
    assert decoder.counters["out_of_range"] == 1


@pytest.mark.parametrize("data", [b"", b"\x05\x01\x09", bytes([0xC0, 0xC0]), b"\xff" * 7])
def test_malformed_descriptors_raise_descriptor_error(data):
    with pytest.raises(DescriptorError):
        parse_descriptor(data)


@pytest.fixture
def hid_rig():
    """A HidBox on a fake bus (no script thread) and a started real HidReader on it."""
    made = []

    def make(serial_number="SIM0001", **box_kw):
        bus = box_kw.pop("bus", None) or FakeHidBus()
        box = HidBox(bus, "idle", serial_number=serial_number, **box_kw)
        reader = HidReader("hid:test", "box", SIM_VID, SIM_PID, serial_number, hid_module=bus, read_timeout_ms=20)
        got = Collector()
        reader.start(got)
        made.append((reader, box))
        assert wait_until(lambda: reader.status().state == "connected"), reader.status()
        return box, reader, got

    yield make
    for reader, box in made:
        reader.stop()
        box.close()


def test_fake_device_through_the_real_reader(hid_rig):
    box, reader, got = hid_rig()
    before = time.monotonic_ns()
    box.send_report(box.build([0, 1023, 512, 0, 0, 0, 0, 0], [1, 0, 0, 0, 0, 0, 0, 0]))
    assert wait_until(lambda: len(got) == 16)
    y, b1 = got.of("y")[0], got.of("button1")[0]
    assert (y.raw, y.value, y.kind) == (1023, 1.0, "abs")
    assert (b1.value, b1.kind) == (1.0, "button")
    assert before <= y.t_ns <= time.monotonic_ns()
    box.send_report(box.build([0, 1023, 600, 0, 0, 0, 0, 0], [1, 0, 0, 0, 0, 0, 0, 0]))
    assert wait_until(lambda: len(got) == 17)
    assert got[-1].control == "z" and got[-1].raw == 600


def test_bad_reports_through_the_reader_are_counted_not_fatal(hid_rig):
    box, reader, got = hid_rig()
    box.fault(BadReport(0.0, "length"))
    box.fault(BadReport(0.0, "id"))
    box.send_report(b"")
    box.send_report(box.build([5] * 8, [0] * 8))
    assert wait_until(lambda: len(got) == 16)
    assert reader.status().counters == {"bad_report_length": 1, "unknown_report_id": 1}
    assert reader.status().state == "connected"


def test_hot_plug_finds_the_device_again_by_vid_pid_serial(hid_rig):
    bus = FakeHidBus()
    other = HidBox(bus, "idle", serial_number="OTHER")  # same VID:PID, enumerated first
    box, reader, got = hid_rig(serial_number="SIM0002", bus=bus)
    other.send_report(other.build([1] * 8, [0] * 8))
    box.send_report(box.build([2] * 8, [0] * 8))
    assert wait_until(lambda: len(got) == 16)
    assert {e.raw for e in got if e.kind == "abs"} == {2}
    box.unplug()
    assert wait_until(lambda: reader.status().state == "lost", 1.0)
    time.sleep(0.7)
    box.replug()
    t_back = time.monotonic()
    assert wait_until(lambda: reader.status().state == "connected", 1.0), reader.status()
    assert time.monotonic() - t_back < 1.0
    box.send_report(box.build([3] * 8, [0] * 8))
    assert wait_until(lambda: len(got.of("x")) == 2)
    assert [e.raw for e in got.of("x")] == [2, 3]
    other.close()


def test_sim_hid_spec_runs_a_script_behind_the_real_reader():
    reader = open_device("sim:hid?script=demo&rate=200&profile=generic-hid-sliders", "sliders")
    assert isinstance(reader, HidReader)
    got = Collector()
    reader.start(got)
    try:
        assert wait_until(lambda: len(got.of("x")) >= 3, 3.0)
    finally:
        reader.stop()
    assert reader.box.bus.enumerate() == []  # stop() unplugged and removed the twin
    assert {e.device for e in got} == {"sliders"}


def test_profile_ids_match_the_descriptor_controls():
    profile = load_profile("generic-hid-sliders")
    controls = {f.control: f.kind for f in parse_descriptor(SLIDER_BOX_DESCRIPTOR).controls()}
    assert {c.id: c.kind for c in profile.controls.values()} == controls
    assert profile.match == f"{SIM_VID:04x}:{SIM_PID:04x}"


def test_hid_spec_parsing():
    reader = open_hid("16c0:27d9:ABC", {}, spec="hid:16c0:27d9:ABC")
    assert (reader.vid, reader.pid, reader.serial_number) == (0x16C0, 0x27D9, "ABC")
    by_profile = open_hid("", {"profile": "generic-hid-sliders"}, spec="hid:?profile=generic-hid-sliders")
    assert (by_profile.vid, by_profile.pid, by_profile.serial_number) == (0x16C0, 0x27D9, None)
    with pytest.raises(FasError, match="VID:PID"):
        open_device("hid:nothex")
    with pytest.raises(FasError, match="for serial devices"):
        open_device("hid:16c0:27d9?profile=arduino-six-pots")


def test_list_devices_shows_usages_from_the_descriptor():
    bus = FakeHidBus()
    box = HidBox(bus, "idle")
    try:
        lines = list_devices(hid_module=bus)
        assert len(lines) == 1
        assert lines[0].startswith("hid:16c0:27d9:SIM0001")
        assert "x 0..1023" in lines[0] and "dial 0..1023" in lines[0] and "button8" in lines[0]
    finally:
        box.close()
    assert list_devices(hid_module=bus) == []
    assert backend_problem(hid_module=bus) is None


def test_sim_hid_faults_script_is_counted_and_the_reader_recovers():
    reader = open_device("sim:hid?script=faults", "f")
    got = Collector()
    reader.start(got)
    try:
        assert wait_until(lambda: reader.status().state == "lost", 3.0)  # the unplug at 1.2 s
        assert wait_until(lambda: reader.status().state == "connected", 1.5)
        n = len(got)
        assert wait_until(lambda: len(got) > n + 8, 1.0)
        counters = reader.status().counters
    finally:
        reader.stop()
    assert counters.get("bad_report_length", 0) >= 1 and counters.get("unknown_report_id", 0) >= 1


# The boot mouse of the HID 1.11 spec, appendix E.10: 3 buttons, 5 bits padding, relative X, Y.
BOOT_MOUSE = bytes.fromhex("05010902a1010901a10005091901290315002501950375018102950175058101"
                           "0501093009311581257f750895028106c0c0")


def test_boot_mouse_from_the_hid_spec():
    layout = parse_descriptor(BOOT_MOUSE)
    assert [(f.control, f.kind, f.bit_offset) for f in layout.controls()] == [
        ("button1", "button", 0), ("button2", "button", 1), ("button3", "button", 2), ("x", "rel", 8), ("y", "rel", 16)]
    events = {e.control: (e.raw, e.value) for e in HidReportDecoder("m", layout).feed(bytes([0b101, 2, 0xFE]), 0)}
    assert events == {"button1": (1, 1.0), "button2": (0, 0.0), "button3": (1, 1.0), "x": (2, 2.0), "y": (-2, -2.0)}


def test_push_pop_extended_usages_long_items_and_the_unsigned_maximum_quirk():
    desc = bytes([
        0x05, 0x01, 0x09, 0x04, 0xA1, 0x01,
        0xA4,                                # Push (usage page 1, nothing else set)
        0x0B, 0x36, 0x00, 0x01, 0x00,        # Usage (Generic Desktop: Slider), 4-byte extended usage
        0x15, 0x00, 0x25, 0xFF,              # logical 0 .. "-1": a common descriptor bug meaning 255
        0x75, 0x08, 0x95, 0x01, 0x81, 0x02,
        0xB4,                                # Pop: report size/count back to 0
        0xFE, 0x02, 0x10, 0xAA, 0xBB,        # a long item, skipped
        0x05, 0x09, 0x09, 0x02, 0x15, 0x00, 0x25, 0x01, 0x75, 0x01, 0x95, 0x04, 0x81, 0x02,  # button2, 4 fields
        0x75, 0x04, 0x95, 0x01, 0x81, 0x01,
        0xC0])
    layout = parse_descriptor(desc)
    fields = {f.control: f for f in layout.controls()}
    assert set(fields) == {"slider", "button2"}  # the repeated last usage is read once
    assert (fields["slider"].logical_min, fields["slider"].logical_max) == (0, 255)
    assert fields["button2"].bit_offset == 8 and layout.reports[None].size == 2


@pytest.mark.parametrize("data, message", [
    (bytes([0xB4]), "Pop at byte 0 without a Push"),
    (bytes([0x05, 0x01, 0x85, 0x00]), "report id 0"),
    (bytes([0x05, 0x09, 0x29, 0x03]), "Usage Maximum at byte 2 without a Usage Minimum"),
    (bytes([0x05, 0x09, 0x19, 0x05, 0x29, 0x01]), "usage range"),
    (bytes([0x75, 0x08, 0x96, 0x00, 0x80, 0x81, 0x03]), "longer than 4096 bytes"),
    (bytes([0x09, 0x30, 0x75, 0x08, 0x95, 0x01, 0x81, 0x02, 0x85, 0x02, 0x09, 0x31, 0x81, 0x02]),
     "both with and without a report id"),
    (bytes([0xFE, 0x05, 0x00]), "long item at byte 0"),
])
def test_descriptor_errors_say_where(data, message):
    with pytest.raises(DescriptorError, match=message):
        parse_descriptor(data)


VENDOR_ONLY = bytes.fromhex("0600ff0901a1011500 26ff00 7508 9508 0901 8102 c0".replace(" ", ""))


def test_reader_skips_an_interface_without_axes(hid_rig):
    bus = FakeHidBus()
    vendor = HidBox(bus, "idle", serial_number="SIM0003", descriptor=VENDOR_ONLY)  # same ids, enumerated first
    box, reader, got = hid_rig(serial_number="SIM0003", bus=bus)
    assert reader.layout.controls()[0].control == "x"
    box.send_report(box.build([9] * 8, [0] * 8))
    assert wait_until(lambda: len(got.of("x")) == 1)
    vendor.close()
    assert parse_descriptor(VENDOR_ONLY).controls() == []
