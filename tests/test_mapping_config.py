"""Mapping files: every error names file, line and field; shipped mappings load against the default face."""
from __future__ import annotations

from pathlib import Path

import pytest

from fas_control.errors import ConfigErrors
from fas_control.mapping import load_mapping, parse_mapping, parse_target, Target

REPO = Path(__file__).resolve().parent.parent
AUS = {1, 2, 4, 6, 7, 9, 10, 12, 15, 23, 24, 25, 26, 27, 43, 45, 46}
EMOTIONS = {"happiness", "sadness", "surprise", "fear", "anger", "disgust", "contempt"}
MUSCLES = {f"{m}_{s}" for m in ("zygomatic_major", "angular_depressor", "frontalis_inner", "frontalis_major",
                                "frontalis_outer", "labii_nasi", "inner_labii_nasi", "corrugator",
                                "secondary_frontalis", "frontalis_sheet", "orbicularis_oculi")
           for s in ("left", "right")} | {"orbicularis_oris"}

HEAD = '''[devices]
box = { spec = "sim:midi" }
nano = { spec = "midi:nanoKONTROL2", profile = "korg-nanokontrol2" }
'''


def problems(body: str, **sets) -> list[tuple[int, str]]:
    """(line, message) of every problem in HEAD + body."""
    with pytest.raises(ConfigErrors) as info:
        parse_mapping(HEAD + body, "m.toml", **sets)
    for e in info.value.errors:
        assert str(e).startswith(f"m.toml:{e.line}: "), str(e)
    return [(e.line, str(e)) for e in info.value.errors]


def test_a_good_file_loads():
    m = parse_mapping(HEAD + '''
[[binding]]
control = "nano.fader1"
target = "AU12"
[[binding]]
control = "box.ch1.cc7"
target = "L12"
curve = [[0, 0], [0.5, 0.3], [1, 1]]
smoothing = { min_cutoff = 1.0, beta = 0.007, d_cutoff = 1.0 }
takeover = "pickup"
''', "m.toml", aus=AUS)
    fader, pot = m.bindings
    assert (fader.device, fader.control, fader.target) == ("nano", "ch1.cc0", Target("au", "12"))
    assert pot.target == Target("au", "L12") and pot.smoothing.beta == 0.007 and pot.takeover == "pickup"
    assert m.devices["nano"].open_spec == "midi:nanoKONTROL2?profile=korg-nanokontrol2"


@pytest.mark.parametrize("text, target", [
    ("AU12", Target("au", "12")), ("L12", Target("au", "L12")), ("r6", Target("au", "R6")),
    ("muscle:corrugator_left", Target("muscle", "corrugator_left")), ("jaw", Target("jaw", "jaw")),
    ("emotion:fear", Target("emotion", "fear")), ("action:reset", Target("action", "reset"))])
def test_targets(text, target):
    assert parse_target(text) == target


