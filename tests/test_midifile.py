"""Standard MIDI file import (exact tick->ns times, CC, 14-bit CC, NRPN) and export."""
from __future__ import annotations

from fractions import Fraction

import mido
import pytest

from fas_control.errors import FasError
from fas_control.events import ControlEvent
from fas_control.logs.midifile import read_midi_file, write_midi_file


def test_fixture_every_cc_at_its_exact_time(fixtures_dir):
    path = fixtures_dir / "cc-automation.mid"
    take = read_midi_file(path, device="seq")
    midi = mido.MidiFile(path)
    ccs, tick = [], 0
    for msg in midi.tracks[0]:
        tick += msg.time
        if msg.type == "control_change":
            ccs.append((tick, msg.control, msg.value))
    assert len(take.events) == len(ccs)
    tpb = midi.ticks_per_beat
    for event, (tick, cc, value) in zip(take.events, ccs):
        exact = Fraction(tick * 500_000 * 1000, tpb)  # default tempo, in ns
        assert abs(event.t_ns - exact) <= Fraction(1, 2)
        assert abs(event.t_ns / 1e9 - mido.tick2second(tick, tpb, 500_000)) < 1e-9
        assert (event.device, event.control, event.raw, event.value) == ("seq", f"ch1.cc{cc}", value, value / 127)
    assert take.records[-1]["t_ns"] == pytest.approx(midi.length * 1e9, abs=1)


def _file_with(tmp_path, messages, tpb=480, name="t.mid"):
    midi = mido.MidiFile(type=0, ticks_per_beat=tpb)
    midi.tracks.append(mido.MidiTrack(messages))
    midi.save(tmp_path / name)
    return tmp_path / name


def test_tempo_changes_converted_exactly_without_drift(tmp_path):
    cc = lambda v, t: mido.Message("control_change", channel=2, control=7, value=v, time=t)
    msgs = [mido.MetaMessage("set_tempo", tempo=333_333, time=0)]
    msgs += [cc(i % 128, 1) for i in range(5000)]  # 5000 ticks at an awkward tempo
    msgs += [mido.MetaMessage("set_tempo", tempo=700_001, time=0), cc(1, 7), cc(2, 480)]
    take = read_midi_file(_file_with(tmp_path, msgs, tpb=7))
    t = [e.t_ns for e in take.events]
    expected_5000 = Fraction(5000 * 333_333 * 1000, 7)
    assert abs(t[4999] - expected_5000) <= Fraction(1, 2)
    assert abs(t[5000] - (expected_5000 + Fraction(7 * 700_001 * 1000, 7))) <= Fraction(1, 2)
    assert abs(t[5001] - (expected_5000 + Fraction(487 * 700_001 * 1000, 7))) <= Fraction(1, 2)
    assert take.events[0].control == "ch3.cc7"


def test_fourteen_bit_cc_and_nrpn(tmp_path):
    cc = lambda c, v, t=0: mido.Message("control_change", channel=0, control=c, value=v, time=t)
    msgs = [cc(1, 64), cc(33, 5, 10),  # 14-bit CC 1: MSB alone, then its LSB later: (64 << 7) | 5
            cc(1, 65, 10), cc(33, 0),  # an MSB+LSB pair at one instant is one change
            cc(99, 3), cc(98, 9), cc(6, 100, 10), cc(38, 27, 5),  # NRPN 3*128+9
            cc(7, 90, 10)]  # plain CC
    take = read_midi_file(_file_with(tmp_path, msgs))
    got = [(e.control, e.raw) for e in take.events]
    assert got == [("ch1.cc14:1", 64 << 7), ("ch1.cc14:1", (64 << 7) | 5), ("ch1.cc14:1", 65 << 7),
                   ("ch1.nrpn393", 100 << 7),
                   ("ch1.nrpn393", (100 << 7) | 27), ("ch1.cc7", 90)]
    assert take.events[1].value == ((64 << 7) | 5) / 16383


def test_daw_sorted_nrpn_ticks_apply_the_select_before_its_data(tmp_path):
    """A sequencer that sorts same-tick CCs by number writes CC6, CC38, CC98, CC99: data before select.
    Read in file order, every value lands on the previous parameter and two curves swap."""
    cc = lambda c, v, t=0, ch=0: mido.Message("control_change", channel=ch, control=c, value=v, time=t)
    msgs = []
    for k in range(4):  # two NRPN curves, 1 and 2, alternating ticks; ch2 sends CC7 in the same tick
        param = 1 + k % 2
        msgs += [cc(6, 10 * param + k, 0 if not msgs else 10), cc(38, 0), cc(98, param), cc(99, 0),
                 cc(7, k, 0, 1)]
    take = read_midi_file(_file_with(tmp_path, msgs))
    nrpn = [(e.control, e.raw >> 7) for e in take.events if "nrpn" in e.control]
    assert nrpn == [("ch1.nrpn1", 10), ("ch1.nrpn2", 21), ("ch1.nrpn1", 12), ("ch1.nrpn2", 23)]
    assert [e.raw for e in take.events if e.control == "ch2.cc7"] == [0, 1, 2, 3]


def test_nrpn_ticks_that_select_first_keep_file_order(tmp_path):
    cc = lambda c, v, t=0: mido.Message("control_change", channel=0, control=c, value=v, time=t)
    msgs = [cc(99, 0), cc(98, 1), cc(6, 5), cc(38, 0), cc(99, 0), cc(98, 2), cc(6, 7), cc(38, 0)]  # one tick
    take = read_midi_file(_file_with(tmp_path, msgs))
    assert [(e.control, e.raw >> 7) for e in take.events] == [("ch1.nrpn1", 5), ("ch1.nrpn2", 7)]


