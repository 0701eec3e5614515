"""MIDI input: the decoder, the profiles, the gestures, the twin through the reader (in-process and JACK)."""
from __future__ import annotations

import queue
import time

import mido
import numpy as np
import pytest

from fas_control import devices
from fas_control.devices import midi
from fas_control.devices.midi import MidiDecoder, decode_relative, encode_relative
from fas_control.devices.profiles import ControlSpec, Profile, list_profiles, load_profile
from fas_control.errors import ConfigError, FasError
from fas_control.sim.gestures import (Drop, Flood, Garbage, Hold, Jitter, Ramp, Script, Sine, Step, Unplug, noise,
                          together)
from fas_control.sim.midi_box import MidiBox, sim_reader

CC, NOTE_ON, NOTE_OFF, PB = 0xB0, 0x90, 0x80, 0xE0


def cc(n, v, ch=1):
    return [CC | ch - 1, n, v]


def decode(data, decoder=None, t_ns=0, **kwargs):
    decoder = decoder or MidiDecoder("dev", **kwargs)
    return decoder.feed_bytes(data, t_ns)


def values(events):
    return [(e.control, e.raw, round(e.value, 6), e.kind) for e in events]


# --- decoder: every message kind ------------------------------------------------------------------
def test_7bit_cc_on_every_channel():
    events = decode(cc(7, 0) + cc(7, 127, ch=16) + cc(0, 64, ch=4))
    assert values(events) == [("ch1.cc7", 0, 0.0, "abs"), ("ch16.cc7", 127, 1.0, "abs"),
                              ("ch4.cc0", 64, round(64 / 127, 6), "abs")]
    assert all(e.device == "dev" and e.t_ns == 0 for e in events)


def test_notes_are_buttons():
    events = decode([NOTE_ON, 36, 100, NOTE_ON, 36, 0, NOTE_ON | 2, 40, 1, NOTE_OFF | 2, 40, 64])
    assert values(events) == [("ch1.note36", 100, 1.0, "button"), ("ch1.note36", 0, 0.0, "button"),
                              ("ch3.note40", 1, 1.0, "button"), ("ch3.note40", 64, 0.0, "button")]


@pytest.mark.parametrize("raw, expected", [(0, -1.0), (8192, 0.0), (16383, 1.0), (4096, -0.5)])
def test_pitch_bend_bipolar(raw, expected):
    (event,) = decode([PB, raw & 0x7F, raw >> 7])
    assert (event.control, event.raw, event.kind) == ("ch1.pb", raw, "abs")
    assert event.value == pytest.approx(expected)


def test_pitch_bend_unipolar_by_option_and_by_profile():
    (event,) = decode([PB | 1, 0, 64], pb="unipolar")
    assert event.value == pytest.approx(8192 / 16383)
    profile = Profile("motor", "midi", controls={"motor1": ControlSpec("ch1.pb", range="unipolar")})
    first, second = decode([PB, 0, 0, PB | 1, 0, 0], profile=profile)
    assert (first.value, second.value) == (0.0, -1.0)  # only channel 1 is the profile's motor fader


def test_14bit_cc_declared_msb_first_and_new_msb_resets_lsb():
    decoder = MidiDecoder("dev", cc14=[7])
    pair = decode(cc(7, 0x40) + cc(39, 0x01), decoder, t_ns=0)
    assert values(pair)[-1] == ("ch1.cc14:7", 0x2001, round(0x2001 / 16383, 6), "abs")
    (coarse,) = decode(cc(7, 0x41), decoder, t_ns=10**9)
    assert coarse.raw == 0x41 << 7  # the LSB was reset by the new MSB


