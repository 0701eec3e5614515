"""The show's threads run ahead of a browser on the same machine (issue 13.4): during a take the frame
loop, the render thread, Mesa's raster threads and the readers run at the show's nice value, the
stage's own threads keep theirs, and the caller gets its own value back afterwards."""
from __future__ import annotations

import os
import threading
import time
from pathlib import Path

import pytest

from fas_control.live import LiveSession
from fas_control.live.priority import SHOW_NICE, set_thread_nice, show_priority
from fas_control.outputs.base import Output
from fas_control.pipeline import Pipeline
from tests.steady_reader import SteadyReader


def nice_of(tid: int) -> int:
    return os.getpriority(os.PRIO_PROCESS, tid)


def thread_nices() -> dict[int, tuple[str, int]]:
    """Every thread of this process: native id -> (name, nice), Mesa's raster threads included."""
    return {int(task.name): ((task / "comm").read_text().strip(), nice_of(int(task.name)))
            for task in Path("/proc/self/task").iterdir()}


class Spy(Output):
    """An image sink (called on the render thread) noting the render thread's nice and every thread's."""

    def __init__(self):
        self.render_nice, self.threads = None, None

    def write(self, k, t_ns, image):
        if self.render_nice is None and k > 5:
            self.render_nice = nice_of(threading.get_native_id())
            self.threads = thread_nices()


def can_raise() -> bool:
    probe = {}

    def run():
        try:
            os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), SHOW_NICE)
            probe["ok"] = True
        except OSError:
            probe["ok"] = False

    t = threading.Thread(target=run)
    t.start()
    t.join()
    return probe["ok"]


def test_a_take_runs_at_the_show_priority_and_gives_it_back(tmp_path, monkeypatch):
    if not can_raise():
        pytest.fail("this test needs the right to lower a nice value (root, CAP_SYS_NICE or RLIMIT_NICE)")
    monkeypatch.delenv("FAS_CONTROL_PRIORITY", raising=False)
    (tmp_path / "m.toml").write_text('[devices]\nbox = "sim:serial?protocol=text&script=idle"\n'
                                     '[[binding]]\ncontrol = "box.pot0"\ntarget = "AU12"\n')
    pipeline = Pipeline.build("default", mapping_path=tmp_path / "m.toml", resolution=1000)
    reader, spy, loop = SteadyReader(period=0.01), Spy(), {}
    session = LiveSession(pipeline, {"box": reader}, fps=60, outputs=[spy], size=(64, 64),
                          frame_taps=[lambda k, t, v: loop.setdefault("nice", nice_of(threading.get_native_id()))])
    own = nice_of(threading.get_native_id())  # whatever this test process runs at (CI may run it niced)
    bystander = threading.Thread(target=lambda: time.sleep(3.0))  # a thread started before, e.g. the stage's
    bystander.start()
    caller = {}

    def take():
        caller["before"] = nice_of(threading.get_native_id())
        session.run(duration_s=1.5)
        caller["after"] = nice_of(threading.get_native_id())

    runner = threading.Thread(target=take, name="take")
    runner.start()
    runner.join(60)
    assert loop["nice"] == SHOW_NICE and reader.thread_nice == SHOW_NICE
    assert spy.render_nice == SHOW_NICE
    raster = [n for name, n in spy.threads.values() if name.startswith("llvmpipe")]
    assert raster and all(n == SHOW_NICE for n in raster), spy.threads  # Mesa's threads inherit it
    assert spy.threads[bystander.native_id][1] == own
    assert caller["before"] == caller["after"] == own
    bystander.join()


def test_off_by_environment_and_never_lowered(monkeypatch):
    result = {}

    def run():
        monkeypatch.setenv("FAS_CONTROL_PRIORITY", "0")
        result["off"] = show_priority(), nice_of(threading.get_native_id())
        monkeypatch.delenv("FAS_CONTROL_PRIORITY")
        if set_thread_nice(SHOW_NICE - 2) is not None:  # already ahead of the show: left as it is
            result["ahead"] = show_priority(), nice_of(threading.get_native_id())

    t = threading.Thread(target=run)
    t.start()
    t.join()
    assert result["off"] == (None, nice_of(threading.get_native_id()))
    if can_raise():
        assert result["ahead"] == (None, SHOW_NICE - 2)
