"""The stage without a browser: its bindings, its state (strict JSON), its server, the AU editor, learning."""
from __future__ import annotations

import json
import shutil
import time
import urllib.error
import urllib.request
from pathlib import Path

import pytest

from fas_control.devices import open_device
from fas_control.events import ControlEvent
from fas_control.mapping.config import parse_mapping
from fas_control.pipeline import Pipeline
from fas_control.stage.bindings import install, with_stage
from fas_control.stage.server import StageServer
from fas_control.stage.snapshot import binding_strips, snapshot

ROOT = Path(__file__).resolve().parents[1]
MAPPING = '''name = "two faders"
[devices]
faders = "midi:NoSuchBox"
[[binding]]
control = "faders.ch1.cc1"
target = "AU12"
takeover = "pickup"
'''


def strict(text: str):
    return json.loads(text, parse_constant=lambda c: pytest.fail(f"not strict JSON: {c}"))


@pytest.fixture
def pipeline(tmp_path):
    library = tmp_path / "au.toml"
    shutil.copy(ROOT / "configs" / "au" / "default.toml", library)
    mapping = tmp_path / "mapping.toml"
    mapping.write_text(MAPPING)
    p = Pipeline.build("default", mapping_path=mapping, library_path=library)
    install(p, mapping)
    p.mapping_file = mapping
    return p


def test_stage_bindings_cover_every_target_and_keep_the_users():
    text = '[devices]\nme = "web:"\n[[binding]]\ncontrol = "me.AU12"\ntarget = "AU12"\ncurve = "s-curve"\n'
    out, alias = with_stage(text, ["m1", "m2"], {1, 12}, {"joy"})
    assert alias == "me"
    mapping = parse_mapping(out, "x.toml")
    targets = {(b.control, str(b.target)) for b in mapping.bindings}
    assert targets >= {("AU1", "AU1"), ("AU12", "AU12"), ("muscle:m1", "muscle:m1"), ("jaw", "jaw"),
                       ("emotion:joy", "emotion:joy"), ("record", "action:record_toggle"), ("reset", "action:reset")}
    (au12,) = [b for b in mapping.bindings if b.control == "AU12"]
    assert au12.curve == "s-curve"  # the user's options stay
    out, alias = with_stage('[devices]\nstage = "midi:x"\n', [], {1}, set())
    assert alias == "stage_" and parse_mapping(out, "x.toml").devices["stage_"].spec == "web:"


def test_layers_get_stage_buttons():
    text = ('[devices]\nf = "midi:x"\n[[binding]]\ncontrol = "f.ch1.cc1"\ntarget = "action:layer"\nlayer = "mouth"\n'
            '[[binding]]\ncontrol = "f.ch1.cc2"\ntarget = "AU12"\nin_layer = "mouth"\n')
    out, alias = with_stage(text, [], {12}, set())
    mapping = parse_mapping(out, "x.toml")
    (button,) = [b for b in mapping.bindings if b.control == "layer:mouth"]
    assert button.layer == "mouth" and str(button.target) == "action:layer"


def test_web_device_delivers_and_counts_bad_values():
    reader = open_device("web:", alias="stage")
    got = []
    reader.start(got.append)
    assert reader.move("AU12", 0.5) and reader.move("record", 1.0)
    assert not reader.move("AU12", float("nan")) and not reader.move("AU12", 2.0) and not reader.move("", 0.1)
    reader.stop()
    assert [(e.control, e.value, e.kind) for e in got] == [("AU12", 0.5, "abs"), ("record", 1.0, "button")]
    assert reader.status().counters == {"bad_value": 3}


def test_a_fader_not_picked_up_shows_a_ghost(pipeline):
    engine = pipeline.engine
    engine.handle(ControlEvent(1, "faders", "ch1.cc1", 64, 0.6))
    engine.reset()  # the face goes neutral; the fader stays at 0.6: it must pick up again
    engine.handle(ControlEvent(2, "faders", "ch1.cc1", 90, 0.7))
    (strip,) = [s for s in binding_strips(engine) if s["control"] == "faders.ch1.cc1"]
    assert strip["picked_up"] is False and strip["output"] == 0.0
    assert strip["ghost"] == pytest.approx(0.7) and strip["input"] == 0.7
    engine.handle(ControlEvent(3, "faders", "ch1.cc1", 0, 0.0))  # crosses the value: picked up
    (strip,) = [s for s in binding_strips(engine) if s["control"] == "faders.ch1.cc1"]
    assert strip["picked_up"] is True and strip["ghost"] is None


