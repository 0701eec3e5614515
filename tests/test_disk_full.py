"""A full disk (issue 15.3): a write failure is reported at once naming the file, the take keeps
running, and the exit code says it failed. The disk is a 1 MiB tmpfs (as root), else /dev/full."""
from __future__ import annotations

import logging
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from fas_control.devices.base import DeviceStatus
from fas_control.events import ControlEvent
from fas_control.live import LiveSession
from fas_control.logs import TakeWriter, make_header, read_take
from fas_control.pipeline import Pipeline

MAPPING = ('[devices]\nbox = "sim:serial?protocol=text&script=demo"\n'
           '[[binding]]\ncontrol = "box.pot0"\ntarget = "AU12"\n')


@pytest.fixture
def full_disk(tmp_path):
    """A folder on a tiny filesystem that is (nearly) full."""
    folder = tmp_path / "small"
    folder.mkdir()
    mounted = os.geteuid() == 0 and subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=1m", "tmpfs", str(folder)], capture_output=True).returncode == 0
    if not mounted:
        pytest.skip("needs root to mount a 1 MiB tmpfs")
    try:
        with open(folder / "filler", "wb") as fh:  # leave about 40 KB
            fh.write(b"\0" * (1024 * 1024 - 40 * 1024))
        yield folder
    finally:
        subprocess.run(["umount", "-l", str(folder)], capture_output=True)


class FloodReader:
    alias, spec = "box", "flood:test"

    def __init__(self, count):
        self.count, self.done = count, threading.Event()

    def start(self, emit):
        def run():
            for i in range(self.count):
                emit(ControlEvent(time.monotonic_ns(), "box", "pot0", i % 1024, (i % 1024) / 1023))
                if i % 500 == 0:
                    time.sleep(0.005)
            self.done.set()

        threading.Thread(target=run, daemon=True).start()

    def stop(self):
        pass

    def status(self):
        return DeviceStatus(self.alias, self.spec, "connected", self.count)


def test_a_full_disk_is_reported_at_once_and_the_take_goes_on(full_disk, tmp_path, caplog):
    (tmp_path / "m.toml").write_text(MAPPING)
    pipeline = Pipeline.build("default", mapping_path=tmp_path / "m.toml", resolution=1000)
    reader = FloodReader(20_000)  # about 2 MB of log: more than the disk holds
    log_path = full_disk / "take.jsonl"
    frames = []
    session = LiveSession(pipeline, {"box": reader}, fps=60, record_path=log_path, render=False,
                          frame_taps=[lambda k, t, v: frames.append(t)])
    seen_at = []

    def watch():  # when does the error appear, against when the flood ends?
        while not reader.done.is_set() or not seen_at:
            if any("No space left" in r.getMessage() for r in caplog.records):
                seen_at.append(len(frames))
                return
            time.sleep(0.01)

    with caplog.at_level(logging.ERROR):
        watcher = threading.Thread(target=watch, daemon=True)
        watcher.start()
        summary = session.run(duration_s=1.5)
        watcher.join(5)
    errors = [r.getMessage() for r in caplog.records if "No space left" in r.getMessage()]
    assert errors and str(log_path) in errors[0]
    assert seen_at and seen_at[0] < len(frames)  # reported during the take, not at its end
    assert summary.seconds >= 1.4 and len(frames) >= 60  # the take went on
    assert summary.stats["write_errors"] and str(log_path) in summary.stats["write_errors"][0]
    take = read_take(log_path)  # what reached the disk still reads
    assert take.events


def test_live_on_a_full_disk_exits_non_zero_naming_each_file(full_disk, tmp_path):
    (tmp_path / "m.toml").write_text(MAPPING)
    cmd = [sys.executable, "-m", "fas_control.cli", "live", "--mapping", str(tmp_path / "m.toml"), "--headless",
           "--resolution", "1000", "--size", "64", "--seconds", "2", "--quiet",
           "--record", str(full_disk / "take.jsonl"), "--video", str(full_disk / "take.mp4"),
           "--summary", str(full_disk / "summary.json")]
    (full_disk / "more").write_bytes(b"\0" * (36 * 1024))  # now it is full
    result = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert result.returncode == 1, result.stderr
    assert "Traceback" not in result.stderr
    for name in ("take.jsonl", "take.mp4", "summary.json"):
        assert str(full_disk / name) in result.stderr, (name, result.stderr)


def test_replay_to_a_full_disk_fails_naming_the_file(full_disk, tmp_path):
    mapping = tmp_path / "m.toml"
    mapping.write_text(MAPPING)
    start = time.monotonic_ns()
    with TakeWriter(tmp_path / "t.jsonl", make_header(start_ns=start, mapping_path=str(mapping),
                                                      resolution=1000, fps=30.0)) as writer:
        for i in range(60):
            writer.write(ControlEvent(start + i * 33_000_000, "box", "pot0", i, i / 60))
    (full_disk / "more").write_bytes(b"\0" * (36 * 1024))
    out = full_disk / "replay.mp4"
    result = subprocess.run([sys.executable, "-m", "fas_control.cli", "replay", str(tmp_path / "t.jsonl"),
                             "--out", str(out), "--size", "256", "--quiet"], capture_output=True, text=True,
                            timeout=120)
    assert result.returncode != 0 and str(out) in result.stderr and "Traceback" not in result.stderr


def test_only_the_last_missing_folder_is_created(tmp_path):
    from fas_control.errors import FasError

    with pytest.raises(FasError, match="does not exist .only the last folder"):
        TakeWriter(tmp_path / "a" / "b" / "t.jsonl", make_header(start_ns=0))
    assert not (tmp_path / "a").exists()
    TakeWriter(tmp_path / "a" / "t.jsonl", make_header(start_ns=0)).close()
    assert Path(tmp_path / "a" / "t.jsonl").exists()