@pytest.mark.parametrize("body, line, needle", [
    ('[[binding]]\ncontrol = "knobs.k1"\ntarget = "AU12"\n', 5, "control: unknown device alias 'knobs'"),
    ('[[binding]]\ncontrol = "box.k1"\ntarget = "AU13"\n', 6, "target: unknown AU 13"),
    ('[[binding]]\ncontrol = "box.k1"\ntarget = "muscle:zygomatic_major_lft"\n', 6,
     "unknown muscle 'zygomatic_major_lft' (did you mean 'zygomatic_major_left'?)"),
    ('[[binding]]\ncontrol = "box.k1"\ntarget = "emotion:glee"\n', 6, "unknown emotion 'glee'"),
    ('[[binding]]\ncontrol = "box.k1"\ntarget = "smile"\n', 6, "unknown target 'smile'"),
    ('[[binding]]\ncontrol = "box.k1"\ntarget = "AU12"\noutput = [0.8, 0.2]\n', 7, "output: ranges inverted"),
    ('[[binding]]\ncontrol = "box.k1"\ntarget = "AU12"\ninput = [0.9, 0.1]\n', 7, "input: ranges inverted"),
    ('[[binding]]\ncontrol = "box.k1"\ntarget = "AU12"\nraw = [900, 100]\n', 7, "raw: ranges inverted"),
    ('[[binding]]\ncontrol = "box.k1"\ntarget = "jaw"\noutput = [0, 5]\n', 7, "within the target's range 0..4"),
    ('[[binding]]\ncontrol = "box.k1"\ntarget = "AU12"\ncurv = "gamma"\n', 7,
     "curv: unknown key (did you mean 'curve'?)"),
    ('[[binding]]\ncontrol = "box.k1"\ntarget = "AU12"\nsmoothing = { min_cutof = 1.0 }\n', 7,
     "smoothing.min_cutof: unknown key"),
    ('[[binding]]\ncontrol = "box.k1"\ntarget = "AU12"\ntakeover = "grab"\n', 7, "takeover: unknown value 'grab'"),
    ('[[binding]]\ncontrol = "box.k1"\ntarget = "AU12"\ncurve = [[0, 0], [0, 1]]\n', 7, "increase strictly"),
    ('[[binding]]\ncontrol = "nano.fadr1"\ntarget = "AU12"\n', 5, "did you mean 'fader1'?"),
    ('[[binding]]\ncontrol = "box.b1"\ntarget = "action:record_au"\n', 6, "needs slot = AU number"),
    ('[[binding]]\ncontrol = "box.b1"\ntarget = "action:layer"\nlayer = "shfit"\n', 7, "layer 'shfit' has no bindings"),
    ('[[binding]]\ncontrol = "box.b1"\ntarget = "action:explode"\n', 6, "unknown action 'explode'"),
    ('[[binding]]\ncontrol = "box.b1"\ntarget = "action:reset"\ncurve = "gamma"\n', 7,
     "curve: not used by action targets (action:reset)"),
    ('[[binding]]\ncontrol = "box.b1"\ntarget = "AU12"\nslot = 3\n', 7, "slot: only used by action:"),
])
def test_each_error_names_line_and_field(body, line, needle):
    found = problems(body, aus=AUS, muscles=MUSCLES, emotions=EMOTIONS)
    assert any(n == line and needle in text for n, text in found), found


def test_unknown_top_level_key():
    with pytest.raises(ConfigErrors) as info:
        parse_mapping('combin = "max"\n' + HEAD, "t.toml")
    assert str(info.value) == "t.toml:1: combin: unknown key (did you mean 'combine'?)"


def test_unknown_device_key_and_bad_spec():
    with pytest.raises(ConfigErrors) as info:
        parse_mapping('[devices]\nbox = { spec = "sim:midi", profle = "x" }\npad = { spec = "nocolon" }\n', "d.toml")
    text = str(info.value)
    assert "d.toml:2: devices.box.profle: unknown key" in text
    assert "d.toml:3: devices.pad.spec: must be a device spec" in text
    with pytest.raises(ConfigErrors) as info:
        parse_mapping('[devices]\na = { spec = "mdi:nano" }\n'
                      'b = { spec = "serial:/dev/ttyACM0", profile = "korg-nanokontrol2" }\n', "e.toml")
    assert str(info.value).splitlines() == [
        "e.toml:2: devices.a.spec: unknown scheme 'mdi' (one of audio, hid, midi, midifile, openface, osc, serial, sim, take, web)",
        "e.toml:3: devices.b.profile: profile 'korg-nanokontrol2' is for a midi device, the spec opens a serial one"]


def test_control_bound_twice_by_name_and_by_id():
    found = problems('''
[[binding]]
control = "nano.fader1"
target = "AU12"

[[binding]]
control = "nano.ch1.cc0"
target = "AU6"
[[binding]]
control = "nano.fader1"
in_layer = "other"
target = "AU6"
''')
    assert found == [(10, "m.toml:10: binding 'nano.ch1.cc0': control: control bound twice "
                          "(nano.ch1.cc0 is already bound at line 5)"),
                     (14, "m.toml:14: binding 'nano.fader1': in_layer: no binding turns layer 'other' on "
                          "(action:layer with layer = 'other')")]


def test_control_bound_twice_is_reported_even_when_the_binding_has_other_problems():
    found = problems('''
[[binding]]
control = "nano.fader1"
target = "AU12"
[[binding]]
control = "nano.ch1.cc0"
target = "AU6"
curv = "gamma"
''')
    assert [(n, text.split(": ", 2)[-1]) for n, text in found] == [
        (9, "control: control bound twice (nano.ch1.cc0 is already bound at line 5)"),
        (11, "curv: unknown key (did you mean 'curve'?)")]


