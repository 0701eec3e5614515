"""`fas-control actuator jog / sweep` against the Maestro twin; jog writes the limits back keeping comments."""
from __future__ import annotations

import shutil
import subprocess
import sys
import time

from fas_control.outputs.actuator_config import load_actuators
from fas_control.paths import config_path
from fas_control.sim.maestro_box import MaestroBox

HEAD = config_path("actuators", "maestro-head.toml")


def run(args, stdin=""):
    return subprocess.run([sys.executable, "-m", "fas_control.cli", "actuator", *args], input=stdin,
                          capture_output=True, text=True, timeout=120)


def test_jog_moves_one_servo_and_writes_its_limits_back_keeping_comments(tmp_path):
    path = tmp_path / "head.toml"
    shutil.copy(HEAD, path)
    with MaestroBox() as twin:
        # from the jaw's default 1100: down 20 steps of 10 (past its old min: jog may, inside 400..2600),
        # mark min; up 100 steps, mark max; back down 50, mark default; write; quit
        keys = "[[" + " " * 50 + "l" + "]" * 10 + " " * 80 + "h" + "[" * 5 + " " * 60 + "d" + "w" + "q"
        proc = run(["jog", "jaw", "--actuators", str(path), "--actuator-output", f"head=maestro:{twin.path}"], keys)
        assert proc.returncode == 0, proc.stderr
        time.sleep(0.2)
        jaw = [c.value / 4 for c in twin.targets() if c.channel == 0]
    jaw_file = next(a for a in load_actuators(path).actuators if a.name == "jaw")
    assert (jaw_file.lo, jaw_file.hi, jaw_file.default) == (900, 1900, 1400)
    text = path.read_text()
    assert "# A small animatronic head" in text and "# the model's jaw runs 0..4" in text
    assert (tmp_path / "head.toml.bak").read_text() == HEAD.read_text()
    assert min(jaw) == 900 and max(jaw) == 1900 and jaw[-1] == 1400  # eased back to the new default
    assert max(abs(b - a) for a, b in zip(jaw, jaw[1:])) <= 1500 * 0.1 + 0.25  # its speed limit
    assert {c.channel for c in twin.targets()} == {0}  # no other servo moved


def test_sweep_stays_inside_the_limits_and_ends_at_the_default():
    with MaestroBox() as twin:
        proc = run(["sweep", "brow_left", "--actuators", str(HEAD), "--actuator-output", f"head=maestro:{twin.path}",
                    "--period", "1.5"])
        assert proc.returncode == 0, proc.stderr
        time.sleep(0.2)
        values = [c.value / 4 for c in twin.targets() if c.channel == 3]
    assert 1300 <= min(values) <= 1305 and 1695 <= max(values) <= 1700 and values[-1] == 1450
    assert max(abs(b - a) for a, b in zip(values, values[1:])) <= 800 * 0.02 * 1.5 + 0.25


def test_unknown_actuator_is_one_line():
    proc = run(["sweep", "tail", "--actuators", str(HEAD)])
    assert proc.returncode != 0 and "no actuator 'tail'" in proc.stderr and "Traceback" not in proc.stderr
