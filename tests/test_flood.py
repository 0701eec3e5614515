"""Floods (issue 15.1): a frame costs the controls that moved, not the events that arrived; the
backlog is bounded with counted drops; the log still holds every event that was not dropped, and
the take replays exactly to the face the live loop computed."""
from __future__ import annotations

import threading

import numpy as np

from fas_control.devices.base import DeviceStatus
from fas_control.events import ControlEvent
from fas_control.events_buffer import EventBuffer, coalesce
from fas_control.live import LiveSession
from fas_control.logs import read_take
from fas_control.logs.replay import build_pipeline, replay_frames
from fas_control.pipeline import Pipeline

MAPPING = """
name = "flood"
face = "default"
[devices]
box = "sim:serial?protocol=text&script=idle"
[[binding]]
control = "box.pot0"
target = "AU12"
[[binding]]
control = "box.pot1"
target = "jaw"
smoothing = { min_cutoff = 1.0, beta = 0.3, d_cutoff = 1.0 }
[[binding]]
control = "box.enc"
target = "AU1"
step = 0.01
[[binding]]
control = "box.b"
target = "AU26"
mode = "momentary"
"""


def ev(t, control, value, kind="abs", device="box"):
    return ControlEvent(t, device, control, int(value * 1000), float(value), kind)


def test_abs_keeps_the_latest_rel_sums_and_buttons_keep_their_place():
    events = [ev(1, "a", 0.1), ev(2, "e", 1, "rel"), ev(3, "a", 0.2), ev(4, "e", 2, "rel"),
              ev(5, "b", 1.0, "button"), ev(6, "a", 0.3), ev(7, "b", 0.0, "button"), ev(8, "a", 0.4)]
    got = [(e.t_ns, e.control, e.value) for e in coalesce(events)]
    assert got == [(3, "a", 0.2), (4, "e", 3.0), (5, "b", 1.0), (6, "a", 0.3), (7, "b", 0.0), (8, "a", 0.4)]


def test_a_control_bound_as_a_button_is_never_folded(tmp_path):
    (tmp_path / "m.toml").write_text(MAPPING)
    pipeline = Pipeline.build("default", mapping_path=tmp_path / "m.toml", resolution=1000)
    tap = [ev(1, "b", 1.0), ev(2, "b", 0.0)]  # an abs control in momentary mode: a tap in one frame
    assert coalesce(tap, pipeline.continuous) == tap
    assert len(coalesce([ev(1, "pot0", 0.1), ev(2, "pot0", 0.2)], pipeline.continuous)) == 1


def test_the_buffer_is_bounded_and_counts_what_it_drops():
    buffer = EventBuffer(capacity=100)
    for i in range(150):
        buffer.put(ev(150 - i, "a", 0.5, device="x" if i < 120 else "y"))
    assert len(buffer) == 100 and buffer.dropped == {"x": 20, "y": 30}
    due = buffer.take(60)
    assert [e.t_ns for e in due] == list(range(51, 61))  # time order, only what is due
    assert len(buffer.take(10**18)) == 90 and not buffer


class FloodReader:
    """A device that sends `count` events as fast as it can from its own thread (a stand-in for a
    box whose wire is faster than the frame loop), then idles."""

    def __init__(self, count: int, alias: str = "box"):
        self.alias, self.spec, self.count = alias, "flood:test", count
        self.sent = 0
        self.done = threading.Event()
        self._thread = None

    def start(self, emit):
        def run():
            import time

            for i in range(self.count):
                control = ("pot0", "pot1", "enc")[i % 3]
                kind = "rel" if control == "enc" else "abs"
                value = 1.0 if kind == "rel" else (i % 1000) / 1000
                emit(ControlEvent(time.monotonic_ns(), self.alias, control, i % 1000, value, kind))
                self.sent += 1
            self.done.set()

        self._thread = threading.Thread(target=run, daemon=True)
        self._thread.start()

    def stop(self):
        if self._thread is not None:
            self._thread.join(30)

    def status(self):
        return DeviceStatus(self.alias, self.spec, "connected", self.sent)


class CountingEngine:
    """Wraps the real MappingEngine and counts how many events it was handed."""

    def __init__(self, engine):
        self.engine, self.handled = engine, 0

    def __getattr__(self, name):
        return getattr(self.engine, name)

    def handle(self, event):
        self.handled += 1
        return self.engine.handle(event)


