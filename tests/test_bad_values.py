"""Bad values (issue 15.2, 15.9): `check` refuses nan/inf everywhere; at run time a non-finite value
is dropped and counted, the face keeps its last good state, and the live loop runs on."""
from __future__ import annotations

import dataclasses
import math
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from fas_control.devices.base import DeviceStatus
from fas_control.errors import ConfigErrors
from fas_control.events import ControlEvent
from fas_control.live import LiveSession
from fas_control.mapping import MappingEngine, parse_mapping
from fas_control.pipeline import Pipeline

GOOD = """
[devices]
box = "sim:serial?protocol=text&script=idle"
[[binding]]
control = "box.pot0"
target = "AU12"
"""


def fas(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "fas_control.cli", *args], capture_output=True, text=True,
                          timeout=120, cwd=cwd)


@pytest.mark.parametrize("line, field", [("output = [nan, 1]", "binding[0].output[0]"),
                                         ("raw = [nan, 5]", "binding[0].raw[0]"),
                                         ("input = [0, inf]", "binding[0].input[1]"),
                                         ("gamma = -inf", "binding[0].gamma")])
def test_check_refuses_a_non_finite_binding_value(tmp_path, line, field):
    path = tmp_path / "m.toml"
    path.write_text(GOOD + line + "\n")
    result = fas("check", str(path))
    assert result.returncode == 1
    assert f"{path}:7: {field}: must be a finite number" in result.stdout


def test_check_refuses_an_infinite_device_spec_range():
    with pytest.raises(ConfigErrors) as info:
        parse_mapping('[devices]\nbox = "serial:/dev/ttyACM0?protocol=text&min=-inf&max=inf"\n', "d.toml")
    assert "d.toml:2: devices.box.spec: min=-inf: must be a finite number" in str(info.value)


def test_check_refuses_paths_where_names_belong():
    text = 'face = "../../../etc/x"\n[devices]\nbox = { spec = "midi:x", profile = "../../../../etc/passwd" }\n'
    with pytest.raises(ConfigErrors) as info:
        parse_mapping(text, "p.toml")
    lines = str(info.value).splitlines()
    assert any(line.startswith("p.toml:1: face: '../../../etc/x' must be a face name") for line in lines)
    assert any(line.startswith("p.toml:3: devices.box.profile: '../../../../etc/passwd' must be a profile name")
               for line in lines)


def test_check_bad_files_say_which_file(tmp_path):
    (tmp_path / "deep.toml").write_text("x = " + "[" * 3000 + "]" * 3000 + "\n")
    (tmp_path / "latin1.toml").write_bytes(b'name = "caf\xe9"\n')
    (tmp_path / "layer.toml").write_text(GOOD + 'in_layer = "shift"\n')
    result = fas("check", str(tmp_path))
    assert result.returncode == 1 and "Traceback" not in result.stderr
    assert f"{tmp_path / 'deep.toml'}: not valid TOML: nested too deeply" in result.stdout
    assert f"{tmp_path / 'latin1.toml'}:1: not UTF-8 text (byte 11: 0xe9)" in result.stdout
    assert f"{tmp_path / 'layer.toml'}:7: binding 'box.pot0': in_layer: no binding turns layer 'shift' on" \
        in result.stdout


def test_check_of_a_folder_without_configs_fails(tmp_path):
    (tmp_path / "notes.txt").write_text("hello")
    result = fas("check", str(tmp_path))
    assert result.returncode != 0 and "no config files" in result.stderr


def ev(value, raw=None, t=0):
    return ControlEvent(t, "box", "pot0", 512 if raw is None else raw, value)


def test_the_engine_drops_non_finite_events_and_keeps_the_last_good_value():
    engine = MappingEngine(parse_mapping(GOOD, "m.toml"))
    engine.handle(ev(0.5))
    for bad in (math.nan, math.inf, -math.inf):
        engine.handle(ev(bad))
    assert engine.state.aus["12"] == pytest.approx(0.5) and engine.non_finite == 3


def test_a_nan_output_range_that_slipped_past_check_is_dropped_at_run_time():
    mapping = parse_mapping(GOOD, "m.toml")
    broken = dataclasses.replace(mapping.bindings[0], output=(math.nan, 1.0))
    mapping = dataclasses.replace(mapping, bindings=[broken])
    engine = MappingEngine(mapping)
    engine.handle(ev(0.7))
    assert math.isfinite(engine.state.aus.get("12", 0.0)) and engine.non_finite >= 1