def test_14bit_cc_lsb_first_is_learned_from_the_pair_order():
    decoder = MidiDecoder("dev", cc14=[1])
    out = []
    for i, raw in enumerate([0x1F7F, 0x2000, 0x2005]):
        t = i * 10**8  # 100 ms between moves, 50 us inside a pair
        out += decode(cc(33, raw & 0x7F), decoder, t)
        out += decode(cc(1, raw >> 7), decoder, t + 50_000)
    finals = [e.raw for e in out[1::2]]
    assert finals == [0x1F7F, 0x2000, 0x2005]


def test_14bit_cc_is_read_as_7bit_until_an_lsb_arrives():
    (event,) = decode(cc(2, 127), cc14=[2])
    assert (event.control, event.value) == ("ch1.cc14:2", 1.0)


def test_14bit_pairs_back_to_back_are_learned_without_a_profile():
    decoder = MidiDecoder("dev")
    out = []
    for i in range(5):  # a pair every 50 ms, its halves together
        out += decode(cc(5, 10 + i) + cc(37, 3), decoder, t_ns=i * 5 * 10**7)
    controls = [e.control for e in out]
    assert controls[:5] == ["ch1.cc5", "ch1.cc37", "ch1.cc5", "ch1.cc37", "ch1.cc5"]
    assert set(controls[5:]) == {"ch1.cc14:5"}
    assert out[-1].raw == (14 << 7) | 3


def test_14bit_not_learned_from_distant_or_profile_claimed_pairs():
    far = MidiDecoder("dev")
    for i in range(6):  # CC 5 then CC 37 a second later: two controls, not a pair
        decode(cc(5, i), far, t_ns=2 * i * 10**9)
        decode(cc(37, i), far, t_ns=(2 * i + 1) * 10**9)
    assert decode(cc(5, 1), far, t_ns=99 * 10**9)[0].control == "ch1.cc5"
    nano = MidiDecoder("dev", profile=load_profile("korg-nanokontrol2"))
    out = []
    for i in range(6):  # fader 1 (CC 0) and solo 1 (CC 32) back to back stay what the profile says
        out += decode(cc(0, i) + cc(32, 127), nano, t_ns=i * 1000)
    assert {e.control for e in out} == {"ch1.cc0", "ch1.cc32"}
    assert {e.kind for e in out if e.control == "ch1.cc32"} == {"button"}


def test_14bit_pairs_must_be_adjacent_to_be_learned():
    decoder = MidiDecoder("dev")
    out = []
    for i in range(6):  # another CC between the halves: not a pair
        out += decode(cc(5, i) + cc(70, i) + cc(37, 3), decoder, t_ns=i * 5 * 10**7)
    assert "ch1.cc14:5" not in {e.control for e in out}


def test_14bit_and_nrpn_bipolar_from_a_profile():
    profile = Profile("pan", "midi", controls={"pan": ControlSpec("ch1.cc14:4", range="bipolar"),
                                                "tune": ControlSpec("ch2.nrpn5", range="bipolar")})
    decoder = MidiDecoder("dev", profile=profile)
    low, mid = decode(cc(4, 0) + cc(36, 0), decoder)[-1], decode(cc(4, 64) + cc(36, 0), decoder, 10**9)[-1]
    assert (low.value, mid.value) == (-1.0, 0.0)
    (top,) = decode(cc(99, 0, ch=2) + cc(98, 5, ch=2) + cc(6, 127, ch=2), decoder, 2 * 10**9)
    assert (top.control, top.value) == ("ch2.nrpn5", 1.0)


def test_nrpn_select_data_and_null_clears():
    decoder = MidiDecoder("dev")
    events = decode(cc(99, 2) + cc(98, 44) + cc(6, 64) + cc(38, 1), decoder)
    param = 2 << 7 | 44
    assert values(events) == [(f"ch1.nrpn{param}", 64 << 7, round(64 / 127, 6), "abs"),
                              (f"ch1.nrpn{param}", 64 << 7 | 1, round((64 << 7 | 1) / 16383, 6), "abs")]
    cleared = decode(cc(99, 127) + cc(98, 127) + cc(6, 5), decoder, t_ns=10**9)
    assert values(cleared) == [("ch1.cc6", 5, round(5 / 127, 6), "abs")]
    rpn = decode(cc(101, 0) + cc(100, 0) + cc(6, 2), decoder, t_ns=2 * 10**9)
    assert [e.control for e in rpn] == ["ch1.rpn0"]


