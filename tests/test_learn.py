"""`fas-control learn`: detect the moved control (ignoring jitter) and write the binding, keeping the file."""
from __future__ import annotations

import time

import pytest

from fas_control.devices.base import DeviceReader
from fas_control.cli import main
from fas_control.errors import FasError
from fas_control.events import ControlEvent
from fas_control.mapping import load_mapping
from fas_control.mapping.learn import MoveDetector, learn

MAPPING = '''# my puppet board
# (comments and layout must survive learn)
name = "board"

[devices]
nano = { spec = "midi:nanoKONTROL2", profile = "korg-nanokontrol2" }   # the Korg

[[binding]]
control = "nano.fader1"     # brows
target = "AU1"
takeover = "pickup"
'''


class ScriptedReader(DeviceReader):
    """Emits a fixed list of (control, value, raw, kind) then idles until stopped."""

    def __init__(self, spec, alias, script):
        super().__init__(spec, alias)
        self.script = script
        self.opened_spec = spec

    def _run(self, stop):
        self._set_state("connected")
        for control, value, raw, kind in self.script:
            if stop.is_set():
                return
            self._deliver(ControlEvent(time.monotonic_ns(), self.alias, control, raw, value, kind))
            time.sleep(0.001)
        stop.wait()


def jitter(control, centre, n=40, amplitude=0.03):
    return [(control, centre + (amplitude if i % 2 else -amplitude), 0, "abs") for i in range(n)]


def opener(script, opened):
    def open_device(spec, alias):
        opened.append(spec)
        return ScriptedReader(spec, alias, script)
    return open_device


def test_detector_ignores_jitter_and_sees_buttons_and_encoders():
    d = MoveDetector(0.1)
    assert not any(d.feed(ControlEvent(0, "a", "c1", 0, v)) for v in (0.5, 0.56, 0.44, 0.59))
    assert d.feed(ControlEvent(0, "a", "c1", 0, 0.62))
    assert not d.feed(ControlEvent(0, "a", "b", 0, 0.0, "button"))
    assert d.feed(ControlEvent(0, "a", "b", 0, 1.0, "button"))
    assert d.feed(ControlEvent(0, "a", "e", -1, -1.0, "rel"))


def test_learn_binds_the_moved_fader_and_keeps_comments(tmp_path):
    path = tmp_path / "board.toml"
    path.write_text(MAPPING)
    script = jitter("ch1.cc0", 0.5) + [("ch1.cc3", v / 10, 0, "abs") for v in range(2, 8)]
    opened = []
    message = learn("nano", path, "AU12", timeout_s=5, open_device=opener(script, opened))
    assert message == "bound nano.fader4 -> AU12"
    assert opened == ["midi:nanoKONTROL2?profile=korg-nanokontrol2"]
    text = path.read_text()
    assert text.startswith(MAPPING)                               # comments and layout kept
    assert text[len(MAPPING):].strip() == '[[binding]]\ncontrol = "nano.fader4"\ntarget = "AU12"'
    bindings = load_mapping(path).bindings
    assert [(b.control, str(b.target)) for b in bindings] == [("ch1.cc0", "AU1"), ("ch1.cc3", "AU12")]


def test_learn_rebinds_an_already_bound_control(tmp_path):
    path = tmp_path / "board.toml"
    path.write_text(MAPPING)
    script = [("ch1.cc0", 0.1, 0, "abs"), ("ch1.cc0", 0.5, 0, "abs")]
    assert learn("nano", path, "R12", timeout_s=5, open_device=opener(script, [])) == "bound nano.fader1 -> R12"
    assert path.read_text() == MAPPING.replace('target = "AU1"', 'target = "R12"')


def test_learn_calibrates_raw_range(tmp_path):
    path = tmp_path / "pots.toml"
    script = [("pot2", 0.0, 0, "abs")] + [("pot2", r / 1023, r, "abs") for r in (30, 200, 600, 990, 500)]
    message = learn("serial:/dev/null?protocol=text", path, "jaw", timeout_s=5, calibrate_s=0.3,
                    open_device=opener(script, []))
    assert message == "bound serial.pot2 -> jaw (raw 0..990)"
    (binding,) = load_mapping(path).bindings
    assert binding.raw == (0.0, 990.0) and load_mapping(path).devices["serial"].spec == "serial:/dev/null?protocol=text"


def test_learn_times_out_on_jitter_alone(tmp_path):
    path = tmp_path / "board.toml"
    path.write_text(MAPPING)
    with pytest.raises(FasError, match="no control moved"):
        learn("nano", path, "AU12", timeout_s=0.5, open_device=opener(jitter("ch1.cc0", 0.5), []))
    assert path.read_text() == MAPPING


def test_learn_rejects_a_bad_target_before_opening(tmp_path):
    opened = []
    with pytest.raises(FasError, match="unknown target"):
        learn("nano", tmp_path / "x.toml", "AU12x", open_device=opener([], opened))
    assert opened == []


def test_learn_cli_with_a_simulated_serial_box(tmp_path, capsys):
    pytest.importorskip("fas_control.sim.specs")
    path = tmp_path / "sim.toml"
    rc = main(["learn", "--device", "sim:serial?protocol=text&script=sweep&profile=arduino-six-pots",
               "--mapping", str(path), "--target", "AU26", "--alias", "box", "--timeout", "10"])
    out = capsys.readouterr().out
    assert rc == 0, out
    assert out.splitlines()[-1] == "bound box.pot1 -> AU26"        # the sweep moves A0 (pot0) first
    (binding,) = load_mapping(path).bindings
    assert (binding.device, binding.control, str(binding.target)) == ("box", "pot0", "AU26")


def test_learn_refuses_an_alias_that_names_another_device(tmp_path):
    path = tmp_path / "board.toml"
    path.write_text(MAPPING)
    with pytest.raises(FasError, match="alias 'nano' already names 'midi:nanoKONTROL2'"):
        learn("midi:Other", path, "AU12", alias="nano", open_device=opener([], []))
    assert path.read_text() == MAPPING
