"""Fuzzing the MIDI decoder: random bytes never raise, and valid CCs after garbage still arrive."""
from __future__ import annotations

import queue

import mido
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fas_control import devices
from fas_control.devices.midi import MidiDecoder, _Framer
from fas_control.devices.midi.ids import parse_midi_id
from fas_control.devices.profiles import load_profile
from fas_control.sim.midi_box import MidiBox

SETTINGS = settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])

# CCs 64-95: not 14-bit halves (0-63), not NRPN/RPN selects or data entry (6, 38, 98-101)
valid_cc = st.tuples(st.integers(0, 15), st.integers(64, 95), st.integers(0, 127)).map(
    lambda t: [0xB0 | t[0], t[1], t[2]])
garbage = st.binary(min_size=0, max_size=40).map(list)
stream_parts = st.lists(st.one_of(valid_cc.map(lambda m: ("cc", m)), garbage.map(lambda g: ("junk", g))),
                        min_size=1, max_size=40)


def is_subsequence(needles, haystack) -> bool:
    it = iter(haystack)
    return all(any(item == n for item in it) for n in needles)


def expected_and_stream(parts):
    expected = [(f"ch{(m[0] & 0x0F) + 1}.cc{m[1]}", m[2]) for kind, m in parts if kind == "cc"]
    stream = [b for _, chunk in parts for b in chunk]
    return expected, stream


@SETTINGS
@given(stream_parts)
def test_valid_ccs_survive_garbage(parts):
    expected, stream = expected_and_stream(parts)
    decoder = MidiDecoder("fuzz")
    events = decoder.feed_bytes(stream, 0)
    assert is_subsequence(expected, [(e.control, e.raw) for e in events])


@SETTINGS
@given(st.binary(max_size=600), st.lists(st.integers(0, 600), max_size=20))
def test_chunking_never_matters(data, cuts):
    data = list(data)
    whole, split = MidiDecoder("fuzz"), MidiDecoder("fuzz")
    expected = whole.feed_bytes(data, 0)
    got, last = [], 0
    for cut in sorted(set(min(c, len(data)) for c in cuts)) + [len(data)]:
        got += split.feed_bytes(data[last:cut], 0)
        last = cut
    assert got == expected
    assert whole.take_problems() == split.take_problems()


NANO = load_profile("korg-nanokontrol2")


@SETTINGS
@given(st.binary(max_size=800), st.sampled_from([
    {}, {"profile": NANO}, {"cc14": [0, 7, 31], "pb": "unipolar"}, {"channel": 1, "nrpn": "off"}, {"cc14": "off"}]),
    st.integers(0, 3))
def test_random_bytes_give_only_well_formed_events(data, options, time_step):
    decoder = MidiDecoder("fuzz", **options)
    events = []
    for i in range(0, len(data), 7):  # chunks at advancing times, so pair windows open and close
        events += decoder.feed_bytes(data[i:i + 7], i * time_step * 1_000_000)
    for e in events:
        assert parse_midi_id(e.control) is not None, e
        if e.kind == "abs":
            assert -1.0 <= e.value <= 1.0
        elif e.kind == "rel":
            assert -64 <= e.value <= 63 and e.value == int(e.value)
        else:
            assert e.kind == "button" and e.value in (0.0, 1.0)
    assert all(isinstance(n, int) and n > 0 for n in decoder.take_problems().values())


messages = st.one_of(
    st.builds(lambda c, n, v: mido.Message("control_change", channel=c, control=n, value=v),
              st.integers(0, 15), st.integers(0, 127), st.integers(0, 127)),
    st.builds(lambda c, n, v: mido.Message("note_on", channel=c, note=n, velocity=v),
              st.integers(0, 15), st.integers(0, 127), st.integers(0, 127)),
    st.builds(lambda c, p: mido.Message("pitchwheel", channel=c, pitch=p), st.integers(0, 15),
              st.integers(-8192, 8191)),
    st.builds(lambda c, p: mido.Message("program_change", channel=c, program=p), st.integers(0, 15),
              st.integers(0, 127)),
    st.builds(lambda d: mido.Message("sysex", data=d), st.lists(st.integers(0, 127), max_size=8)),
    st.sampled_from([mido.Message("clock"), mido.Message("start"), mido.Message("stop")]),
)


@SETTINGS
@given(st.lists(messages, max_size=60))
def test_framer_agrees_with_mido_parser(msgs):
    stream = [b for m in msgs for b in m.bytes()]
    framed = []
    _Framer().feed(stream, framed, {})
    channel = [m.bytes() for m in mido.Parser(stream) if not m.is_realtime and m.type != "sysex"]
    assert framed == channel


class _Reader:
    """One in-process box and reader shared by the examples (starting one per example is slow)."""

    def __init__(self):
        self.box = MidiBox("inproc")
        self.reader = devices.open_device(self.box.reader_spec(), alias="fuzz")
        self.queue = queue.Queue()
        self.reader.start(self.queue.put)


_shared = None


def shared_reader() -> _Reader:
    global _shared
    if _shared is None:
        _shared = _Reader()
        import time

        deadline = time.monotonic() + 3
        while _shared.reader.status().state != "connected" and time.monotonic() < deadline:
            time.sleep(0.005)
    return _shared


@settings(max_examples=60, deadline=None)
@given(stream_parts)
def test_reader_survives_garbage_through_the_twin(parts):
    shared = shared_reader()
    expected, stream = expected_and_stream(parts)
    for i in range(0, len(stream), 5):
        shared.box.send_bytes(stream[i:i + 5])
    shared.box.send_bytes([0xB0, 0x60, 0x7F])  # a final marker, after a fresh status byte
    got = []
    while True:
        try:
            got.append(shared.queue.get_nowait())
        except queue.Empty:
            break
    pairs = [(e.control, e.raw) for e in got]
    assert pairs and pairs[-1] == ("ch1.cc96", 127)
    assert is_subsequence(expected, pairs)
    assert shared.reader.status().state == "connected"


def teardown_module(module):
    if _shared is not None:
        _shared.reader.stop()
        _shared.box.close()
