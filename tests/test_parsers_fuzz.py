"""Fuzzing the pure parsers: no exception escapes, and valid data after garbage is still delivered."""
from __future__ import annotations

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fas_control.devices.hid_descriptor import DescriptorError, HidLayout, HidReportDecoder, build_report, parse_descriptor
from fas_control.devices.protocols import MAX_LINE, CobsFrameParser, TextLineParser, encode_cobs_frame
from fas_control.sim.hid_box import AXES, SLIDER_BOX_DESCRIPTOR

FUZZ = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
LAYOUT = parse_descriptor(SLIDER_BOX_DESCRIPTOR)

names = st.from_regex(r"[a-z][a-z0-9_]{0,7}", fullmatch=True)
samples = st.dictionaries(names, st.integers(0, 1023), min_size=1, max_size=6)
chunk_sizes = st.lists(st.integers(1, 64), min_size=1, max_size=40)


def chunked(data: bytes, sizes: list[int]):
    """data cut into pieces of the given sizes (cycled)."""
    i, k = 0, 0
    while i < len(data):
        n = sizes[k % len(sizes)]
        yield data[i:i + n]
        i, k = i + n, k + 1


def last_values(events) -> dict:
    return {e.control: e.raw for e in events}


@FUZZ
@given(garbage=st.binary(max_size=600), sample=samples)
def test_text_valid_line_after_garbage_is_delivered(garbage, sample):
    parser = TextLineParser("d")
    parser.feed(garbage, 1)
    line = (" ".join(f"{k}={v}" for k, v in sample.items()) + "\n").encode()
    events = parser.feed(b"\n" + line, 2)  # the newline ends whatever the garbage left open
    got = last_values(events)
    assert all(got[k] == v for k, v in sample.items() if k in got)
    parser.reset()
    assert last_values(parser.feed(b"\n" + line, 3)) == sample


@FUZZ
@given(sample=samples, sizes=chunk_sizes, garbage=st.binary(max_size=200))
def test_text_chunking_does_not_change_the_events(sample, sizes, garbage):
    stream = garbage + b"\n" + b"".join((" ".join(f"{k}={v + i}" for k, v in sample.items()) + "\n").encode()
                                        for i in range(3) if all(v + i <= 1023 for v in sample.values()))
    whole = TextLineParser("d")
    expected = [(e.control, e.raw) for e in whole.feed(stream, 0)]
    pieces = TextLineParser("d")
    got = [(e.control, e.raw) for part in chunked(stream, sizes) for e in pieces.feed(part, 0)]
    assert got == expected and pieces.counters == whole.counters


@FUZZ
@given(data=st.binary(max_size=2000), sizes=chunk_sizes)
def test_text_parser_never_raises_and_never_holds_more_than_a_line(data, sizes):
    parser = TextLineParser("d")
    for part in chunked(data, sizes):
        for e in parser.feed(part, 0):
            assert 0.0 <= e.value <= 1.0
    assert len(parser._buf) <= MAX_LINE


@FUZZ
@given(garbage=st.binary(max_size=1500), seq=st.integers(0, 255),
       values=st.lists(st.tuples(st.integers(0, 255), st.integers(0, 1023)), min_size=1, max_size=20,
                       unique_by=lambda cv: cv[0]), sizes=chunk_sizes)
def test_cobs_valid_frame_after_garbage_is_delivered(garbage, seq, values, sizes):
    parser = CobsFrameParser("d")
    stream = garbage + b"\x00" + encode_cobs_frame(seq, values)
    events = [e for part in chunked(stream, sizes) for e in parser.feed(part, 0)]
    got = last_values(events)
    assert {f"ch{c}": v for c, v in values}.items() <= got.items()


@FUZZ
@given(values=st.lists(st.integers(0, 1023), min_size=1, max_size=8), flip=st.integers(0, 10_000),
       bit=st.integers(0, 7))
def test_cobs_single_bit_errors_never_deliver_the_corrupt_frame(values, flip, bit):
    good = encode_cobs_frame(1, list(enumerate(values)))
    body = bytearray(good[:-1])
    i = flip % len(body)
    body[i] ^= 1 << bit
    parser = CobsFrameParser("d")
    corrupt = [(e.control, e.raw) for e in parser.feed(bytes(body) + b"\x00", 0)]
    assert corrupt == []
    assert sum(parser.counters.values()) >= 1
    after = parser.feed(encode_cobs_frame(2, [(0, 7)]), 0)
    assert [(e.control, e.raw) for e in after] == [("ch0", 7)]