def test_nrpn_off_reads_plain_ccs():
    events = decode(cc(99, 2) + cc(6, 64), nrpn="off")
    assert [e.control for e in events] == ["ch1.cc99", "ch1.cc6"]


ENCODER_CASES = {
    "twos_complement": {1: 1, 63: 63, 127: -1, 65: -63, 64: -64, 0: 0},
    "binary_offset": {65: 1, 63: -1, 64: 0, 127: 63, 0: -64},
    "sign_magnitude": {1: 1, 63: 63, 65: -1, 127: -63, 0: 0, 64: 0},
}


@pytest.mark.parametrize("encoding", sorted(ENCODER_CASES))
def test_relative_encodings(encoding):
    for raw, steps in ENCODER_CASES[encoding].items():
        assert decode_relative(raw, encoding) == steps, (raw, steps)
    for steps in range(-63, 64):
        assert decode_relative(encode_relative(steps, encoding), encoding) == steps
    profile = Profile("enc", "midi", controls={"enc1": ControlSpec("ch1.cc16", "rel", encoding)})
    raw = encode_relative(-3, encoding)
    (event,) = decode(cc(16, raw), profile=profile)
    assert (event.kind, event.value, event.raw) == ("rel", -3.0, raw)


def test_cc_buttons_from_a_profile_press_at_64():
    profile = load_profile("korg-nanokontrol2")
    events = decode(cc(41, 127) + cc(41, 0) + cc(41, 64) + cc(41, 63), profile=profile)
    assert [(e.control, e.kind, e.value) for e in events] == [("ch1.cc41", "button", 1.0), ("ch1.cc41", "button", 0.0),
                                                               ("ch1.cc41", "button", 1.0), ("ch1.cc41", "button", 0.0)]


def test_channel_filter():
    events = decode(cc(1, 1, ch=1) + cc(1, 2, ch=2) + [NOTE_ON | 1, 3, 9], channel=2)
    assert [e.control for e in events] == ["ch2.cc1", "ch2.note3"]


def test_feed_message_matches_feed_bytes():
    messages = [mido.Message("control_change", channel=3, control=10, value=99),
                mido.Message("note_on", note=60, velocity=0), mido.Message("pitchwheel", pitch=-8192),
                mido.Message("sysex", data=[1, 2, 3]), mido.Message("clock")]
    a, b = MidiDecoder("dev"), MidiDecoder("dev")
    from_messages = [e for m in messages for e in a.feed_message(m, 5)]
    from_bytes = b.feed_bytes([byte for m in messages for byte in m.bytes()], 5)
    assert values(from_messages) == values(from_bytes) and len(from_bytes) == 3
    assert a.take_problems() == b.take_problems() == {"sysex": 1}


# --- decoder: bad input ---------------------------------------------------------------------------
def test_running_status_and_realtime_inside_messages():
    stream = [CC, 7, 10, 7, 0xF8, 20, 0xFE, 8, 30, NOTE_ON, 60, 100, 61, 0]
    decoder = MidiDecoder("dev")
    assert values(decode(stream, decoder)) == [
        ("ch1.cc7", 10, round(10 / 127, 6), "abs"), ("ch1.cc7", 20, round(20 / 127, 6), "abs"),
        ("ch1.cc8", 30, round(30 / 127, 6), "abs"), ("ch1.note60", 100, 1.0, "button"),
        ("ch1.note61", 0, 0.0, "button")]
    assert decoder.take_problems() == {}