def test_snapshot_is_strict_json_before_any_frame(pipeline):
    from fas_control.live import LiveSession

    session = LiveSession(pipeline, {})
    assert session.status()["latency_p50_ms"] != session.status()["latency_p50_ms"]  # NaN: no frame yet
    state = snapshot(session, pipeline, "stage")
    text = json.dumps(state, allow_nan=False)
    assert strict(text)["stats"]["latency_p50_ms"] is None
    assert state["rec"] is False
    from fas_control.stage.snapshot import library_message

    library = strict(json.dumps(library_message(pipeline), allow_nan=False))
    assert library["aus"]["12"]["muscles"] and "zygomatic_major_left" in library["muscle_names"]


@pytest.fixture
def server(pipeline):
    web = open_device("web:", alias="stage")
    events = []
    web.start(events.append)
    srv = StageServer(0, pipeline, web, "stage", mapping_path=pipeline.mapping_file)
    srv.events = events
    yield srv
    srv.close()
    web.stop()


def get(url):
    with urllib.request.urlopen(url, timeout=10) as r:
        return r.status, r.headers.get("Content-Type"), r.read()


def test_server_serves_page_and_status_on_localhost_only(server):
    assert server.address[0] == "127.0.0.1"
    code, ctype, body = get(server.url)
    assert code == 200 and ctype.startswith("text/html") and b"stage.js" in body
    code, ctype, body = get(server.url + "status")
    assert ctype == "application/json" and strict(body.decode())["stage_device"] == "stage"
    with pytest.raises(urllib.error.HTTPError) as err:
        get(server.url + "nothing")
    assert err.value.code == 404


def test_token_is_required_on_another_address(pipeline):
    srv = StageServer(0, pipeline, None, "stage", host="127.0.0.1", token="s3cret")
    try:
        base = f"http://127.0.0.1:{srv.address[1]}/"
        with pytest.raises(urllib.error.HTTPError) as err:
            get(base + "status")
        assert err.value.code == 403
        with pytest.raises(urllib.error.HTTPError):
            get(base + "status?token=wrong")
        assert get(base + "status?token=s3cret")[0] == 200
        assert srv.url.endswith("?token=s3cret")
    finally:
        srv.close()


def test_websocket_pushes_state_and_takes_slider_moves(server):
    from websockets.sync.client import connect

    with connect(f"ws://127.0.0.1:{server.address[1]}/ws") as ws:
        assert strict(ws.recv(timeout=10))["type"] == "library"
        assert strict(ws.recv(timeout=10))["type"] == "status"
        ws.send(json.dumps({"type": "set", "control": "AU12", "value": 0.4}))
        ws.send(json.dumps({"type": "set", "control": "AU12", "value": "a lot"}))
        reply = strict(ws.recv(timeout=10))
        while reply["type"] == "status":  # pushed, not polled: status keeps coming
            reply = strict(ws.recv(timeout=10))
        assert reply == {"type": "error", "message": "set 'AU12': needs a value 0..1"}
        ws.send("not json")
        while (reply := strict(ws.recv(timeout=10)))["type"] == "status":
            pass
        assert reply["type"] == "error"
    assert [(e.device, e.control, e.value) for e in server.events] == [("stage", "AU12", 0.4)]


def test_editor_saves_the_face_as_an_au_with_a_backup(server, pipeline):
    path = pipeline.library_path
    before = path.read_text()
    edit = server.handle(json.dumps({"type": "edit", "au": 12}))
    assert edit["muscles"] == pipeline.resolver.library.aus[12].muscles
    pipeline.engine.handle(ControlEvent(1, "stage", "muscle:zygomatic_major_left", 0.3, 0.3))
    pipeline.engine.handle(ControlEvent(2, "stage", "jaw", 0.25, 0.25))
    saved = server.handle(json.dumps({"type": "save", "au": 12}))
    assert saved["type"] == "saved" and saved["muscles"] == {"zygomatic_major_left": pytest.approx(0.6)}
    assert saved["jaw"] == pytest.approx(1.0)
    assert Path(str(path) + ".bak").read_text() == before
    assert pipeline.resolver.library.aus[12].muscles == {"zygomatic_major_left": pytest.approx(0.6)}
    assert server.handle('{"type": "save", "au": 99}')["type"] == "error"  # not an AU number: nothing written


