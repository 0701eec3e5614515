"""First-time use: a take is never overwritten, a missing device says why (once, and again when it
changes), learn and live agree on what a mapping may bind."""
from __future__ import annotations

import pytest

from fas_control.devices import open_device
from fas_control.devices.base import DeviceReader, StatusReporter
from fas_control.cli import main
from fas_control.errors import FasError
from fas_control.mapping.learn import learn
from fas_control.paths import unused_path


def small_mapping(path):
    path.write_text('face = "default"\n[devices]\nbox = { spec = "sim:midi?transport=inproc&script=demo" }\n'
                    '[[binding]]\ncontrol = "box.ch1.cc0"\ntarget = "AU12"\n')
    return path


def test_record_never_overwrites_a_take(tmp_path, capsys):
    mapping = small_mapping(tmp_path / "m.toml")
    log = tmp_path / "take.jsonl"
    log.write_text("an earlier take\n")
    argv = ["live", "--mapping", str(mapping), "--headless", "--record", str(log), "--seconds", "0.5",
            "--size", "32", "--resolution", "1000", "--quiet"]
    assert main(argv) == 0
    assert log.read_text() == "an earlier take\n"
    assert (tmp_path / "take-2.jsonl").stat().st_size > 0
    assert f"{log} exists; recording to {tmp_path / 'take-2.jsonl'} instead" in capsys.readouterr().err


def test_unused_path_numbers_past_plain_and_compressed_takes(tmp_path):
    assert unused_path(tmp_path / "t.jsonl") == (tmp_path / "t.jsonl", None)
    (tmp_path / "t.jsonl").write_text("")
    (tmp_path / "t-2.jsonl.gz").write_text("")
    path, note = unused_path(tmp_path / "t.jsonl")
    assert path == tmp_path / "t-3.jsonl" and "recording to" in note


def test_a_take_created_after_the_check_is_not_overwritten(tmp_path):
    """The check and the open are one step: a file that appears in between keeps its bytes."""
    from fas_control.logs import TakeWriter

    taken = tmp_path / "take.jsonl"
    taken.write_text("another session's take\n")  # created after `unused_path` said the name was free
    writer = TakeWriter(taken, {"mapping": {}}, exclusive=True)
    writer.close()
    assert taken.read_text() == "another session's take\n"
    assert writer.path == tmp_path / "take-2.jsonl" and writer.path.stat().st_size > 0


class Flaky(DeviceReader):
    def _run(self, stop):
        stop.wait()


def test_status_reporter_says_each_reason_once_and_again_when_it_changes():
    said = []
    reader = Flaky("midi:nano", "nano")
    reporter = StatusReporter(said.append)
    reader._set_state("retrying", "no ALSA MIDI port matching 'nano' (ports: none)")
    reporter.check([reader])
    reader._count("garbage")  # counters are not news
    reporter.check([reader])
    assert said == ["nano: retrying: no ALSA MIDI port matching 'nano' (ports: none)"]
    reader._set_state("connected", "nanoKONTROL2 MIDI 1")
    reporter.check([reader])
    assert said[-1] == "nano: connected: nanoKONTROL2 MIDI 1" and len(said) == 2


def test_a_missing_midi_port_names_the_ports_there_are():
    from fas_control.devices.midi import InprocOutput

    with InprocOutput("some-other-box"):
        reader = open_device("midi:nanoKONTROL2?api=inproc", "nano")
        reader.start(lambda e: None)
        try:
            import time
            deadline = time.monotonic() + 2
            while reader.status().state != "retrying" and time.monotonic() < deadline:
                time.sleep(0.01)
            detail = reader.status().detail
        finally:
            reader.stop()
    assert "no in-process MIDI port matching 'nanoKONTROL2'" in detail and "some-other-box" in detail


def test_learn_says_why_the_device_is_missing_instead_of_blaming_the_user(tmp_path):
    said = []
    with pytest.raises(FasError) as info:
        learn("midi:nanoKONTROL2?api=inproc", tmp_path / "m.toml", "AU12", timeout_s=0.5, say=said.append)
    assert "no control moved" not in str(info.value)
    assert "no in-process MIDI port matching 'nanoKONTROL2'" in str(info.value)
    assert said and said[0].startswith("midi: retrying: no in-process MIDI port")  # not "closed" first


