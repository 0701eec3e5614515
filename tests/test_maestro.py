"""The Maestro output against its twin on a real pty: protocol, determinism of live vs replay, limits,
e-stop, lost input device, unplugged controller, SIGTERM."""
from __future__ import annotations

import signal
import subprocess
import sys
import threading
import time
import warnings
from pathlib import Path

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from fas_control.live import LiveSession
from fas_control.live.setup import open_readers
from fas_control.logs import read_take
from fas_control.outputs.actuator_config import load_actuators
from fas_control.outputs.maestro import encode_targets
from fas_control.paths import config_path
from fas_control.pipeline import Pipeline
from fas_control.sim.maestro_box import MaestroBox, MaestroDecoder
from fas_control.sim.serial_box import SerialBox

HEAD = config_path("actuators", "maestro-head.toml")
LIMITS = {a.channel: a for a in load_actuators(HEAD).actuators}


@settings(max_examples=200, deadline=None)
@given(st.dictionaries(st.integers(0, 23), st.integers(0, 16383), min_size=1, max_size=24),
       st.sampled_from(["compact", "pololu"]), st.booleans(), st.integers(0, 127))
def test_twin_decodes_what_the_output_encodes(targets, protocol, multi, device):
    channels, values = list(targets), list(targets.values())
    data = encode_targets(channels, values, protocol, device, multi)
    decoder = MaestroDecoder(device)
    got = []
    for i in range(0, len(data), 3):  # arriving in pieces
        got += decoder.feed(data[i:i + 3])
    assert {c.channel: c.value for c in got} == targets and decoder.errors == 0
    other = MaestroDecoder((device + 1) % 128)  # the Pololu protocol addresses one device on a shared line
    assert (other.feed(data) == []) == (protocol == "pololu")


def write_mapping(path: Path, box: SerialBox) -> Path:
    path.write_text(f'[devices]\npots = {{ spec = "serial:{box.path}?protocol=text" }}\n'
                    '[[binding]]\ncontrol = "pots.pot0"\ntarget = "AU12"\n'
                    'smoothing = { min_cutoff = 1.0, beta = 0.3, d_cutoff = 1.0 }\n'
                    '[[binding]]\ncontrol = "pots.pot1"\ntarget = "AU26"\n'
                    '[[binding]]\ncontrol = "pots.pot2"\ntarget = "action:estop"\n')
    return path


def session_for(tmp_path, box, twin, **options):
    from fas_control.outputs.actuators import open_bank

    mapping = write_mapping(tmp_path / "map.toml", box)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        pipeline = Pipeline.build("default", mapping_path=mapping, resolution=300)
    bank = open_bank(HEAD, pipeline, [f"head=maestro:{twin.path}"])
    readers = open_readers({"pots": f"serial:{box.path}?protocol=text"})
    session = LiveSession(pipeline, readers, fps=60, actuators=[bank], record_path=tmp_path / "take.jsonl",
                          header={"mapping": str(mapping), "face": "default", "resolution": 300}, **options)
    return session, bank, mapping


def perform(box, values, gap=0.03):
    for raw in values:
        box.write(box.encode(raw))
        time.sleep(gap)


def settle(twin, seconds=0.3):
    time.sleep(seconds)
    return twin.targets()


def last_targets(commands) -> dict:
    return {c.channel: c.value for c in commands}


def assert_within_limits(commands):
    """Every target inside its servo's limits, and no step faster than its speed limit allows."""
    by_channel: dict[int, list] = {}
    for c in commands:
        a = LIMITS[c.channel]
        assert a.lo * 4 <= c.value <= a.hi * 4, (a.name, c.value)
        by_channel.setdefault(c.channel, []).append(c)
    for ch, cs in by_channel.items():
        a = LIMITS[ch]
        v = np.array([c.value for c in cs]) / 4.0
        assert np.max(np.abs(np.diff(v)), initial=0) <= a.max_speed * 0.1 + 0.25  # the step cap: 100 ms


def run_in_thread(session, seconds=None):
    out = {}
    thread = threading.Thread(target=lambda: out.update(summary=session.run(seconds)), daemon=True)
    thread.start()
    return thread, out


def wait_connected(session, timeout=10):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if all(r.status().state == "connected" for r in session.readers.values()):
            return
        time.sleep(0.01)
    raise AssertionError("the input never connected")


def sweep(n=60):
    return [[int(1023 * (0.5 + 0.5 * np.sin(i / 6))), int(1023 * (i % 20) / 20), 0, 0, 0, 0] for i in range(n)]