def test_pitch_bend_notes_and_rpn_decode_like_a_port(tmp_path):
    msgs = [mido.Message("pitchwheel", channel=15, pitch=-8192, time=0),
            mido.Message("pitchwheel", pitch=8191, time=10),
            mido.Message("note_on", note=60, velocity=99, time=10),
            mido.Message("note_on", note=60, velocity=0, time=10),
            mido.Message("control_change", control=101, value=0, time=10),
            mido.Message("control_change", control=100, value=0, time=0),
            mido.Message("control_change", control=6, value=2, time=0),
            mido.Message("sysex", data=[1, 2, 3], time=10)]
    take = read_midi_file(_file_with(tmp_path, msgs))
    got = [(e.control, e.raw, e.value, e.kind) for e in take.events]
    assert got[0] == ("ch16.pb", 0, -1.0, "abs") and got[1][:3] == ("ch1.pb", 16383, 1.0)
    assert got[2] == ("ch1.note60", 99, 1.0, "button") and got[3] == ("ch1.note60", 0, 0.0, "button")
    assert got[4][:2] == ("ch1.rpn0", 2 << 7)
    assert any("sysex" in p for p in take.problems)
    assert [e.t_ns for e in take.events] == [0, 10_416_667, 20_833_333, 31_250_000, 41_666_667]


def test_export_then_import_round_trip(tmp_path):
    start = 5_000_000_000
    events = [ControlEvent(start + 123_450_000, "faders", "ch1.cc7", 100, 100 / 127),
              ControlEvent(start + 200_000_000, "faders", "ch2.cc14:3", 12345, 12345 / 16383),
              ControlEvent(start + 250_000_050, "faders", "ch1.nrpn1000", 16000, 16000 / 16383),
              ControlEvent(start + 300_000_000, "faders", "ch1.pb", 0, -1.0),
              ControlEvent(start + 310_000_000, "faders", "ch1.note36", 127, 1.0, "button"),
              ControlEvent(start + 320_000_000, "faders", "ch1.note36", 0, 0.0, "button"),
              ControlEvent(start + 330_000_000, "hid", "x_axis", 5, 0.5)]  # not MIDI: left out
    lookalike = ControlEvent(start + 1, "serialbox", "ch1.cc7", 3, 0.1)  # a MIDI-like id from a serial device
    n = write_midi_file(events + [lookalike], tmp_path / "out.mid", start,
                        devices={"faders": "sim:midi?transport=inproc", "serialbox": "serial:/dev/ttyACM0"})
    assert n == 6
    back = read_midi_file(tmp_path / "out.mid", device="faders", start_ns=start)
    assert [(e.control, e.raw, e.value, e.kind) for e in back.events] == [
        (e.control, e.raw, e.value, e.kind) for e in events[:6]]
    for a, b in zip(back.events, events):
        assert abs(a.t_ns - b.t_ns) <= 25_000  # ticks of 50 µs
    assert mido.MidiFile(tmp_path / "out.mid").tracks[0][0].name == "faders"


def test_fixture_export_round_trip_keeps_values(tmp_path, fixtures_dir):
    take = read_midi_file(fixtures_dir / "cc-automation.mid")
    write_midi_file(take.events, tmp_path / "again.mid", take.start_ns)
    again = read_midi_file(tmp_path / "again.mid")
    assert [(e.control, e.raw) for e in again.events] == [(e.control, e.raw) for e in take.events]
    assert max(abs(a.t_ns - b.t_ns) for a, b in zip(again.events, take.events)) <= 25_000


def test_bad_files_are_user_errors(tmp_path):
    (tmp_path / "bad.mid").write_bytes(b"MThd\x00\x00\x00\x06garbage")
    with pytest.raises(FasError, match="bad.mid: not a readable standard MIDI file"):
        read_midi_file(tmp_path / "bad.mid")
    with pytest.raises(FasError, match="no such MIDI file"):
        read_midi_file(tmp_path / "none.mid")
    with pytest.raises(FasError, match="no MIDI events"):
        write_midi_file([ControlEvent(1, "hid", "x", 1, 1.0)], tmp_path / "e.mid", 0)


def test_export_command_imports_a_mid_as_a_log_and_back(tmp_path, fixtures_dir):
    from fas_control.cli import main
    from fas_control.logs import read_take

    source = fixtures_dir / "cc-automation.mid"
    assert main(["export", str(source), "--log", str(tmp_path / "take.jsonl.gz"), "--device", "seq", "--quiet"]) == 0
    take = read_take(tmp_path / "take.jsonl.gz")
    assert take.events == read_midi_file(source, device="seq").events
    assert take.header["source"]["kind"] == "midi" and take.header["devices"] == {"seq": "midifile:cc-automation.mid"}
    assert [r["type"] for r in take.records] == ["end"] and take.end_ns == 7_973_958_333
    assert main(["export", str(tmp_path / "take.jsonl.gz"), "--midi", str(tmp_path / "back.mid"), "--quiet"]) == 0
    back = read_midi_file(tmp_path / "back.mid", device="seq")
    assert [(e.control, e.raw) for e in back.events] == [(e.control, e.raw) for e in take.events]


def test_export_command_needs_an_output(tmp_path, fixtures_dir, capsys):
    from fas_control.cli import main

    assert main(["export", str(fixtures_dir / "cc-automation.mid")]) == 2
    assert "--openface CSV, --midi MID and/or --log JSONL" in capsys.readouterr().err