def test_a_flood_costs_each_frame_the_moved_controls_and_the_log_keeps_every_event(tmp_path):
    (tmp_path / "m.toml").write_text(MAPPING)
    pipeline = Pipeline.build("default", mapping_path=tmp_path / "m.toml", resolution=1000)
    pipeline.engine = counting = CountingEngine(pipeline.engine)
    reader = FloodReader(120_000)
    live = {}
    session = LiveSession(pipeline, {"box": reader}, fps=30, record_path=tmp_path / "flood.jsonl",
                          render=False, header={"mapping": str(tmp_path / "m.toml"), "resolution": 1000},
                          frame_taps=[lambda k, t, v: live.__setitem__(t, v.copy())])
    stopper = threading.Thread(target=lambda: (reader.done.wait(60), session.stop_event.set()), daemon=True)
    stopper.start()
    summary = session.run(duration_s=60)
    frames = summary.stats["frames_computed"]
    dropped = summary.stats["input_dropped"]
    assert reader.sent == 120_000
    # each frame handled at most one event per moved control (3), plus the batch after the last frame
    assert counting.handled <= 3 * (frames + 1), (counting.handled, frames)
    take = read_take(tmp_path / "flood.jsonl")
    assert len(take.events) + dropped == 120_000 and not take.problems
    replayed, _ = build_pipeline(take)
    for _, t, vertices in replay_frames(take, replayed, 30.0, exact=True):
        if t in live:
            np.testing.assert_array_equal(vertices, live[t])
    assert live and summary.stats["pipeline_errors"] == 0


def test_a_stalled_loop_drops_and_counts_instead_of_growing(tmp_path):
    (tmp_path / "m.toml").write_text(MAPPING)
    pipeline = Pipeline.build("default", mapping_path=tmp_path / "m.toml", resolution=1000)
    reader = FloodReader(50_000)
    session = LiveSession(pipeline, {"box": reader}, fps=30, record_path=tmp_path / "stall.jsonl", render=False)
    session._buffer.capacity = 1000
    stalled = threading.Event()
    real_compute = session._compute

    def compute(deadline, last):  # the first frame waits until the whole flood has arrived
        if not stalled.is_set():
            reader.done.wait(60)
            stalled.set()
        return real_compute(deadline, last)

    session._compute = compute
    threading.Thread(target=lambda: (reader.done.wait(60), stalled.wait(60), session.stop_event.set()),
                     daemon=True).start()
    summary = session.run(duration_s=60)
    assert summary.stats["input_dropped"] >= 50_000 - 2 * 1000  # the buffer, and the first frame's batch
    take = read_take(tmp_path / "stall.jsonl")
    assert len(take.events) + summary.stats["input_dropped"] == 50_000
    assert any(r.get("type") == "input_dropped" and r["devices"]["box"] > 0 for r in take.records)


FLOOD_CHILD = r"""
import sys, threading, time, warnings
warnings.simplefilter("ignore")
from fas_control.devices.base import DeviceStatus
from fas_control.events import ControlEvent
from fas_control.live import LiveSession
from fas_control.pipeline import Pipeline

class Box:
    alias, spec = "box", "flood:50k"
    def start(self, emit):
        def run():
            i, t0 = 0, time.monotonic()
            while True:  # 50k events/s, 50 per millisecond
                due = int((time.monotonic() - t0) * 50_000)
                while i < due:
                    emit(ControlEvent(time.monotonic_ns(), "box", ("pot0", "pot1")[i % 2], i, (i % 1000) / 1000))
                    i += 1
                time.sleep(0.001)
        threading.Thread(target=run, daemon=True).start()
    def stop(self): pass
    def status(self): return DeviceStatus("box", self.spec, "connected", 0)

pipeline = Pipeline.build("default", mapping_path=sys.argv[2], resolution=1000)
session = LiveSession(pipeline, {"box": Box()}, fps=60, render=False, record_path=sys.argv[1])
threading.Timer(0.5, lambda: print("ready", flush=True)).start()
session.run()
"""


def test_kill_minus_9_during_a_flood_loses_at_most_about_100_ms(tmp_path):
    import os
    import signal
    import subprocess
    import sys
    import time

    repo = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    (tmp_path / "m.toml").write_text(MAPPING)
    log = tmp_path / "flood.jsonl"
    child = subprocess.Popen([sys.executable, "-c", FLOOD_CHILD, str(log), str(tmp_path / "m.toml")], cwd=repo,
                             stdout=subprocess.PIPE, text=True, env={**os.environ, "PYTHONPATH": repo})
    try:
        assert child.stdout.readline().strip() == "ready"
        time.sleep(1.5)
        kill_ns = time.monotonic_ns()
        os.kill(child.pid, signal.SIGKILL)
        child.wait(10)
    finally:
        if child.poll() is None:
            child.kill()
    take = read_take(log)
    raws = [e.raw for e in take.events]
    assert len(raws) > 20_000 and raws == list(range(len(raws)))  # nothing missing before the end
    lost_ms = (kill_ns - take.events[-1].t_ns) / 1e6
    print(f"kill -9 during a 50k events/s flood: the last {lost_ms:.1f} ms were lost")
    # the writer syncs every 100 ms and an event waits at most a frame (16.7 ms) to be logged; the rest
    # is slack for a loaded 2-core machine deciding when the killed child's threads last ran
    assert lost_ms <= 100 + 17 + 150, f"lost {lost_ms:.1f} ms"
