"""Fuzzing the pure parsers: no exception escapes, and valid data after garbage is still delivered."""
from __future__ import annotations

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from devices.hid_descriptor import DescriptorError, HidLayout, HidReportDecoder, build_report, parse_descriptor
from devices.protocols import MAX_LINE, CobsFrameParser, TextLineParser, encode_cobs_frame
from sim.hid_box import AXES, SLIDER_BOX_DESCRIPTOR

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
