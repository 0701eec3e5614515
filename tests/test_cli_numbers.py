"""Command-line numbers (issue 15.8): a bad --fps, --size, --width or --preview is one line, exit 2,
no traceback, no hang; continuous input never runs the live loop above the asked frame rate."""
from __future__ import annotations

import subprocess
import sys

import pytest

from fas_control.live import LiveSession
from fas_control.pipeline import Pipeline
from tests.steady_reader import SteadyReader  # a box sending every 25 ms (40 Hz): input in most frames, gaps in some


@pytest.mark.parametrize("args, message", [
    (["expression", "6+12", "--width", "0", "--render", "x.png"], "argument --width: 0: a size in pixels must be"),
    (["expression", "6+12", "--height", "-1"], "argument --height: -1: a size in pixels"),
    (["live", "--mapping", "m.toml", "--fps", "0"], "argument --fps: 0: a frame rate must be above 0"),
    (["live", "--mapping", "m.toml", "--fps", "-1"], "argument --fps: -1: a frame rate must be above 0"),
    (["demo", "--fps", "0"], "argument --fps: 0: a frame rate"),
    (["live", "--mapping", "m.toml", "--preview", "99999"], "argument --preview: 99999: a TCP port"),
    (["replay", "take.jsonl", "--fps", "-30"], "argument --fps: -30: a frame rate"),
    (["export", "take.jsonl", "--fps", "-1", "--openface", "a.csv"], "argument --fps: -1: a frame rate"),
    (["replay", "take.jsonl", "--size", "0"], "argument --size: 0: a size in pixels"),
    (["replay", "take.jsonl", "--fps", "inf"], "argument --fps: 'inf' is not a finite number"),
])
def test_a_bad_number_is_one_line(tmp_path, args, message):
    result = subprocess.run([sys.executable, "-m", "fas_control.cli", *args], capture_output=True, text=True,
                            timeout=60, cwd=tmp_path)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert "error: argument" in result.stderr.splitlines()[-1]
    assert message in result.stderr


def test_early_starts_never_raise_the_frame_rate(tmp_path):
    (tmp_path / "m.toml").write_text('[devices]\nbox = "sim:serial?protocol=text&script=idle"\n'
                                     '[[binding]]\ncontrol = "box.pot0"\ntarget = "AU12"\n')
    pipeline = Pipeline.build("default", mapping_path=tmp_path / "m.toml", resolution=1000)
    times = []
    session = LiveSession(pipeline, {"box": SteadyReader()}, fps=60, render=False,
                          frame_taps=[lambda k, t, v: times.append(t)])
    session.run(duration_s=2.0)
    span_s = (times[-1] - times[0]) / 1e9
    assert len(times) - 1 <= 60 * span_s + 1, (len(times), span_s)