def test_sysex_garbage_and_truncation_are_counted_and_good_data_survives():
    stream = ([0x03, 0x04] + cc(1, 1) + [0xF0, 0x7E, 0x01, 0x02, 0xF7] + [0x05]  # garbage, sysex, stray byte
              + [CC, 2] + cc(3, 3) + [0xF4, 0xF5] + [0xF0, 9, 9] + cc(4, 4) + [0xF7])
    decoder = MidiDecoder("dev")
    events = decode(stream, decoder)
    assert [(e.control, e.raw) for e in events] == [("ch1.cc1", 1), ("ch1.cc3", 3), ("ch1.cc4", 4)]
    assert decoder.take_problems() == {"garbage": 6, "sysex": 2, "truncated": 2}
    assert decoder.take_problems() == {}


def test_overlong_sysex_is_counted_once():
    decoder = MidiDecoder("dev")
    decode([0xF0] + [1] * (midi.MAX_SYSEX + 10) + [0xF7] + cc(9, 9), decoder)
    assert decoder.take_problems() == {"overlong": 1, "sysex": 1}


def test_chunking_does_not_change_the_result():
    rng = np.random.default_rng(7)
    stream = rng.integers(0, 256, 3000).tolist()
    whole, split = MidiDecoder("dev"), MidiDecoder("dev")
    expected = values(decode(stream, whole))
    got = []
    cuts = np.sort(rng.choice(len(stream), 200, replace=False))
    for chunk in np.split(np.array(stream), cuts):
        got += values(decode(chunk.tolist(), split))
    assert got == expected and len(expected) > 10
    assert whole.take_problems() == split.take_problems()


def test_framer_agrees_with_mido_parser_on_clean_streams():
    rng = np.random.default_rng(3)
    kinds = ["control_change", "note_on", "note_off", "pitchwheel", "program_change", "aftertouch", "polytouch"]
    messages = []
    for _ in range(300):
        kind = kinds[rng.integers(len(kinds))]
        fields = {"channel": int(rng.integers(16))}
        if kind == "control_change":
            fields.update(control=int(rng.integers(128)), value=int(rng.integers(128)))
        elif kind in ("note_on", "note_off", "polytouch"):
            fields.update(note=int(rng.integers(128)), **({"value": int(rng.integers(128))} if kind == "polytouch"
                                                          else {"velocity": int(rng.integers(128))}))
        elif kind == "pitchwheel":
            fields.update(pitch=int(rng.integers(-8192, 8192)))
        elif kind == "program_change":
            fields.update(program=int(rng.integers(128)))
        else:
            fields.update(value=int(rng.integers(128)))
        messages.append(mido.Message(kind, **fields))
    stream = [b for m in messages for b in m.bytes()]
    framed = []
    midi._Framer().feed(stream, framed, {})
    assert framed == [m.bytes() for m in mido.Parser(stream)]


# --- profiles -----------------------------------------------------------------------------------
def test_shipped_profiles_load_with_their_factory_numbers():
    names = list_profiles()
    assert {"korg-nanokontrol2", "akai-midimix", "behringer-xtouch-mini", "novation-launch-control-xl"} <= set(names)
    nano = load_profile("korg-nanokontrol2")
    assert (nano.name, nano.transport, nano.match) == ("Korg nanoKONTROL2", "midi", "nanoKONTROL2")
    ids = {name: spec.id for name, spec in nano.controls.items()}
    assert [ids[f"fader{i}"] for i in range(1, 9)] == [f"ch1.cc{n}" for n in range(8)]
    assert [ids[f"knob{i}"] for i in range(1, 9)] == [f"ch1.cc{n}" for n in range(16, 24)]
    assert (ids["solo1"], ids["mute1"], ids["rec8"]) == ("ch1.cc32", "ch1.cc48", "ch1.cc71")
    assert [ids[k] for k in ("play", "stop", "rewind", "fast_forward", "record", "cycle")] == \
        [f"ch1.cc{n}" for n in range(41, 47)]
    assert nano.by_id("ch1.cc41").name == "play" and nano.by_id("ch1.cc41").kind == "button"
    for name in ("korg-nanokontrol2", "akai-midimix", "behringer-xtouch-mini", "novation-launch-control-xl"):
        profile = load_profile(name)
        assert profile.transport == "midi" and len(profile.controls) >= 20
        assert load_profile(profile.name).path == profile.path  # found by display name too