def test_live_take_replays_to_the_same_command_stream_bit_for_bit(tmp_path):
    box, twin = SerialBox("text", "idle"), MaestroBox()
    try:
        live_frames = {}
        session, bank, mapping = session_for(tmp_path, box, twin, arm=True,
                                             frame_taps=[lambda k, t, v: live_frames.__setitem__(k, v.copy())])
        thread, _ = run_in_thread(session)
        wait_connected(session)
        perform(box, sweep())
        session.stop_event.set()
        thread.join(20)
        live = settle(twin)
        live_wire = twin.wire()
        assert len(live) > 100 and bank.at_rest
        assert_within_limits(live)
        moved = {c.channel for c in live if c.value != LIMITS[c.channel].default * 4}
        assert {0, 1, 2} <= moved  # jaw (AU26) and both lip corners (AU12 on the mesh)
        assert last_targets(live) == {ch: a.default * 4 for ch, a in LIMITS.items()}  # parked at the end
        take = read_take(tmp_path / "take.jsonl")
        assert any(r.get("type") == "actuate" for r in take.records)
        # the frames replay exactly too: events batched as the live loop applied them (on arrival)
        from fas_control.logs.replay import build_pipeline, replay_frames

        replayed, _ = build_pipeline(take)
        ks = sorted(live_frames)
        compared = 0
        for j, _, vertices in replay_frames(take, replayed, 60.0):  # grid slot j: the newest live frame k <= j
            newest = max((k for k in ks if k <= j), default=None)
            if newest is not None:
                np.testing.assert_array_equal(vertices, live_frames[newest])
                compared += 1
        assert compared > 30
        wires = []
        for _ in range(2):
            replay_twin = MaestroBox()
            try:
                run = subprocess.run([sys.executable, "-m", "fas_control.cli", "replay", str(tmp_path / "take.jsonl"),
                                      "--actuators", str(HEAD), "--actuator-output", f"head=maestro:{replay_twin.path}",
                                      "--speed", "4", "--quiet"], capture_output=True, text=True, timeout=120)
                assert run.returncode == 0, run.stderr
                settle(replay_twin)
                wires.append(replay_twin.wire())
            finally:
                replay_twin.close()
        assert wires[0] == live_wire and wires[1] == live_wire
    finally:
        twin.close()
        box.close()


def test_estop_binding_sends_every_servo_home_and_disarms(tmp_path):
    box, twin = SerialBox("text", "idle"), MaestroBox()
    try:
        session, bank, _ = session_for(tmp_path, box, twin, arm=True)
        thread, _ = run_in_thread(session)
        wait_connected(session)
        perform(box, [[1023, 1023, 0, 0, 0, 0]] * 30)  # a big smile, the jaw wide open
        assert bank.armed and bank.position[0] > 1200
        box.write(box.encode([1023, 1023, 1023, 0, 0, 0]))  # the e-stop button
        end = time.monotonic() + 5
        while not bank.at_rest and time.monotonic() < end:
            time.sleep(0.05)
        perform(box, [[1023, 1023, 0, 0, 0, 0]] * 10)  # the face still asks: the servos stay home
        assert thread.is_alive() and not bank.armed and bank.at_rest
        commands = settle(twin)
        assert last_targets(commands) == {ch: a.default * 4 for ch, a in LIMITS.items()}
        assert_within_limits(commands)
    finally:
        session.stop_event.set()
        thread.join(20)
        twin.close()
        box.close()


def test_lost_input_device_sends_the_servos_home_while_the_loop_runs(tmp_path):
    box, twin = SerialBox("text", "idle"), MaestroBox()
    try:
        session, bank, _ = session_for(tmp_path, box, twin, arm=True, lost_device_s=0.3)
        thread, _ = run_in_thread(session)
        wait_connected(session)
        perform(box, [[1023, 1023, 0, 0, 0, 0]] * 30)
        assert bank.position[0] > 1200
        box.unplug()
        end = time.monotonic() + 5
        while not bank.at_rest and time.monotonic() < end:
            time.sleep(0.05)
        assert thread.is_alive() and bank.at_rest and bank.estopped
        assert last_targets(settle(twin)) == {ch: a.default * 4 for ch, a in LIMITS.items()}
    finally:
        session.stop_event.set()
        thread.join(20)
        twin.close()
        box.close()


def test_unplugged_controller_is_retried_and_the_loop_keeps_running(tmp_path):
    box, twin = SerialBox("text", "idle"), MaestroBox()
    try:
        session, bank, _ = session_for(tmp_path, box, twin, arm=True)
        thread, _ = run_in_thread(session)
        wait_connected(session)
        perform(box, sweep(10))
        twin.unplug()
        frames = session.stats.frames_computed
        perform(box, sweep(20))
        assert session.stats.frames_computed > frames + 20 and thread.is_alive()
        assert bank.controllers[0].state == "lost"
        before = len(twin.targets())
        twin.replug()
        time.sleep(1.5)  # retried once a second
        assert bank.controllers[0].state == "connected" and len(twin.targets()) > before
        speeds = [c for c in twin.commands if c.name == "speed"]
        assert len(speeds) == 2 * len(LIMITS)  # the limits were sent again on reconnect
    finally:
        session.stop_event.set()
        thread.join(20)
        twin.close()
        box.close()


