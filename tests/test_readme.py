"""Every `fas-control` command the README shows runs, in order, with simulated boxes in place of the
hardware (the spec substitutions below) and a copy of configs/ so nothing shipped is changed."""
from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
SHARED = REPO.parent / "shared"

# hardware spec in the README -> the simulated box that stands in for it
SUBSTITUTIONS = [
    ("midi:nanoKONTROL2?profile=korg-nanokontrol2", "sim:midi?transport=inproc&script=sweep&profile=korg-nanokontrol2"),
    ("nano=midi:nanoKONTROL2", "nano=sim:midi?transport=inproc&script=sweep"),
    ("pots=serial:/dev/ttyACM0?baud=115200&protocol=text", "pots=sim:serial?protocol=text&script=demo"),
    ("sliders=hid:16c0:27d9", "sliders=sim:hid?script=demo"),
]
# extra options that make a command finish on its own in a test
FINISH = {
    "live": ["--seconds", "2", "--quiet", "--resolution", "2000", "--size", "128"],
    "monitor": ["--seconds", "1"],
    "learn": ["--timeout", "20"],
}


def readme_commands() -> list[str]:
    text = (REPO / "README.md").read_text()
    blocks = re.findall(r"```sh\n(.*?)```", text, flags=re.S)
    return [line.strip() for block in blocks for line in block.splitlines() if line.strip().startswith("fas-control ")]


def prepare(command: str, tmp: Path) -> list[str]:
    for real, sim in SUBSTITUTIONS:
        command = command.replace(real, sim)
    argv = shlex.split(command)
    sub = argv[1]
    if sub == "live":
        argv = [a if a != "8080" else "0" for a in argv]
    if "openface.csv" in argv:
        argv[argv.index("openface.csv")] = str(SHARED / "fixtures" / "openface-demo.csv")
        argv += ["--size", "96", "--to", "2"]
    return [sys.executable, "-m", "fas_control.cli", *argv[1:], *FINISH.get(sub, [])]


def test_readme_shows_the_commands():
    commands = readme_commands()
    shown = {c.split()[1] for c in commands}
    assert {"live", "replay", "export", "deform", "expression", "au", "devices", "monitor", "check", "learn"} <= shown
    make_lines = (REPO / "README.md").read_text()
    assert "make demo" in make_lines and "make test" in make_lines
    assert "make test" in (REPO / ".ci" / "run").read_text()


def test_every_readme_command_runs(tmp_path):
    if not (SHARED / "fixtures" / "openface-demo.csv").exists():
        pytest.skip("shared fixtures missing")  # the other commands are still covered by their own tests
    shutil.copytree(REPO / "configs", tmp_path / "configs")
    nano = tmp_path / "configs" / "mappings" / "nanokontrol2.toml"  # `learn --device nano` uses this alias
    nano.write_text(nano.read_text().replace('spec = "midi:nanoKONTROL2"',
                                             'spec = "sim:midi?transport=inproc&script=sweep"'))
    env = {**os.environ, "FAS_CONTROL_CONFIGS": str(tmp_path / "configs"), "PYTHONPATH": str(REPO)}
    from fas_control.sim.maestro_box import MaestroBox

    maestro = MaestroBox()  # the README's Maestro at /dev/ttyACM0
    for command in readme_commands():
        argv = prepare(command, tmp_path)
        keys = None
        if "--actuators" in argv:
            argv += ["--actuator-output", f"head=maestro:{maestro.path}"]
            keys = "+" * 5 + " " * 10 + "q" if "jog" in argv else ""  # a few steps, then quit
        proc = subprocess.run(argv, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=240, input=keys)
        assert proc.returncode == 0, f"{command}\n{proc.stderr[-2000:]}"
        assert "Traceback" not in proc.stderr, command
    maestro.close()
    assert any(c.channel == 0 for c in maestro.targets()), "the README's actuator commands moved no servo"
    for produced in ("take.jsonl", "take.mp4", "frames", "smile.png", "smile.npz", "happy.png", "sheet.png",
                     "take-aus.csv", "take.mid", "pots.jsonl", "face.mp4", "take-smile.jsonl", "take-thin.jsonl",
                     "layered.mp4"):
        assert (tmp_path / produced).exists(), produced
    library = (tmp_path / "configs" / "au" / "default.toml").read_text()
    assert library != (REPO / "configs" / "au" / "default.toml").read_text(), "au set changed nothing"