def test_profile_errors_say_file_line_and_field(tmp_path):
    path = tmp_path / "box.toml"
    path.write_text('name = "Box"\ntransport = "midi"\n\n[controls]\nfader1 = { id = "ch1.cc0" }\n'
                    'knob1 = { id = "ch1.cc1", kind = "spin" }\n')
    with pytest.raises(ConfigError) as info:
        load_profile(path)
    assert str(info.value).startswith(f"{path}:6: controls.knob1: kind 'spin'")
    path.write_text('name = "Box"\ntransport = "midi"\n[controls]\nf = { id = "ch17.cc0" }\n')
    with pytest.raises(ConfigError, match=r":4: controls.f: .*channel must be 1-16"):
        load_profile(path)
    path.write_text('name = "Box"\ntransport = "midi"\n[controls]\nf = { id = "ch1.cc0", kind = "rel" }\n')
    with pytest.raises(ConfigError, match="needs an encoding"):
        load_profile(path)
    path.write_text('name = "Box"\ntransport = "usb"\n')
    with pytest.raises(ConfigError, match=r":2: transport: 'usb'"):
        load_profile(path)
    path.write_text('name = "Box"\ntransport = \n')
    with pytest.raises(ConfigError, match=r"box.toml:2: not valid TOML"):
        load_profile(path)
    with pytest.raises(FasError, match="not found"):
        load_profile("no-such-box")


# --- gestures ------------------------------------------------------------------------------------
def test_gesture_values():
    ramp = Ramp("a", 0.2, 0.8, t0=1.0, duration=2.0)
    assert ramp.value_at(np.array([0.0, 1.0, 2.0, 3.0, 9.0])).tolist() == pytest.approx([0.2, 0.2, 0.5, 0.8, 0.8])
    assert Sine("s", 0.5, 0.25, freq=1.0, t0=0.0, duration=1.0).value_at(0.25) == pytest.approx(0.75)
    assert Hold("h", 0.3, 0, 1).value_at(0.7) == pytest.approx(0.3)
    assert Sine("s", 0.5, 2.0, 1.0).value_at(0.25) == 1.0  # clipped
    jitter = Jitter(Hold("j", 0.5, 0, 1), amplitude=0.1, seed=4)
    t = np.linspace(0, 1, 500)
    noisy = jitter.value_at(t)
    assert np.all(np.abs(noisy - 0.5) <= 0.1) and noisy.std() > 0.03
    assert np.array_equal(noisy, jitter.value_at(t)) and not np.array_equal(noise(t, 4), noise(t, 5))


def test_script_samples_in_time_order_with_exact_ends():
    script = Script([Ramp("a", 0, 1, 0.0, 0.1), *together(["b", "c"], Step(None, 1.0, t0=0.05)),
                     Jitter(Hold("d", 0.5, 0.02, 0.013), 0.01), Unplug(0.2, 0.3), Garbage(0.1)])
    samples = list(script.samples(rate=100))
    times = [s[0] for s in samples]
    assert times == sorted(times)
    a = [(t, v) for t, c, v in samples if c == "a"]
    assert len(a) == 11 and a[-1] == pytest.approx((0.1, 1.0))
    assert [(t, c) for t, c, _ in samples if c in "bc"] == [(0.05, "b"), (0.05, "c")]
    assert [t for t, c, _ in samples if c == "d"] == pytest.approx([0.02, 0.03, 0.033])
    assert script.duration == pytest.approx(0.5) and [type(f) for f in script.faults] == [Garbage, Unplug]


