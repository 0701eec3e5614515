"""Actuator files, the motion limiter (fuzzed) and the bank's safety states, without a controller."""
from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fas_control.errors import ConfigErrors
from fas_control.outputs import Frame
from fas_control.outputs.actuator_config import load_actuators, parse_source
from fas_control.outputs.actuators import ActuatorBank
from fas_control.outputs.limiter import MAX_STEP_S, Limits, step
from fas_control.paths import config_path
from fas_control.state import FaceState

HEAD = config_path("actuators", "maestro-head.toml")

GOOD = """name = "test"
rate_hz = 50
[outputs]
box = "maestro:/dev/null"
[[actuator]]
name = "jaw"
output = "box"
channel = 0
source = "jaw"
in_max = 4.0
min_us = 1000
max_us = 2000
default_us = 1200
max_speed = 500
max_accel = 4000
"""


class Sent:
    """A controller stand-in that keeps what the bank sends (the transport layer is tested on the twin)."""

    def __init__(self):
        self.frames = []

    def __call__(self, spec, actuators):
        return self

    def send(self, channels, values):
        self.frames.append((tuple(channels), tuple(int(v) for v in values)))

    def close(self):
        pass


def write(tmp_path, text, name="a.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_shipped_head_loads_with_every_source_kind_it_promises():
    f = load_actuators(HEAD)
    kinds = {a.source.kind for a in f.actuators}
    assert {"jaw", "landmark", "au", "control"} <= kinds
    assert len(f.actuators) == 8 and f.rate_hz == 50


@pytest.mark.parametrize("change, where, message", [
    (("max_us = 2000", "max_us = 900"), "jaw.max_us", "must be above min_us"),
    (("default_us = 1200", "default_us = 2500"), "jaw.default_us", "outside"),
    (("source = \"jaw\"", "source = \"landmark:chin\""), "jaw.source", "names an axis"),
    (("source = \"jaw\"", "source = \"wobble\""), "jaw.source", "must be"),
    (("output = \"box\"", "output = \"nope\""), "jaw.output", "not in [outputs]"),
    (("max_speed = 500", "max_speed = nan"), "actuator[0].max_speed", "finite"),
    (("max_speed = 500", "max_speed = inf"), "actuator[0].max_speed", "finite"),
    (("min_us = 1000", "min_us = 100"), "jaw.min_us", "outside"),
    (("min_us = 1000\n", ""), "jaw.min_us", "required"),
    (("channel = 0", "channel = 40"), "jaw.channel", "outside"),
    (("box = \"maestro:/dev/null\"", "box = \"servo9000:/dev/null\""), "outputs.box", "must be one of"),
])
def test_bad_files_name_file_line_and_field(tmp_path, change, where, message):
    path = write(tmp_path, GOOD.replace(*change))
    with pytest.raises(ConfigErrors) as info:
        load_actuators(path)
    text = str(info.value)
    assert text.startswith(f"{path}:") and f": {where}: " in text and message in text, text
    line = int(text.split(":")[1])
    assert line > 0


def test_source_checked_against_the_face(tmp_path):
    path = write(tmp_path, GOOD.replace('source = "jaw"', 'source = "AU99"'))
    with pytest.raises(ConfigErrors, match="AU99 is not known"):
        load_actuators(path, {"au": {"12"}, "muscle": set(), "emotion": set(), "landmark": set()})


def test_parse_source():
    assert parse_source("AU12").kind == "au" and parse_source("AU12").name == "12"
    assert parse_source("landmark:mouth_corner_left.y").axis == 1
    assert str(parse_source("muscle:orbicularis_oris")) == "muscle:orbicularis_oris"
    with pytest.raises(ValueError):
        parse_source("control:nodot")


def test_check_command_reports_actuator_files(tmp_path):
    bad = write(tmp_path, GOOD.replace("default_us = 1200", "default_us = 3000"), "bad.toml")
    run = subprocess.run([sys.executable, "-m", "fas_control.cli", "check", str(HEAD), str(bad)],
                         capture_output=True, text=True)
    assert run.returncode == 1
    assert f"{HEAD}: ok (actuators)" in run.stdout
    assert f"{bad}:13: jaw.default_us:" in run.stdout, run.stdout


# --- the limiter, fuzzed -------------------------------------------------------------------------
finite = st.floats(min_value=-1e5, max_value=1e5, allow_nan=False)
anything = st.one_of(finite, st.just(math.nan), st.just(math.inf), st.just(-math.inf))


@settings(max_examples=300, deadline=None)
@given(st.lists(st.tuples(st.lists(anything, min_size=3, max_size=3),
                          st.floats(min_value=0.0, max_value=0.5)), min_size=1, max_size=60),
       st.lists(st.floats(min_value=1.0, max_value=5e3), min_size=3, max_size=3),
       st.lists(st.floats(min_value=1.0, max_value=1e5), min_size=3, max_size=3))
def test_limiter_never_leaves_limits_or_exceeds_speed_or_acceleration(steps, speeds, accels):
    limits = Limits(np.array([1000.0, 0.0, -5.0]), np.array([2000.0, 255.0, 5.0]), np.array([1500.0, 0.0, 0.0]),
                    np.array(speeds), np.array(accels))
    p, v = limits.default.copy(), np.zeros(3)
    for target, dt in steps:
        p2, v2 = step(p, v, np.array(target), dt, limits)
        used = min(dt, MAX_STEP_S)
        assert np.all(np.isfinite(p2)) and np.all(p2 >= limits.lo) and np.all(p2 <= limits.hi)
        assert np.all(np.abs(p2 - p) <= limits.max_speed * used * (1 + 1e-9) + 1e-9)
        assert np.all(np.abs(v2) <= limits.max_speed * (1 + 1e-9))
        stopped = v2 == 0.0  # stopping on the target is allowed; speeding up or slowing down on the way is not
        assert np.all(stopped | (np.abs(v2 - v) <= limits.max_accel * used * (1 + 1e-9) + 1e-9))
        p, v = p2, v2


def test_limiter_reaches_a_target_and_stops_on_it():
    limits = Limits(*(np.array([x]) for x in (1000.0, 2000.0, 1000.0, 500.0, 2000.0)))
    p, v = limits.default.copy(), np.zeros(1)
    for _ in range(200):  # 4 s at 50 Hz: 1000 µs at 500 µs/s takes 2 s plus the ramps
        p, v = step(p, v, np.array([2000.0]), 0.02, limits)
    assert p[0] == 2000.0 and v[0] == 0.0


# --- the bank ------------------------------------------------------------------------------------
def bank_for(tmp_path, text=GOOD):
    sent = Sent()
    return ActuatorBank(load_actuators(write(tmp_path, text)), opener=sent).open(), sent


def frame(t_s, jaw=0.0, aus=None):
    return Frame(-1, int(t_s * 1e9), FaceState(aus=aus or {}), {}, jaw)


def test_bank_starts_disarmed_at_its_default_and_follows_only_when_armed(tmp_path):
    bank, sent = bank_for(tmp_path)
    bank.actuate(frame(0.0, jaw=4.0))
    bank.actuate(frame(0.02, jaw=4.0))
    assert sent.frames[-1] == ((0,), (4800,))  # 1200 µs in quarter-µs: the face is ignored while disarmed
    bank.actuate(frame(0.04, jaw=4.0), "arm")
    for i in range(3, 400):
        bank.actuate(frame(i * 0.02, jaw=4.0))
    assert sent.frames[-1] == ((0,), (8000,))
    moves = np.diff([f[1][0] for f in sent.frames]) / 4.0
    assert np.max(np.abs(moves)) <= 500 * 0.02 + 0.25  # never faster than max_speed (plus one quantum)


def test_estop_eases_home_at_limited_speed_and_disarms(tmp_path):
    bank, sent = bank_for(tmp_path)
    bank.actuate(frame(0.0), "arm")
    for i in range(1, 300):
        bank.actuate(frame(i * 0.02, jaw=4.0))
    bank.actuate(frame(6.0, jaw=4.0), "estop")
    assert not bank.armed and bank.estopped
    before = len(sent.frames)
    t = 6.0
    while not bank.at_rest:
        t += 0.02
        bank.actuate(frame(t, jaw=4.0))  # the face still says open: ignored after an e-stop
    home = [f[1][0] / 4.0 for f in sent.frames[before - 1:]]
    assert home[-1] == 1200.0 and len(home) > 10
    assert np.max(np.abs(np.diff(home))) <= 500 * 0.02 + 0.25


@settings(max_examples=150, deadline=None)
@given(st.lists(st.tuples(anything, st.floats(min_value=0.0, max_value=0.3),
                          st.sampled_from(["step", "step", "step", "arm", "disarm", "estop"])),
                min_size=1, max_size=80))
def test_bank_commands_stay_in_limits_under_any_input(tmp_path_factory, script):
    bank, sent = bank_for(tmp_path_factory.mktemp("fuzz"))
    t = 0.0
    last = None
    for jaw, dt, op in script:
        t += dt
        bank.actuate(frame(t, jaw=jaw), op)
        q = sent.frames[-1][1][0]
        assert 4000 <= q <= 8000  # 1000..2000 µs
        if last is not None:
            assert abs(q - last) <= 4 * 500 * min(dt, MAX_STEP_S) + 1
        last = q


def test_landmark_source_follows_the_deformed_mesh():
    import warnings

    from fas_control.outputs.driver import FrameDriver
    from fas_control.pipeline import Pipeline

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        pipeline = Pipeline.build("default", resolution=300)
    sent = Sent()
    bank = ActuatorBank(load_actuators(HEAD), face=pipeline.face, opener=sent).open()
    driver = FrameDriver(pipeline.face, [bank])
    assert driver.servo_wants_vertices and not driver.wants_image
    driver.actuate(pipeline, 0, "arm")
    pipeline.manual_state.aus["12"] = 1.0  # a smile lifts the lip corners
    for i in range(1, 100):
        driver.actuate(pipeline, i * 20_000_000)
    left = bank.names.index("lip_corner_left")
    right = bank.names.index("lip_corner_right")
    assert bank.position[left] > 1700 and bank.position[right] < 1300  # the right one is mounted inverted
    assert bank.position[bank.names.index("jaw")] == 1100  # the jaw did not move


def test_a_take_without_actuator_records_replays_on_the_steady_grid_the_same_every_time(tmp_path):
    import warnings

    from fas_control.events import ControlEvent
    from fas_control.logs.format import make_header
    from fas_control.logs.reader import Take
    from fas_control.outputs.actuator_replay import replay_to_actuators
    from fas_control.outputs.driver import FrameDriver
    from fas_control.pipeline import Pipeline

    mapping = write(tmp_path, '[devices]\nbox = { spec = "sim:hid" }\n[[binding]]\ncontrol = "box.x"\ntarget = "AU26"\n',
                    "map.toml")
    events = [ControlEvent(10**9 + i * 7_000_000, "box", "x", i, (i % 50) / 50) for i in range(200)]
    take = Take(make_header(start_ns=10**9, fps=60.0), events, [{"type": "end", "t_ns": 10**9 + 1_500_000_000}], [])
    streams = []
    for _ in range(2):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            pipeline = Pipeline.build("default", mapping_path=mapping, resolution=300)
        bank, sent = bank_for(tmp_path)
        n = replay_to_actuators(take, pipeline, FrameDriver(pipeline.face, [bank]), realtime=False, arm=True)
        assert n == 76  # 1.5 s at 50 Hz, both ends
        streams.append(sent.frames)
    assert streams[0] == streams[1]
    assert max(v for _, (v,) in streams[0]) > 4800  # the jaw followed AU26


def test_actuators_follow_input_while_the_frame_loop_is_stuck_in_a_frame(tmp_path):
    """The servo thread applies input and sends at once: a frame that takes long never holds servo commands."""
    import threading
    import time

    from fas_control.devices.base import DeviceStatus
    from fas_control.events import ControlEvent
    from fas_control.live import LiveSession
    from fas_control.pipeline import Pipeline

    (tmp_path / "m.toml").write_text('[devices]\nbox = "sim:serial?protocol=text&script=idle"\n'
                                     '[[binding]]\ncontrol = "box.pot0"\ntarget = "AU12"\n')
    pipeline = Pipeline.build("default", mapping_path=tmp_path / "m.toml", resolution=300)
    text = GOOD.replace('source = "jaw"\nin_max = 4.0', 'source = "AU12"').replace("max_speed = 500", "max_speed = 100000")
    sent = Sent()
    bank = ActuatorBank(load_actuators(write(tmp_path, text)), opener=sent).open()

    class Reader:
        alias, spec = "box", "test:"

        def start(self, emit):
            self.emit = emit

        def stop(self):
            pass

        def status(self):
            return DeviceStatus(self.alias, self.spec, "connected", 0)

    reader = Reader()
    session = LiveSession(pipeline, {"box": reader}, fps=60, render=False, actuators=[bank], arm=True)
    stuck, release = threading.Event(), threading.Event()
    real_compute = session._compute

    def compute(deadline, last):  # the fourth frame takes as long as the test wants
        if session.stats.frames_computed >= 3 and not release.is_set():
            stuck.set()
            release.wait(30)
        return real_compute(deadline, last)

    session._compute = compute
    thread = threading.Thread(target=session.run, daemon=True)
    thread.start()
    try:
        assert stuck.wait(20)
        frames = session.stats.frames_computed
        before = sent.frames[-1][1][0]  # armed, AU12 at 0: on its way down to min_us (1000 µs)
        assert before <= 4800
        reader.emit(ControlEvent(time.monotonic_ns(), "box", "pot0", 1023, 1.0))
        end = time.monotonic() + 10
        while sent.frames[-1][1][0] <= before and time.monotonic() < end:
            time.sleep(0.005)
        assert sent.frames[-1][1][0] > before  # on its way up to the smile (2000 µs) ...
        assert session.stats.frames_computed == frames  # ... while the frame loop is still in its frame
    finally:
        release.set()
        session.stop_event.set()
        thread.join(20)
