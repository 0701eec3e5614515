"""The `devices` and `monitor` commands."""
from __future__ import annotations

import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from fas_control.cli import main

REPO = Path(__file__).resolve().parent.parent
LINE = re.compile(r"^\s*(\d+\.\d{6})\s+(\S+)\s+(\S+)(?: \((\S+)\))?\s+(-?[\d.]+)\s+([+-]\d\.\d{4})\s+(abs|rel|button)$")


def event_lines(text: str):
    return [m.groups() for m in map(LINE.match, text.splitlines()) if m]


def test_devices_lists_every_backend_or_says_why_not(capsys):
    assert main(["devices"]) == 0
    out = capsys.readouterr().out
    for title in ("MIDI:", "HID:", "Serial:", "Simulated (always available):"):
        assert title in out
    sections = re.split(r"^(\w[\w ()]*):$", out, flags=re.M)
    body = dict(zip(sections[1::2], sections[2::2]))
    for title in ("MIDI", "HID", "Serial"):
        assert body[title].strip(), f"{title} section is empty"


def test_devices_reports_a_backend_problem(capsys, monkeypatch):
    from fas_control.devices import hid as devices_hid

    monkeypatch.setattr(devices_hid, "backend_problem", lambda: "hidraw not available (test)")
    assert main(["devices", "--backend", "hid"]) == 0
    out = capsys.readouterr().out
    assert out.splitlines() == ["HID:", "  unavailable: hidraw not available (test)"]


def test_devices_lists_hid_boxes_with_their_usages(capsys, monkeypatch):
    from fas_control.devices import hid as devices_hid
    from fas_control.sim.hid_box import FakeHidBus, HidBox

    bus = FakeHidBus()
    box = HidBox(bus, "idle")
    monkeypatch.setattr(devices_hid, "default_hid_module", lambda: bus)
    try:
        assert main(["devices", "--backend", "hid"]) == 0
    finally:
        box.close()
    out = capsys.readouterr().out
    assert "hid:16c0:27d9:SIM0001" in out and "slider 0..1023" in out


def test_monitor_on_sim_serial_prints_events_and_counters(capsys):
    assert main(["monitor", "sim:serial?protocol=cobs&script=faults&rate=100", "--seconds", "1.5"]) == 0
    out = capsys.readouterr().out
    lines = event_lines(out)
    assert len(lines) > 20
    assert {ctl for _, dev, ctl, *_ in lines} >= {f"ch{i}" for i in range(6)}
    assert all(0.0 <= float(norm) <= 1.0 for *_, norm, kind in lines)
    times = [float(t) for t, *_ in lines]
    assert times == sorted(times) and times[-1] < 1.6
    counters = out.strip().splitlines()[-1]
    assert counters.startswith("# dev: ") and "bad input:" in counters
    assert "garbage=" in counters and "dropped=" in counters


def test_monitor_with_profile_shows_friendly_names(capsys):
    assert main(["monitor", "sim:hid?script=demo", "--profile", "generic-hid-sliders", "--seconds", "0.6",
                 "--alias", "box"]) == 0
    out = capsys.readouterr().out
    lines = event_lines(out)
    assert ("box", "x", "slider1") in {(dev, ctl, name) for _, dev, ctl, name, *_ in lines}
    assert out.strip().splitlines()[-1].endswith("bad input: none")


def test_monitor_bad_spec_is_a_one_line_error(capsys):
    assert main(["monitor", "sim:toaster"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("fas-control: error:") and "toaster" in err and len(err.strip().splitlines()) == 1


def test_monitor_stops_on_sigterm_and_prints_counters():
    exe = REPO / ".venv" / "bin" / "fas-control"
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "fas_control.cli"]
    proc = subprocess.Popen(cmd + ["monitor", "sim:hid?script=demo"], cwd=REPO, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        first = proc.stdout.readline()
        assert event_lines(first) or first.startswith("#"), first
        time.sleep(0.3)
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    assert out.strip().splitlines()[-1].startswith("# dev: ") and "bad input:" in out


@pytest.mark.parametrize("seconds", ["0", "-1"])
def test_monitor_rejects_non_positive_seconds(capsys, seconds):
    assert main(["monitor", "sim:hid", "--seconds", seconds]) == 2
    assert "--seconds" in capsys.readouterr().err


def test_monitor_on_sim_midi_plays_a_named_script(capsys):
    assert main(["monitor", "sim:midi?transport=inproc&script=steps", "--seconds", "0.8"]) == 0
    lines = event_lines(capsys.readouterr().out)
    values = {(ctl, float(norm)) for _, _, ctl, _, _, norm, _ in lines}
    assert {ctl for ctl, _ in values} >= {f"ch1.cc{n}" for n in range(8)}
    assert any(abs(v - 0.25) < 0.01 for _, v in values) and any(abs(v - 0.75) < 0.01 for _, v in values)


def test_named_scripts_build_gestures_for_the_box_controls():
    from fas_control.errors import FasError
    from fas_control.sim.scripts import SCRIPTS, get_script, timeline

    assert {"demo", "sweep", "idle", "steps", "faults"} <= set(SCRIPTS)
    for name, named in SCRIPTS.items():
        script = named.build(["a", "b"], ["btn"])
        assert set(script.controls()) <= {"a", "b", "btn"} and {"a", "b"} <= set(script.controls()), name
    sweep = get_script("sweep").build(["a", "b"], [])
    ramps = sorted((g.t0, g.control, g.start, g.end) for g in sweep.gestures if type(g).__name__ == "Ramp")
    assert ramps == [(0.0, "a", 0.0, 1.0), (1.0, "a", 1.0, 0.0), (2.0, "b", 0.0, 1.0), (3.0, "b", 1.0, 0.0)]
    assert sweep.duration == 4.0
    faults = [a if isinstance(a, str) else type(a).__name__ for _, a in timeline(get_script("faults").build(["a"], []))]
    assert faults.index("unplug") < faults.index("replug") and "Garbage" in faults and "Flood" in faults
    with pytest.raises(FasError, match="unknown"):
        get_script("nope")