def test_a_state_the_model_refuses_keeps_the_last_good_face():
    pipeline = Pipeline.build("default", resolution=1000)
    pipeline.manual_state.muscles["zygomatic_major_left"] = 1.0
    good = pipeline.vertices()
    pipeline.manual_state.muscles["zygomatic_major_left"] = math.nan
    assert np.array_equal(pipeline.vertices(), good) and pipeline.bad_states == 1
    pipeline.resolver = None  # muscles straight to the model, which refuses a value out of its range
    pipeline.manual_state.muscles["zygomatic_major_left"] = 99.0
    assert np.array_equal(pipeline.vertices(), good) and pipeline.bad_states == 2
    assert "outside the range" in pipeline.last_problem


class NaNReader:
    """A box whose spec said min=-inf&max=inf: every value it sends is nan (and one good one first)."""

    alias, spec = "box", "nan:test"

    def start(self, emit):
        def run():
            emit(ControlEvent(time.monotonic_ns(), "box", "pot0", 512, 0.5))
            for i in range(200):
                time.sleep(0.002)
                emit(ControlEvent(time.monotonic_ns(), "box", "pot0", i, math.nan))

        threading.Thread(target=run, daemon=True).start()

    def stop(self):
        pass

    def status(self):
        return DeviceStatus(self.alias, self.spec, "connected", 201)


class RaisingEngine:
    """A mapping engine that fails on every event after the first few (a bug in a filter, say)."""

    def __init__(self, engine):
        self.engine, self.calls = engine, 0

    def __getattr__(self, name):
        return getattr(self.engine, name)

    def handle(self, event):
        self.calls += 1
        if self.calls > 3:
            raise ValueError("muscle zygomatic_major_left: value nan is outside the range 0.0-2.0")
        return self.engine.handle(event)


def test_the_live_loop_runs_on_through_nan_input_and_pipeline_errors(tmp_path):
    (tmp_path / "m.toml").write_text(GOOD)
    pipeline = Pipeline.build("default", mapping_path=tmp_path / "m.toml", resolution=1000)
    pipeline.engine = RaisingEngine(pipeline.engine)
    faces = []
    session = LiveSession(pipeline, {"box": NaNReader()}, fps=60, render=False,
                          frame_taps=[lambda k, t, v: faces.append(v)])
    summary = session.run(duration_s=1.0)
    assert summary.seconds >= 0.95 and summary.stats["frames_computed"] >= 30
    assert summary.stats["pipeline_errors"] >= 1
    assert all(np.isfinite(v).all() for v in faces)


def test_a_text_value_with_underscores_is_not_a_number():
    from fas_control.devices.protocols import TextLineParser

    parser = TextLineParser("box")
    assert parser.feed(b"pot0=1_000\n", 0) == [] and parser.counters["bad_line"] == 1
    assert [e.raw for e in parser.feed(b"pot0=1000\n", 1)] == [1000]


def test_a_box_inventing_control_names_does_not_grow_memory():
    import tracemalloc

    from fas_control.devices.protocols import TextLineParser
    from fas_control.events_buffer import EventBuffer

    parser = TextLineParser("box", hi=10)
    engine = MappingEngine(parse_mapping(GOOD, "m.toml"))
    buffer = EventBuffer()
    tracemalloc.start()
    for chunk in range(100):
        for event in parser.feed("".join(f"name{chunk * 2000 + i}=5\n" for i in range(2000)).encode(), chunk):
            buffer.put(event)
        for event in buffer.take(chunk):
            engine.handle(event)
    current, _ = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert current < 3_000_000, current  # 200k names: about 20 MB if every name were kept


def test_a_killed_au_save_leaves_no_stale_temporary_files(tmp_path):
    import os
    import shutil

    from fas_control.facs.library import load_library, save_library
    from fas_control.paths import config_path

    path = tmp_path / "default.toml"
    shutil.copy(config_path("au", "default.toml"), path)
    stale = tmp_path / ".default.toml.abc123.tmp"  # what a save killed mid-write leaves
    stale.write_text("half")
    os.utime(stale, (0, 0))
    save_library(load_library(path), path)
    assert not stale.exists()
    assert not list(tmp_path.glob(".default.toml.*"))