def test_editor_save_during_a_take_is_an_action_record_in_it(server, pipeline, tmp_path):
    import threading

    from fas_control.live import LiveSession
    from fas_control.logs import read_take

    web = open_device("web:", alias="stage")
    session = LiveSession(pipeline, {"stage": web}, fps=60, render=False, record_path=tmp_path / "take.jsonl")
    server.attach(session)
    thread = threading.Thread(target=session.run, daemon=True)
    thread.start()
    try:
        time.sleep(0.3)
        web.move("muscle:zygomatic_major_left", 0.3)
        time.sleep(0.2)
        assert server.handle(json.dumps({"type": "save", "au": 12}))["type"] == "saved"
        time.sleep(0.2)
    finally:
        session.stop_event.set()
        thread.join(20)
    actions = [r for r in read_take(tmp_path / "take.jsonl").records if r.get("type") == "action"]
    assert [(a["name"], a["params"]["slot"], a["params"]["source"]) for a in actions] == [("record_au", 12, "stage")]
    assert actions[0]["params"]["path"] == str(pipeline.library_path)


def test_learn_binds_the_next_moved_control(server, pipeline):
    reader = open_device("midi:NoSuchBox", alias="faders")
    assert server.handle(json.dumps({"type": "learn", "target": "AU4"})) == {"type": "learning", "target": "AU4"}
    assert server.handle(json.dumps({"type": "learn", "target": "AU999x"}))["type"] == "error"
    learned = []
    server.on_mapping = lambda: learned.append(True)
    server.tap(ControlEvent(1, "faders", "ch1.cc9", 10, 0.1), reader)   # first value: not a move yet
    server.tap(ControlEvent(2, "faders", "ch1.cc9", 90, 0.7), reader)
    assert learned and server.learning is None
    text = pipeline.mapping_file.read_text()
    assert 'control = "faders.ch1.cc9"' in text and 'target = "AU4"' in text
    server.tap(ControlEvent(3, "faders", "ch1.cc2", 127, 1.0), reader)  # not learning any more
    assert "ch1.cc2" not in pipeline.mapping_file.read_text()


def test_images_are_encoded_only_for_open_pages_and_rate_limited(server):
    import numpy as np
    from websockets.sync.client import connect

    image = np.zeros((64, 64, 3), np.uint8)
    server.write(0, 0, image)
    time.sleep(0.2)
    assert server._jpeg is None  # nobody is looking: nothing encoded
    with connect(f"ws://127.0.0.1:{server.address[1]}/ws") as ws:
        end = time.monotonic() + 5
        while not server.clients:
            assert time.monotonic() < end
            time.sleep(0.01)
        for k in range(200):  # a render loop far faster than max_fps
            server.write(k, k, image)
            time.sleep(0.002)
        end = time.monotonic() + 5
        while True:
            message = ws.recv(timeout=5)
            if isinstance(message, bytes):
                assert message[:2] == b"\xff\xd8"  # a JPEG
                break
            assert time.monotonic() < end
    assert 1 <= server.images_sent <= 0.6 * server.max_fps + 2  # ~0.6 s of frames at most max_fps


def test_listen_on_another_address_prints_a_token_and_requires_it(tmp_path):
    from tests.test_stage_browser import NO_DEVICES, Live

    live = Live(tmp_path, NO_DEVICES, None, "--listen", "127.0.0.2")
    try:
        assert live.url.startswith("http://127.0.0.2:") and "?token=" in live.url
        assert any("access token" in line for line in live.lines)
        with pytest.raises(urllib.error.HTTPError) as err:
            get(live.base + "status")
        assert err.value.code == 403
        err.value.close()
        assert live.status()["stage_device"] == "stage"  # with the token
    finally:
        assert live.stop() == 0, "".join(live.lines)
