"""The outputs package: scheme registry, OSC, DMX over an Enttec twin, sACN and Art-Net nodes on
127.0.0.1, the preview's strict JSON and idle timeout, and the frame driver's needs (GL only for images)."""
from __future__ import annotations

import json
import socket
import threading
import time
import urllib.request
import warnings

import numpy as np
import pytest

from fas_control.errors import FasError
from fas_control.outputs import Frame, open_output
from fas_control.outputs.actuator_config import load_actuators
from fas_control.outputs.actuators import ActuatorBank
from fas_control.outputs.driver import FrameDriver
from fas_control.pipeline import Pipeline
from fas_control.state import FaceState


@pytest.fixture(scope="module")
def pipeline():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return Pipeline.build("default", resolution=300)


def test_unknown_scheme_is_one_clear_error():
    with pytest.raises(FasError, match="unknown scheme"):
        open_output("telepathy:here")


def test_driver_runs_no_gl_and_no_deform_without_an_image_sink(pipeline, monkeypatch):
    calls = []
    monkeypatch.setattr(pipeline.deformer, "deform", lambda *a, **k: calls.append(1) or pipeline.face.vertices)
    osc = open_output("osc:127.0.0.1:9")  # discard port: nothing listens, UDP does not care
    driver = FrameDriver(pipeline.face, [osc])
    assert not driver.wants_image and not driver.wants_vertices and driver._worker is None
    driver.push(driver.sample(pipeline, 0, 0))
    assert calls == [] and osc.sent == 1
    driver.close()


def test_osc_bundle_reaches_a_receiver(pipeline):
    from pythonosc.dispatcher import Dispatcher
    from pythonosc.osc_server import ThreadingOSCUDPServer

    got = {}
    dispatcher = Dispatcher()
    dispatcher.set_default_handler(lambda address, *args: got.__setitem__(address, args))
    server = ThreadingOSCUDPServer(("127.0.0.1", 0), dispatcher)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        osc = open_output(f"osc:127.0.0.1:{server.server_address[1]}")
        driver = FrameDriver(pipeline.face, [osc])
        pipeline.manual_state.aus["12"] = 0.75
        try:
            driver.push(driver.sample(pipeline, 7, 0))
        finally:
            pipeline.manual_state.aus.clear()
        end = time.monotonic() + 5
        while "/fas/jaw" not in got and time.monotonic() < end:
            time.sleep(0.01)
        assert got["/fas/frame"] == (7,) and got["/fas/au/12"] == pytest.approx((0.75,))
        assert got["/fas/muscle/zygomatic_major_left"][0] > 0
        driver.close()
    finally:
        server.shutdown()
        server.server_close()


def dmx_file(tmp_path, spec: str, wide=False):
    path = tmp_path / "dmx.toml"
    top = 65535 if wide else 255
    path.write_text(f'[outputs]\nrig = "{spec}"\n'
                    f'[[actuator]]\nname = "smile"\noutput = "rig"\nchannel = 4\nsource = "AU12"\n'
                    f'min = 0\nmax = {top}\ndefault = 10\nmax_speed = {top * 100}\nmax_accel = {top * 10000}\n')
    return load_actuators(path)


def drive(bank, steps=20, au=1.0):
    bank.actuate(Frame(-1, 0, FaceState()), "arm")
    for i in range(1, steps):
        bank.actuate(Frame(-1, i * 20_000_000, FaceState(aus={"12": au})))


def test_dmx_enttec_twin_sees_defaults_then_the_face(tmp_path):
    from fas_control.sim.enttec_box import EnttecBox

    with EnttecBox() as widget:
        bank = ActuatorBank(dmx_file(tmp_path, f"dmx:{widget.path}")).open()
        bank.actuate(Frame(-1, 0, FaceState(aus={"12": 1.0})))
        drive(bank)
        bank.close()
        time.sleep(0.2)
        with widget.lock:
            frames = list(widget.frames)
        assert widget.errors == 0 and len(frames) == 21
        assert frames[0][1][4] == 10  # disarmed: the default, slot 5
        assert frames[-1][1][4] == 255 and frames[-1][1][:4] == bytes(4)


def test_sixteen_bit_dmx_takes_coarse_and_fine_slots(tmp_path):
    from fas_control.sim.enttec_box import EnttecBox

    with EnttecBox() as widget:
        bank = ActuatorBank(dmx_file(tmp_path, f"dmx:{widget.path}", wide=True)).open()
        drive(bank, au=0.5)
        bank.close()
        time.sleep(0.2)
        level = widget.frames[-1][1]
        assert level[4] << 8 | level[5] == int(np.rint(0.5 * 65535))


def test_sacn_reaches_a_node_on_localhost(tmp_path):
    from fas_control.sim.dmx_nodes import SacnNode

    try:
        node = SacnNode()
    except OSError as exc:
        pytest.fail(f"cannot bind the E1.31 port on 127.0.0.1: {exc}")
    with node:
        bank = ActuatorBank(dmx_file(tmp_path, "sacn:127.0.0.1?universe=7")).open()
        drive(bank)
        time.sleep(0.3)
        bank.close()
        with node.lock:
            frames = [f for f in node.frames if f[1] == 7]
        assert frames and frames[-1][2][4] == 255 and node.errors == 0


def test_artnet_reaches_a_node_on_localhost(tmp_path):
    from fas_control.sim.dmx_nodes import ArtnetNode

    with ArtnetNode() as node:
        bank = ActuatorBank(dmx_file(tmp_path, f"artnet:127.0.0.1:{node.port}?universe=3")).open()
        drive(bank)
        time.sleep(0.3)
        bank.close()
        with node.lock:
            frames = list(node.frames)
        assert len(frames) >= 20 and frames[-1][1] == 3 and frames[-1][2][4] == 255 and frames[0][2][4] == 10


def test_preview_status_is_strict_json_and_idle_connections_time_out(monkeypatch):
    from fas_control.outputs import preview

    monkeypatch.setattr(preview, "IDLE_TIMEOUT_S", 0.5)
    server = preview.PreviewServer(0, status=lambda: {"latency_p50_ms": float("nan"), "x": [float("inf"), 1.0],
                                                      "n": np.float64("nan")})
    try:
        body = urllib.request.urlopen(server.url + "status", timeout=5).read().decode()
        assert json.loads(body) == {"latency_p50_ms": None, "x": [None, 1.0], "n": None}
        assert "NaN" not in body and "Infinity" not in body
        idle = socket.create_connection(server.address, timeout=5)  # connects, never sends a request
        idle.settimeout(5)
        start = time.monotonic()
        assert idle.recv(1) == b""  # the server closed it
        assert time.monotonic() - start < 4
        idle.close()
        assert server._httpd.request_queue_size >= 128
    finally:
        server.close()
