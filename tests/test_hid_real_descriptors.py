"""Report descriptors recorded from real composite devices (tests/fixtures/hid, provenance and licences in
its README.md): every input field we read, of every report, has its own name and reaches the decoder."""
from __future__ import annotations

from pathlib import Path

import pytest

from fas_control.devices.hid_descriptor import HidReportDecoder, build_report, parse_descriptor
from fas_control.events import ABS, BUTTON, REL

FIXTURES = Path(__file__).resolve().parent / "fixtures" / "hid"

# Read by hand from each descriptor: report id -> (name, bit offset from the report's start, bits).
BUTTONS = lambda rid, first_bit, count, prefix="": [  # noqa: E731
    (f"{prefix}button{i + 1}", first_bit + i, 1) for i in range(count)]
EXPECTED = {
    # report 26: 5 buttons, X/Y, wheel and AC Pan (16 bits each); report 31 has AC Pan again;
    # 18 and 23 are feature reports
    "microsoft-2.4ghz-transceiver-v9.0-045e-07a5.hid": {
        26: BUTTONS(26, 8, 5, "r26.") + [("r26.x", 16, 16), ("r26.y", 32, 16), ("r26.wheel", 48, 16),
                                         ("r26.pan", 64, 16)],
        31: [("r31.pan", 8, 16)],
    },
    # the buttons, the wheel and AC Pan in report 1, the pointer in report 2 (12-bit X/Y), media keys in 3
    "mi-dongle-mi-wireless-mouse-2717-003b.hid": {
        1: BUTTONS(1, 8, 5, "r1.") + [("r1.wheel", 16, 8), ("r1.pan", 24, 8)],
        2: [("r2.x", 8, 12), ("r2.y", 20, 12)],
        3: [],
    },
    # the mouse report 1 and the touch report 8 both have button 1-3 (the old shared names lost
    # report 8's); 3, 4 and 6 are vendor input reports
    "dell-touchpad-044e-1220.hid": {
        1: BUTTONS(1, 8, 3, "r1.") + [("r1.x", 16, 8), ("r1.y", 24, 8), ("r1.wheel", 32, 8), ("r1.pan", 40, 8)],
        8: [("r8.x", 16, 16), ("r8.y", 32, 16)] + BUTTONS(8, 72, 3, "r8."),
        3: [], 4: [], 6: [],
    },
}


def read_recording(path: Path) -> bytes:
    """The descriptor of a hid-recorder text file (`R: <length> <hex bytes>`), its length checked."""
    line = next(line for line in path.read_text(encoding="utf-8").splitlines() if line.startswith("R:"))
    length, *hexes = line[2:].split()
    data = bytes.fromhex("".join(hexes))
    assert len(data) == int(length), f"{path.name}: {len(data)} bytes, the recording says {length}"
    return data


def test_every_fixture_is_listed_with_its_source():
    names = sorted(p.name for p in FIXTURES.glob("*.hid"))
    assert names == sorted(EXPECTED)
    readme = (FIXTURES / "README.md").read_text(encoding="utf-8")
    assert all(f"`{name}`" in readme for name in names)


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_fields_of_a_real_descriptor_are_where_the_descriptor_puts_them(name):
    layout = parse_descriptor(read_recording(FIXTURES / name))
    found = {rid: [(f.control, f.bit_offset, f.bit_size) for f in report.fields]
             for rid, report in layout.reports.items()}
    assert found == EXPECTED[name]
    names = [f.control for f in layout.controls()]
    assert len(names) == len(set(names)), names


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_every_field_of_every_report_reaches_the_decoder_alone(name):
    layout = parse_descriptor(read_recording(FIXTURES / name))
    for rid, report in layout.reports.items():
        for field in report.fields:
            value = {BUTTON: 1, REL: -1, ABS: field.logical_max}[field.kind]
            decoder = HidReportDecoder("dev", layout)
            decoder.feed(build_report(report, {}), 0)  # every field at rest: what follows is a change
            events = decoder.feed(build_report(report, {field.control: value}), 1)
            assert [(e.control, e.raw) for e in events] == [(field.control, value)], (rid, field.control)
            assert decoder.counters == {}