def test_sigterm_parks_the_servos(tmp_path):
    box, twin = SerialBox("text", "idle"), MaestroBox()
    try:
        mapping = write_mapping(tmp_path / "map.toml", box)
        proc = subprocess.Popen([sys.executable, "-m", "fas_control.cli", "live", "--mapping", str(mapping),
                                 "--headless", "--quiet", "--resolution", "300", "--actuators", str(HEAD),
                                 "--actuator-output", f"head=maestro:{twin.path}", "--arm"],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        end = time.monotonic() + 30
        while not twin.targets() and time.monotonic() < end:
            time.sleep(0.05)
        time.sleep(0.5)
        perform(box, [[1023, 1023, 0, 0, 0, 0]] * 40)
        jaw_open = max(c.value for c in twin.targets() if c.channel == 0)
        assert jaw_open > LIMITS[0].default * 4
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=30)
        assert proc.returncode == 0, err
        commands = settle(twin)
        assert last_targets(commands) == {ch: a.default * 4 for ch, a in LIMITS.items()}
        assert_within_limits(commands)
    finally:
        twin.close()
        box.close()


def test_get_position_and_errors_from_the_twin():
    from fas_control.outputs.maestro import Transport

    with MaestroBox() as twin:
        acts = load_actuators(HEAD).actuators
        t = Transport(f"{twin.path}?protocol=pololu&device=12", acts)
        t.send(np.array([0]), np.array([6000]))
        time.sleep(0.1)
        assert t.get_position(0) == 6000  # the first pulse starts at the target
        assert t.get_errors() == 0
        t.send(np.array([0]), np.array([7000]))
        time.sleep(0.05)
        moving = t.get_position(0)
        assert 6000 < moving < 7000  # speed-limited by Set Speed from the file
        t.close()


def test_controller_missing_at_start_is_retried_like_an_input_device(tmp_path):
    import pytest

    from fas_control.errors import FasError
    from fas_control.outputs.actuators import ActuatorBank

    box, twin = SerialBox("text", "idle"), MaestroBox()
    session = thread = None
    try:
        twin.unplug()  # not there when the show starts
        session, bank, _ = session_for(tmp_path, box, twin, arm=True)  # live: it starts without it
        assert bank.controllers[0].state == "retrying" and "cannot open" in bank.controllers[0].detail
        with pytest.raises(FasError, match="cannot open"):  # `actuator jog` and the like: one clear error
            ActuatorBank(bank.config, face=session.pipeline.face).open()
        thread, _ = run_in_thread(session)
        wait_connected(session)
        perform(box, sweep(10))
        assert thread.is_alive() and twin.targets() == []
        twin.replug()
        time.sleep(1.5)  # retried once a second
        perform(box, sweep(10))
        assert bank.controllers[0].state == "connected" and twin.targets()
        assert len([c for c in twin.commands if c.name == "speed"]) == len(LIMITS)  # the limits on connect
    finally:
        if session is not None:
            session.stop_event.set()
        if thread is not None:
            thread.join(20)
        twin.close()
        box.close()


def test_controller_errors_are_polled_and_named_without_waiting(tmp_path):
    box, twin = SerialBox("text", "idle"), MaestroBox()
    try:
        session, bank, _ = session_for(tmp_path, box, twin, arm=True)
        thread, _ = run_in_thread(session)
        wait_connected(session)
        twin.error_bits = 0b10010  # serial overrun and a protocol error
        end = time.monotonic() + 5
        while "controller reports" not in bank.controllers[0].detail and time.monotonic() < end:
            time.sleep(0.05)
        detail = bank.controllers[0].detail
        assert "serial overrun error" in detail and "serial protocol error" in detail, detail
        assert bank.controllers[0].state == "connected" and thread.is_alive()
        assert bank.status()["controllers"]["head"]["detail"] == detail
        polls = [c for c in twin.commands if c.name == "get_errors"]
        assert len(polls) >= 2
        end = time.monotonic() + 5  # read once, the bits are cleared: the report goes too
        while bank.controllers[0].detail and time.monotonic() < end:
            time.sleep(0.05)
        assert bank.controllers[0].detail == ""
    finally:
        session.stop_event.set()
        thread.join(20)
        twin.close()
        box.close()