# --- the twin through the reader (in process) -----------------------------------------------------
def drain(q: queue.Queue) -> list:
    out = []
    while True:
        try:
            out.append(q.get_nowait())
        except queue.Empty:
            return out


def wait_for(predicate, timeout=3.0, step=0.005):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(step)
    return predicate()


@pytest.fixture
def inproc_box():
    box = MidiBox("inproc")
    readers = []

    def open_reader(**options):
        reader = devices.open_device(box.reader_spec(**options), alias="faders")
        q = queue.Queue()
        reader.start(q.put)
        readers.append(reader)
        assert wait_for(lambda: reader.status().state == "connected"), reader.status()
        return reader, q

    yield box, open_reader
    for reader in readers:
        reader.stop()
    box.close()


def test_inproc_twin_ramp_arrives_in_order(inproc_box):
    box, open_reader = inproc_box
    reader, q = open_reader()
    box.play(Script([Ramp("ch1.cc7", 0, 1, 0, 0.1), Ramp("ch2.cc14:3", 0, 1, 0, 0.1)]), rate=400).wait(5)
    events = drain(q)
    sent7 = [raw for _, control, raw, _ in box.sent if control == "ch1.cc7"]
    assert [e.raw for e in events if e.control == "ch1.cc7"] == sent7 and sent7[-1] == 127
    fine = [e for e in events if e.control == "ch2.cc14:3"]
    assert fine[-1].raw == 16383 and fine[-1].value == 1.0 and len(fine) > 20
    assert all(b.t_ns >= a.t_ns for a, b in zip(events, events[1:]))
    assert reader.status().events == len(events) and reader.status().counters == {}


def test_inproc_lsb_first_twin_gives_exact_14bit_values(inproc_box):
    box, open_reader = inproc_box
    box.lsb_first = True
    reader, q = open_reader(cc14="9")
    targets = [0.1, 0.5, 0.5003, 0.9, 1.0]
    for value in targets:
        box.send("ch1.cc14:9", value)
        time.sleep(0.02)  # a pause between moves, as a hand makes
    finals = [e.raw for e in drain(q)][1::2]
    assert finals == [round(v * 16383) for v in targets]


def test_inproc_twin_with_profile_names(inproc_box):
    box, open_reader = inproc_box
    box.profile = load_profile("korg-nanokontrol2")
    reader, q = open_reader(profile="korg-nanokontrol2")
    box.send("fader2", 0.5)
    box.send("solo1", 1.0)
    box.send("solo1", 0.0)
    assert values(drain(q)) == [("ch1.cc1", 64, round(64 / 127, 6), "abs"), ("ch1.cc32", 127, 1.0, "button"),
                                ("ch1.cc32", 0, 0.0, "button")]


@pytest.mark.parametrize("encoding", sorted(ENCODER_CASES))
def test_inproc_relative_encoder_steps_add_up(tmp_path, encoding):
    path = tmp_path / "enc.toml"
    path.write_text(f'name = "Enc"\ntransport = "midi"\n[controls]\n'
                    f'enc1 = {{ id = "ch2.cc16", kind = "rel", encoding = "{encoding}" }}\n')
    with MidiBox("inproc", profile=str(path)) as box:
        reader = devices.open_device(box.reader_spec(), alias="enc")
        q = queue.Queue()
        reader.start(q.put)
        try:
            assert wait_for(lambda: reader.status().state == "connected")
            for position in [0.5, 0.2, 0.9, 0.0]:
                box.send("enc1", position)
            events = drain(q)
        finally:
            reader.stop()
    assert {e.kind for e in events} == {"rel"}
    assert [e.value for e in events] == [63.0, 1.0, -39.0, 63.0, 26.0, -63.0, -51.0]  # at most 63 a message
    assert sum(e.value for e in events) == 0.0


