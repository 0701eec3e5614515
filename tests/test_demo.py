"""The main job: `fas-control demo` writes the video, the AU sheet, the take log and a summary."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import imageio.v3 as iio
import numpy as np

from fas_control.logs import read_take

REPO = Path(__file__).resolve().parent.parent


def test_demo_writes_video_sheet_log_and_summary(tmp_path):
    out = tmp_path / "demo"
    proc = subprocess.run([sys.executable, "-m", "fas_control.cli", "demo", "--out", str(out), "--seconds", "4",
                           "--size", "96", "--resolution", "3000"],
                          capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["frames_computed"] > 30 and summary["events"] > 50
    assert {d["alias"] for d in summary["devices"]} == {"faders", "pots"}
    assert all(d["events"] > 0 for d in summary["devices"])

    take = read_take(out / "demo-take.jsonl")
    assert take.problems == [] and {e.device for e in take.events} == {"faders", "pots"}

    video = iio.imread(out / "demo.mp4", index=None)
    assert video.shape[0] == summary["video_frames"] and video.shape[1:3] == (96, 96)
    assert np.abs(video[-1].astype(int) - video[0].astype(int)).max() > 20, "the face never moved"

    sheet = iio.imread(out / "demo-sheet.png")
    assert sheet.ndim == 3 and sheet.shape[0] > 256 and sheet.std() > 10
    assert "frames computed" in proc.stdout

    plot = iio.imread(summary["servo_plot"])  # every servo of the head, commanded and simulated
    assert plot.ndim == 3 and plot.shape[0] > 600 and plot.std() > 10
    assert any(r.get("type") == "actuate" for r in take.records)
