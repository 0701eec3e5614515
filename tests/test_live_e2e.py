"""End to end: simulated serial box over a pty and simulated MIDI box over JACK, live loop headless
with recording, then the log replays to the same face; SIGTERM mid-take leaves a complete log."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np

from fas_control.live import LiveSession
from fas_control.live.outputs import PreviewServer
from fas_control.live.setup import device_specs, open_readers
from fas_control.logs import read_take
from fas_control.logs.replay import build_pipeline, replay_frames
from fas_control.pipeline import Pipeline

REPO = Path(__file__).resolve().parent.parent
RESOLUTION = 2000  # a small default face keeps the test quick


def write_mapping(path: Path, midi_transport: str = "jack", serial_script: str = "demo",
                  midi_script: str = "demo") -> Path:
    path.write_text(f"""
name = "e2e"
face = "default"
[devices]
faders = {{ spec = "sim:midi?transport={midi_transport}&script={midi_script}", profile = "korg-nanokontrol2" }}
pots = {{ spec = "sim:serial?protocol=text&script={serial_script}", profile = "arduino-six-pots" }}
[[binding]]
control = "faders.fader1"
target = "AU12"
[[binding]]
control = "faders.fader2"
target = "AU1"
[[binding]]
control = "faders.fader3"
target = "AU26"
[[binding]]
control = "pots.pot1"
target = "AU4"
smoothing = {{ min_cutoff = 1.0, beta = 0.3, d_cutoff = 1.0 }}
[[binding]]
control = "pots.pot2"
target = "jaw"
""")
    return path


def run_session(mapping: Path, log: Path, seconds: float, **kwargs):
    pipeline = Pipeline.build("default", mapping_path=mapping, resolution=RESOLUTION)
    readers = open_readers(device_specs(pipeline.mapping, {}))
    live_frames = {}  # frame time -> vertices, as the live loop computed them
    session = LiveSession(pipeline, readers, fps=30, record_path=log, size=(96, 96),
                          header={"mapping": str(mapping), "face": "default", "resolution": RESOLUTION},
                          frame_taps=[lambda k, t, v: live_frames.__setitem__(t, v.copy())], **kwargs)
    return session, live_frames


def test_live_take_replays_to_the_same_face(tmp_path, jack_server):
    mapping = write_mapping(tmp_path / "map.toml")
    log = tmp_path / "take.jsonl"
    session, live_frames = run_session(mapping, log, 3.0)
    summary = session.run(duration_s=3.0)

    assert summary.stats["frames_rendered"] > 10
    by_alias = {d.alias: d for d in summary.devices}
    assert by_alias["faders"].events > 20 and by_alias["pots"].events > 20
    assert len(live_frames) > 10, summary.stats

    take = read_take(log)
    assert take.problems == []
    assert {e.device for e in take.events} == {"faders", "pots"}
    rest = session.pipeline.deformer.deform({}, 0.0)
    assert any(not np.array_equal(v, rest) for v in live_frames.values()), "the face never moved"

    # replay lays the live frames on the 30 fps grid: live frame k in slot k (an onset frame that
    # started early stays in its slot), grid frame j shows the newest live frame with k <= j, bit for bit
    replay, _ = build_pipeline(take)
    replayed = list(replay_frames(take, replay, 30))
    k_of = {m.t_ns: m.k for m in take.frame_marks()}
    frames_by_k = sorted((k_of[t], t) for t in live_frames)
    assert len(replayed) >= len(frames_by_k) - 2
    for j, t, vertices in replayed:
        newest = max(lt for k, lt in frames_by_k if k <= j)
        assert np.array_equal(vertices, live_frames[newest]), f"replayed frame {j} differs from the live face"
    shown = {max(lt for k, lt in frames_by_k if k <= j) for j, _, _ in replayed}
    assert len(shown) == len(frames_by_k), "live frames missing from the replay"

    again, _ = build_pipeline(take)
    twice = list(replay_frames(take, again, 30))
    assert len(twice) == len(replayed)
    assert all(np.array_equal(a[2], b[2]) and a[:2] == b[:2] for a, b in zip(twice, replayed))


def test_preview_serves_the_live_face(tmp_path):
    mapping = write_mapping(tmp_path / "map.toml", midi_transport="inproc")
    session, _ = run_session(mapping, None, 2.0)
    preview = PreviewServer(0, status=session.status)
    session.outputs.append(preview)
    import threading

    runner = threading.Thread(target=session.run, kwargs={"duration_s": 2.5})
    runner.start()
    try:
        time.sleep(1.0)
        jpeg = urllib.request.urlopen(preview.url + "frame.jpg", timeout=5).read()
        page = urllib.request.urlopen(preview.url, timeout=5).read()
        status = json.loads(urllib.request.urlopen(preview.url + "status", timeout=5).read())
    finally:
        runner.join(20)
    assert preview.address[0] == "127.0.0.1"
    assert jpeg[:2] == b"\xff\xd8" and len(jpeg) > 500
    assert b"/stream" in page
    assert status["frames_computed"] > 0 and set(status["devices"]) == {"faders", "pots"}


def test_sigterm_mid_take_leaves_a_complete_log(tmp_path):
    mapping = write_mapping(tmp_path / "map.toml", midi_transport="inproc")
    log = tmp_path / "take.jsonl"
    summary = tmp_path / "summary.json"
    cmd = [str(REPO / ".venv" / "bin" / "fas-control"), "live", "--mapping", str(mapping), "--headless",
           "--record", str(log), "--size", "64", "--fps", "30", "--resolution", str(RESOLUTION),
           "--summary", str(summary), "--quiet"]
    if not Path(cmd[0]).exists():
        cmd[:1] = [sys.executable, "-m", "fas_control.cli"]
    proc = subprocess.Popen(cmd, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:  # wait until the take is under way
            if log.exists() and log.read_bytes().count(b'"frame"') > 20:
                break
            assert proc.poll() is None, proc.stderr.read().decode()
            time.sleep(0.2)
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err.decode()
    take = read_take(log)
    assert take.problems == []
    assert take.records and take.records[-1].get("type") == "end", "the log was not closed"
    assert len(take.events) > 10 and len(take.frame_marks()) > 20
    done = json.loads(summary.read_text())
    assert done["events"] == len(take.events)


def test_live_reports_a_bad_device_in_one_line(tmp_path):
    mapping = write_mapping(tmp_path / "map.toml", midi_transport="inproc")
    env = {**os.environ}
    proc = subprocess.run([sys.executable, "-m", "fas_control.cli", "live", "--mapping", str(mapping),
                           "--device", "pots=nosuch:thing", "--headless", "--seconds", "1"],
                          capture_output=True, text=True, env=env, cwd=tmp_path, timeout=60)
    assert proc.returncode != 0
    lines = [ln for ln in proc.stderr.splitlines() if ln.startswith("fas-control: error")]
    assert len(lines) == 1 and "nosuch" in lines[0], proc.stderr
    assert "Traceback" not in proc.stderr


class ManualReader:
    """A device whose events the test emits by hand (the DeviceReader interface: start, stop, status)."""

    def __init__(self, alias="box"):
        from fas_control.devices.base import DeviceStatus

        self.alias, self.spec, self._emit = alias, "test:manual", None
        self._status = DeviceStatus(alias, self.spec, "connected")

    def start(self, emit):
        self._emit = emit

    def stop(self, timeout=2.0):
        pass

    def status(self):
        return self._status

    def move(self, value):
        from fas_control.events import ControlEvent

        event = ControlEvent(time.monotonic_ns(), self.alias, "pot0", int(value * 1023), value)
        self._emit(event)
        return event


def test_an_onset_starts_its_frame_at_once_and_a_still_face_is_not_rendered_again(tmp_path, monkeypatch):
    import threading

    import fas_control.render.renderer as renderer_module

    renders = []
    original = renderer_module.Renderer.render
    monkeypatch.setattr(renderer_module.Renderer, "render",
                        lambda self, v=None: renders.append(1) or original(self, v))
    mapping = tmp_path / "map.toml"
    mapping.write_text('[devices]\nbox = "sim:serial"\n[[binding]]\ncontrol = "box.pot0"\ntarget = "AU12"\n')
    pipeline = Pipeline.build("default", mapping_path=mapping, resolution=RESOLUTION)
    reader = ManualReader()
    frames = []
    session = LiveSession(pipeline, {"box": reader}, fps=10, size=(64, 64),  # a 100 ms frame period
                          frame_taps=[lambda k, t, v: frames.append((k, t, pipeline.state.aus.get("12", 0.0)))])
    runner = threading.Thread(target=session.run, kwargs={"duration_s": 2.0})
    runner.start()
    time.sleep(0.75)
    event = reader.move(0.8)
    runner.join(20)
    shown = next((k, t) for k, t, au in frames if au > 0.5)
    assert shown[1] - event.t_ns < 20_000_000, "the onset waited for the next frame deadline"
    assert shown[1] >= event.t_ns
    # a still face before and after the onset is rendered once each, not once per frame
    assert len(frames) >= 15 and len(renders) <= 4, (len(frames), len(renders))
    assert session.stats.frames_rendered == len(frames)