def test_inproc_faults_garbage_drop_flood(inproc_box):
    box, open_reader = inproc_box
    reader, q = open_reader()
    box.play(Script([Garbage(0.0, nbytes=400, seed=11), Step("ch1.cc20", 0.5, t0=0.01),
                     Drop(t0=0.02, duration=0.03), Ramp("ch1.cc21", 0, 1, 0.02, 0.02),
                     Flood(0.06, control="ch1.cc22", count=3000), Step("ch1.cc23", 1.0, t0=0.07)]), rate=1000).wait(5)
    events = drain(q)
    assert sum(reader.status().counters.values()) > 0
    assert box.dropped > 0 and not [e for e in events if e.control == "ch1.cc21"]
    assert len([e for e in events if e.control == "ch1.cc22"]) == 3000
    assert [(e.control, e.raw) for e in events if e.control in ("ch1.cc20", "ch1.cc23")] == \
        [("ch1.cc20", 64), ("ch1.cc23", 127)]


def test_bad_input_is_logged_at_most_once_a_second_per_kind(inproc_box, caplog):
    box, open_reader = inproc_box
    reader, q = open_reader()
    with caplog.at_level("WARNING", logger="fas_control.devices"):
        for _ in range(200):
            box.send_bytes([0x01, 0x02, 0xF0, 0x01, 0xF7])
    lines = [r.getMessage() for r in caplog.records if r.name == "fas_control.devices"]
    assert len([m for m in lines if "(garbage)" in m]) == 1 and len([m for m in lines if "(sysex)" in m]) == 1
    assert reader.status().counters == {"garbage": 400, "sysex": 200}


def test_inproc_hot_plug_resumes_within_a_second(inproc_box):
    box, open_reader = inproc_box
    reader, q = open_reader()
    box.unplug()
    assert wait_for(lambda: reader.status().state == "lost", 1.0), reader.status()
    time.sleep(0.6)  # let the backoff reach its longest wait
    replugged = time.monotonic_ns()
    box.replug()
    assert wait_for(lambda: box.send("ch1.cc1", np.random.rand()) and q.qsize() > 0, 1.0)
    first = q.get_nowait()
    assert (first.t_ns - replugged) / 1e9 < 1.0 and reader.status().state == "connected"


def test_sim_reader_plays_a_sweep():
    reader = sim_reader({"transport": "inproc", "profile": "korg-nanokontrol2"}, alias="sim")
    q = queue.Queue()
    reader.start(q.put)
    try:
        assert wait_for(lambda: q.qsize() >= 5, 3.0)
        assert {e.control for e in drain(q)} <= {f"ch1.cc{n}" for n in range(8)}
    finally:
        reader.stop()
    assert not reader.box.plugged


def test_spec_errors():
    with pytest.raises(FasError, match="unknown option 'speed'"):
        devices.open_device("midi:x?api=inproc&speed=3")
    with pytest.raises(FasError, match="channel '17'"):
        devices.open_device("midi:x?api=inproc&channel=17")
    with pytest.raises(FasError, match="MIDI api 'pipewire'"):
        devices.open_device("midi:x?api=pipewire")
    with pytest.raises(FasError, match="name a port"):
        devices.open_device("midi:?api=inproc")
    with pytest.raises(FasError, match="cc14='40'"):
        devices.open_device("midi:x?api=inproc&cc14=40")
    reader = devices.open_device("midi:?api=inproc&profile=akai-midimix&cc14=0-3,7")
    assert reader.port == "MIDI Mix" and reader.decoder._cc14_all == {0, 1, 2, 3, 7}


def test_backend_problem_and_list_devices(monkeypatch):
    monkeypatch.setattr(midi.rtmidi_backend, "ALSA_SEQ", "/nonexistent/snd/seq")
    assert midi.backend_problem("alsa") == "ALSA sequencer not available (/nonexistent/snd/seq missing)"
    monkeypatch.setenv("FAS_MIDI_API", "inproc")
    assert midi.default_api() == "inproc" and midi.backend_problem() is None
    with MidiBox("inproc", port_name="listed-box") as box:
        assert any(line.startswith("midi:listed-box?api=inproc") for line in midi.list_devices())
    assert not any("listed-box" in line for line in midi.list_devices())