@FUZZ
@given(reports=st.lists(st.binary(max_size=40), max_size=30),
       values=st.fixed_dictionaries({a: st.integers(0, 1023) for a in AXES}))
def test_hid_garbage_reports_never_raise_and_valid_ones_still_decode(reports, values):
    decoder = HidReportDecoder("h", LAYOUT)
    for report in reports:
        for e in decoder.feed(report, 0):
            assert 0.0 <= e.value <= 1.0
    decoder.reset()
    got = last_values(decoder.feed(build_report(LAYOUT.reports[1], values), 0))
    assert {k: got[k] for k in AXES} == values


@FUZZ
@given(data=st.binary(max_size=120))
def test_descriptor_parser_returns_a_layout_or_descriptor_error(data):
    try:
        layout = parse_descriptor(data)
    except DescriptorError:
        return
    assert isinstance(layout, HidLayout)
    decoder = HidReportDecoder("h", layout)
    for rid, report in layout.reports.items():
        raw = bytes(report.size) if rid is None else bytes([rid]) + bytes(report.size - 1)
        decoder.feed(raw, 0)  # a layout we accepted must decode its own report size without raising


@FUZZ
@given(prefix=st.binary(max_size=30), suffix=st.binary(max_size=30))
def test_descriptor_parser_survives_mutated_real_descriptors(prefix, suffix):
    try:
        parse_descriptor(prefix + SLIDER_BOX_DESCRIPTOR + suffix)
    except DescriptorError:
        pass


def _item(prefix: int, value: int) -> bytes:
    """A short item with the fewest data bytes that hold value (signed)."""
    for size, code in ((1, 1), (2, 2), (4, 3)):
        if -(1 << (8 * size - 1)) <= value < (1 << (8 * size - 1)):
            return bytes([prefix | code]) + value.to_bytes(size, "little", signed=True)
    raise ValueError(value)


AXIS_USAGES = [0x30, 0x31, 0x32, 0x33, 0x34, 0x35, 0x36, 0x37]
field_specs = st.lists(st.tuples(st.sampled_from(AXIS_USAGES), st.integers(1, 16), st.booleans(),
                                 st.integers(0, 7)),  # usage, bit size, signed, padding bits after
                       min_size=1, max_size=8, unique_by=lambda f: f[0])


@FUZZ
@given(specs=field_specs, report_id=st.one_of(st.none(), st.integers(1, 255)), data=st.data())
def test_generated_descriptors_parse_to_the_layout_they_describe(specs, report_id, data):
    desc = bytearray([0x05, 0x01, 0x09, 0x04, 0xA1, 0x01])
    if report_id is not None:
        desc += _item(0x84, report_id) if report_id < 128 else bytes([0x85, report_id])
    offset = 8 if report_id is not None else 0
    expected = []
    for usage, size, signed, pad in specs:
        lo, hi = (-(1 << (size - 1)) + 1, (1 << (size - 1)) - 1) if signed and size > 1 else (0, (1 << size) - 1)
        desc += bytes([0x09, usage]) + _item(0x14, lo) + _item(0x24, hi) + _item(0x74, size) + bytes([0x95, 1, 0x81, 0x02])
        if hi > lo:
            expected.append((usage, offset, size, lo, hi))
        offset += size
        if pad:
            desc += _item(0x74, pad) + bytes([0x95, 1, 0x81, 0x03])
            offset += pad
    desc += b"\xC0"
    names = {0x30: "x", 0x31: "y", 0x32: "z", 0x33: "rx", 0x34: "ry", 0x35: "rz", 0x36: "slider", 0x37: "dial"}
    if not expected:
        return
    layout = parse_descriptor(bytes(desc))
    report = layout.reports[report_id]
    assert report.size == (offset + 7) // 8
    assert [(f.control, f.bit_offset, f.bit_size, f.logical_min, f.logical_max) for f in report.fields] == \
        [(names[u], o, s, lo, hi) for u, o, s, lo, hi in expected]
    values = {f.control: data.draw(st.integers(f.logical_min, f.logical_max)) for f in report.fields}
    decoded = HidReportDecoder("g", layout).feed(build_report(report, values), 0)
    assert {e.control: e.raw for e in decoded} == values
