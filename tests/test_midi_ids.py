"""One MIDI control-id grammar: the decoder's ids parse everywhere (profiles, mappings, MIDI files)."""
from __future__ import annotations

import pytest

from fas_control.devices.midi import MidiDecoder
from fas_control.devices.midi.ids import MidiControlId, parse_midi_id
from fas_control.devices.profiles import load_profile
from fas_control.logs.midifile import event_messages, is_midi_control
from fas_control.mapping import parse_mapping

IDS = ["ch1.cc0", "ch16.cc127", "ch1.cc14:31", "ch2.nrpn16383", "ch1.rpn0", "ch3.pb", "ch10.note36"]


@pytest.mark.parametrize("text", IDS)
def test_parse_and_format_round_trip(text):
    cid = MidiControlId.parse(text)
    assert str(cid) == text and parse_midi_id(text) == cid


@pytest.mark.parametrize("text, reason", [
    ("ch0.cc1", "channel must be 1-16"), ("ch17.pb", "channel must be 1-16"), ("ch1.cc128", "0-127"),
    ("ch1.cc14:32", "MSB is on CC 0-31"), ("ch1.nrpn16384", "0-16383"), ("ch1.note200", "0-127"),
    ("cc7", "expected ch{C}.cc{N}"), ("ch1.cc", "expected"), ("ch1.rpn", "expected")])
def test_bad_ids_say_why(text, reason):
    with pytest.raises(ValueError, match=reason.replace("{", r"\{").replace("}", r"\}")):
        MidiControlId.parse(text)
    assert parse_midi_id(text) is None


def test_canonical_form():
    assert str(MidiControlId.parse("ch01.cc07")) == "ch1.cc7"


def _rpn_event():
    decoder = MidiDecoder("nano")
    events = decoder.feed_bytes([0xB0, 101, 0, 0xB0, 100, 0, 0xB0, 6, 2, 0xB0, 38, 0], 0)
    return events[-1]


def test_every_id_the_decoder_emits_is_accepted_by_a_mapping_on_a_profiled_device():
    event = _rpn_event()
    assert event.control == "ch1.rpn0"
    text = f'''[devices]
nano = {{ spec = "midi:nanoKONTROL2", profile = "korg-nanokontrol2" }}
[[binding]]
control = "nano.{event.control}"
target = "AU12"
'''
    mapping = parse_mapping(text, "m.toml")  # raised "unknown control 'ch1.rpn0'" before
    assert [b.control for b in mapping.bindings] == ["ch1.rpn0"]


def test_midi_files_export_every_id_kind():
    assert all(is_midi_control(text) for text in IDS)
    assert [m.control for m in event_messages(_rpn_event())] == [101, 100, 6, 38]


def test_profiles_store_ids_in_canonical_form(tmp_path):
    path = tmp_path / "p.toml"
    path.write_text('name = "P"\ntransport = "midi"\n[controls]\nknob = { id = "ch01.rpn1" }\n')
    assert load_profile(path).controls["knob"].id == "ch1.rpn1"
    path.write_text('name = "P"\ntransport = "midi"\n[controls]\nknob = { id = "ch1.nrpn99999" }\n')
    with pytest.raises(Exception, match=r"p.toml:4: controls.knob: id 'ch1.nrpn99999': parameter number"):
        load_profile(path)