# --- JACK: the real MIDI stack ----------------------------------------------------------------------
@pytest.mark.jack
def test_jack_reader_gets_the_twins_events_with_arrival_times(jack_server):
    assert midi.backend_problem("jack") is None
    with MidiBox("jack") as box:
        assert any(box.port_name in line for line in midi.list_devices())
        reader = devices.open_device(box.reader_spec(), alias="jack-faders")
        q = queue.Queue()
        reader.start(q.put)
        try:
            assert wait_for(lambda: reader.status().state == "connected", 3.0), reader.status()
            xruns = jack_server.xruns()
            box.play(Script([Ramp("ch1.cc7", 0, 1, 0, 0.2), Ramp("ch3.pb", 0.5, 1.0, 0, 0.2),
                             Step("ch1.note36", 1.0, 0.1)]), rate=200).wait(5)
            wait_for(lambda: q.qsize() >= len(box.sent), 3.0)
            events = drain(q)
            xruns = jack_server.xruns() - xruns
        finally:
            reader.stop()
    sent = [(control, raw) for _, control, raw, _ in box.sent]
    if xruns == 0:  # an idle machine: every message, once, in order
        assert [(e.control, e.raw) for e in events] == sent
    else:  # JACK drops (and repeats) events in an xrun, as a bare rtmidi client sees too
        assert len(events) >= 0.7 * len(sent), (len(events), len(sent), xruns)
    # each value is one the box sent, arriving after it was sent: within 200 ms, or within 3 s when the
    # loaded server xruns (its dummy driver then stalls ~0.5 s; a bare rtmidi client sees the same)
    limit_ns = 200_000_000 if xruns == 0 else 3_000_000_000
    for event in events:
        t_sent = [t for t, control, raw, _ in box.sent if (control, raw) == (event.control, event.raw)]
        assert t_sent and 0 <= event.t_ns - t_sent[0] < limit_ns, (event, xruns)
    assert events[-1].value == pytest.approx(1.0) or xruns > 0
    assert reader.status().counters == {}


@pytest.mark.jack
def test_jack_hot_plug_and_garbage(jack_server):
    seen = []
    with MidiBox("jack") as box:
        reader = devices.open_device(box.reader_spec(), alias="jack-hotplug")
        q = queue.Queue()
        reader.start(q.put)
        try:
            assert wait_for(lambda: reader.status().state == "connected", 3.0)
            box.garbage(60, seed=5)
            assert wait_for(lambda: box.send("ch1.cc1", 0.25 + np.random.rand() / 2) is not None
                            and any(e.control == "ch1.cc1" for e in drain_into(q, seen)), 1.0, step=0.02)
            box.unplug()
            assert wait_for(lambda: reader.status().state == "lost", 1.0), reader.status()
            time.sleep(0.6)  # let the backoff reach its longest wait
            xruns = jack_server.xruns()
            replugged = time.monotonic_ns()
            box.replug()
            resumed = wait_for(lambda: box.send("ch1.cc2", np.random.rand()) is not None
                               and any(e.control == "ch1.cc2" for e in drain_into(q, seen)), 3.0, step=0.02)
            assert resumed, reader.status()
            first = next(e for e in seen if e.control == "ch1.cc2")
            limit_s = 1.0 if jack_server.xruns() == xruns else 2.5  # a stalled server adds its stall
            assert (first.t_ns - replugged) / 1e9 < limit_s and reader.status().state == "connected"
            assert sum(reader.status().counters.values()) > 0
        finally:
            reader.stop()


def drain_into(q, sink):
    sink.extend(drain(q))
    return sink