def test_learn_refuses_an_au_the_library_lacks_before_waiting(tmp_path):
    with pytest.raises(FasError, match="learn: --target AU44: .*AU 44"):
        learn("sim:midi?transport=inproc&script=sweep", small_mapping(tmp_path / "m.toml"), "AU44", timeout_s=5)


def test_learn_can_rehearse_an_alias_with_a_simulated_box(tmp_path):
    mapping = tmp_path / "nano.toml"
    mapping.write_text('[devices]\nnano = { spec = "midi:nanoKONTROL2", profile = "korg-nanokontrol2" }\n')
    message = learn("sim:midi?transport=inproc&script=sweep", mapping, "AU12", alias="nano", timeout_s=10)
    assert message.startswith("bound nano.") and "-> AU12" in message
    text = mapping.read_text()
    assert 'spec = "midi:nanoKONTROL2"' in text and "sim:" not in text  # the real box stays the alias's spec
    with pytest.raises(FasError, match="already names"):
        learn("midi:Other", mapping, "AU12", alias="nano", timeout_s=1)


class FakeTerminal:
    def __init__(self):
        self.text = ""

    def write(self, s):
        self.text += s

    def flush(self):
        pass

    def isatty(self):
        return True


def test_log_lines_never_glue_onto_the_status_line():
    import logging

    from fas_control.live.console import LiveConsole

    term = FakeTerminal()
    console = LiveConsole(term).attach()
    try:
        console.status("30.0 fps | nano: connected 12 ev")
        logging.getLogger("fas_control.devices").warning("nano: 3 bad MIDI input (garbage)")
        console.status("30.0 fps | nano: connected 13 ev", final=True)
    finally:
        console.detach()
    lines = term.text.split("\n")
    assert lines[0] == "\r\033[K30.0 fps | nano: connected 12 ev\r\033[Kwarning: nano: 3 bad MIDI input (garbage)"
    assert lines[0].rsplit("\r\033[K", 1)[1] == "warning: nano: 3 bad MIDI input (garbage)"  # a whole line
    assert lines[1] == "\r\033[K30.0 fps | nano: connected 13 ev"


def test_layer_emotion_and_record_au_changes_are_said():
    import logging

    from fas_control.live.console import LiveConsole
    from fas_control.state import FaceState

    class Engine:
        layers, _state = [], FaceState()

    term = FakeTerminal()
    console = LiveConsole(term).attach()
    engine = Engine()
    try:
        console.watch([], engine)
        engine.layers = ["shift"]
        engine._state.emotions["happiness"] = 0.8
        console.watch([], engine)
        console.watch([], engine)  # nothing new: nothing said
        engine.layers = []
        engine._state.emotions["happiness"] = 0.0
        console.watch([], engine)
        logging.getLogger("fas_control.live").info("stored the current face as AU 50 in lib.toml")
    finally:
        console.detach()
    assert term.text.splitlines() == ["layer shift on", "emotion happiness on (0.8)", "layer shift off",
                                      "emotion happiness off", "stored the current face as AU 50 in lib.toml"]


def test_the_sweep_script_sends_one_value_per_control_per_tick():
    from fas_control.sim.midi_box import MidiBox
    from fas_control.sim.scripts import get_script

    axes = [f"ch1.cc{n}" for n in range(3)]
    script = get_script("sweep").build(axes, [])
    with MidiBox("inproc") as box:
        timeline = [(round(t, 9), action[0]) for t, _, action in box._timeline(script, 50.0) if isinstance(action, tuple)]
    assert len(timeline) == len(set(timeline))  # Hold and Ramp used to share every tick
    values = [v for _, c, v in script.samples(50.0) if c == "ch1.cc1"]
    up = values[:values.index(1.0) + 1]
    assert up == sorted(up) and up[-1] == 1.0 and values[-1] == 0.0  # 0 .. 1 .. 0, no flicker to 0