def test_all_problems_are_collected_in_line_order():
    found = problems('''
[[binding]]
control = "nope.k1"
target = "AU12"
[[binding]]
control = "box.k1"
target = "AU99"
curve = "wobbly"
[[binding]]
control = "box.k2"
target = "jaw"
deadband = 0.7
''', aus=AUS)
    assert [n for n, _ in found] == [6, 10, 11, 15]


def test_toml_syntax_error_has_a_line(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text('[devices]\nbox = { spec = "sim:midi" }\n[[binding]]\ncontrol = "box.k1\n')
    with pytest.raises(ConfigErrors) as info:
        load_mapping(path)
    assert str(info.value).startswith(f"{path}:4: not valid TOML")


@pytest.mark.parametrize("path", sorted((REPO / "configs" / "mappings").glob("*.toml")), ids=lambda p: p.name)
def test_shipped_mappings_load_against_the_default_face(path):
    mapping = load_mapping(path, muscles=MUSCLES, aus=AUS, emotions=EMOTIONS)
    assert mapping.bindings and mapping.devices


@pytest.mark.filterwarnings("ignore::UserWarning")   # presets naming AUs the default face lacks
def test_nanokontrol2_end_to_end_through_midi_and_facs():
    """Raw MIDI bytes -> decoder (with the mapping's profile) -> engine -> FACS resolution."""
    midi = pytest.importorskip("fas_control.devices.midi")
    facs = pytest.importorskip("fas_control.facs")
    from fas_control.devices.profiles import load_profile
    from fas_control.mapping import MappingEngine
    from fas_control.mapping.config import names_for_face
    from fas_control.model.rig import load_rig
    muscles, aus, emotions = names_for_face("default")
    assert muscles is not None and aus is not None, "the default rig and AU library are shipped"
    mapping = load_mapping(REPO / "configs" / "mappings" / "nanokontrol2.toml", muscles, aus, emotions)
    engine = MappingEngine(mapping)
    decoder = midi.MidiDecoder("nano", load_profile(mapping.devices["nano"].profile))
    for t, value in enumerate((10, 64, 127)):          # fader5 (CC 4) is AU12 in this mapping
        for event in decoder.feed_bytes([0xB0, 4, value], t * 1_000_000):
            engine.handle(event)
    for event in decoder.feed_bytes([0xB0, 32, 127, 0xB0, 32, 0], 5_000_000):   # Solo1: happiness on
        engine.handle(event)
    state = engine.state
    assert state.aus["12"] == pytest.approx(1.0) and state.emotions["happiness"] == 1.0
    rig = load_rig(REPO / "configs" / "rigs" / "default.toml")
    library = facs.load_library(REPO / "configs" / "au" / "default.toml")
    activations, jaw = facs.resolve(state, library, facs.load_emotions(REPO / "configs" / "emotions.toml", library),
                                    sides={m.name: m.side for m in rig.muscles})
    assert activations["zygomatic_major_left"] > 0 and activations["zygomatic_major_right"] > 0


def test_one_line_finder_serves_every_config_kind(tmp_path):
    from fas_control.devices.profiles import load_profile
    from fas_control.configfile import KeyLines, key_lines
    from fas_control.errors import ConfigError

    text = ('name = "x"  # a comment with = sign\n[devices]\nbox = { spec = "sim:midi",\n  profile = "p" }\n'
            'later = "y"\n[[binding]]\ncontrol = "box.a"\n[[binding]]\ncontrol = "box.b"\n[a."b c"]\nk = 1\n')
    lines = key_lines(text)
    assert isinstance(lines, KeyLines)
    assert lines[("name",)] == 1 and lines[("devices", "box")] == 3 and lines[("devices", "later")] == 5
    assert lines[("binding", 1, "control")] == 9 and lines[("a", "b c", "k")] == 11
    assert lines.line("binding", 1, "target") == 8 and lines.line("nothing") is None
    profile = tmp_path / "p.toml"  # the profile loader uses the same finder: the line of a nested key
    profile.write_text('name = "P"\ntransport = "midi"\n\n[controls]\nfader = { id = "ch1.cc0" }\n'
                       'knob = { id = "ch1.cc1", kind = "spin" }\n')
    with pytest.raises(ConfigError, match=r"p.toml:6: controls.knob: kind 'spin'"):
        load_profile(profile)