def test_later_gestures_win_a_shared_tick():
    from fas_control.sim.gestures import Hold, Ramp, Script

    t, c, v = Script([Hold("x", 0.0, 0.0, 1.0), Ramp("x", 0.0, 1.0, 0.0, 1.0)]).sample_arrays(10.0)
    assert len(t) == 11 and list(v) == sorted(v) and v[-1] == 1.0


def test_deform_render_needs_no_out(tmp_path, capsys):
    png = tmp_path / "smile.png"
    assert main(["deform", "--face", "default", "--resolution", "1000", "--set", "jaw=2", "--render", str(png)]) == 0
    assert png.stat().st_size > 0 and not list(tmp_path.glob("*.npz"))
    assert main(["deform", "--face", "default", "--set", "jaw=2"]) == 2
    assert "--out FILE (mesh), --render FILE.png, or both" in capsys.readouterr().err


@pytest.mark.parametrize("argv", [
    ["deform", "--face", "default", "--render", "x.png"], ["expression", "6+12", "--render", "x.png"],
    ["au", "sheet", "--out", "x.png"], ["live", "--mapping", "m.toml"], ["demo"], ["replay", "t.jsonl"]])
def test_every_rendering_command_takes_gl(argv):
    from fas_control.cli import build_parser

    assert build_parser().parse_args([*argv, "--gl", "osmesa"]).gl == "osmesa"


def test_help_opens_with_a_sentence_for_users(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    text = " ".join(capsys.readouterr().out.split())
    description = text.split("positional arguments")[0]
    assert "Puppeteer a face with faders" in description and "fas-control demo" in description
    assert "fas_control.commands" not in description and "subcommand is a module" not in description


def test_gl_option_picks_the_platform_the_render_uses(tmp_path):
    import subprocess
    import sys

    code = ("from fas_control.cli import main; from fas_control.render.gl import chosen_platform; "
            f"rc = main(['deform', '--face', 'default', '--resolution', '1000', '--render', {str(tmp_path / 'a.png')!r}, "
            "'--gl', 'osmesa']); print(rc, chosen_platform())")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                          env={k: v for k, v in __import__("os").environ.items() if k not in ("FAS_CONTROL_GL", "PYOPENGL_PLATFORM")})
    assert proc.stdout.split() == ["0", "osmesa"], proc.stderr[-1500:]


def test_live_record_au_writes_the_users_copy_not_the_install_tree(tmp_path, monkeypatch):
    import shutil

    from fas_control import paths
    from fas_control.live import LiveSession
    from fas_control.mapping.engine import Action
    from fas_control.pipeline import Pipeline

    shipped = tmp_path / "site" / "configs"
    shutil.copytree(paths.shipped_configs(), shipped)
    monkeypatch.setattr(paths, "shipped_configs", lambda: shipped)
    monkeypatch.setattr(paths, "in_install_tree", lambda path: True)  # as in a wheel's site-packages
    monkeypatch.setenv("FAS_CONTROL_CONFIGS", str(tmp_path / "user"))
    pipeline = Pipeline.build("default", mapping_path=small_mapping(tmp_path / "m.toml"), resolution=1000,
                              library_path=shipped / "au" / "default.toml")
    before = (shipped / "au" / "default.toml").read_text()
    LiveSession(pipeline, {}, render=False)._perform(Action("record_au", {"slot": 50}))
    assert (shipped / "au" / "default.toml").read_text() == before
    assert "[au.50]" in (tmp_path / "user" / "au" / "default.toml").read_text().replace('"', "")
    assert pipeline.library_path == tmp_path / "user" / "au" / "default.toml"


def test_learn_asks_for_a_move_only_when_target_and_device_are_fine(tmp_path, capsys):
    mapping = small_mapping(tmp_path / "m.toml")
    assert main(["learn", "--device", "sim:midi?transport=inproc&script=sweep", "--mapping", str(mapping),
                 "--target", "AU44", "--timeout", "2"]) == 2
    out, err = capsys.readouterr()
    assert "move the control" not in out and "--target AU44" in err
    assert main(["learn", "--device", "sim:midi?transport=inproc&script=sweep", "--mapping", str(mapping),
                 "--target", "AU6", "--timeout", "10"]) == 0
    out, err = capsys.readouterr()
    assert out.startswith("move the control for AU6") and "bound " in out and "closed" not in err
