"""`osc:PORT` input: real UDP OSC messages (python-osc) become control events; the OSC output feeds it."""
from __future__ import annotations

import math
import queue
import time
from pathlib import Path

import pytest
from pythonosc.udp_client import SimpleUDPClient

from fas_control.devices import open_device
from fas_control.errors import FasError

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def osc_in():
    reader = open_device("osc:127.0.0.1:0", alias="touch")
    events: queue.Queue = queue.Queue()
    reader.start(events.put)
    end = time.monotonic() + 10
    while reader.status().state != "connected":
        assert time.monotonic() < end, reader.status()
        time.sleep(0.01)
    yield reader, events
    reader.stop()


def take(events, n, timeout=5.0):
    out = []
    end = time.monotonic() + timeout
    while len(out) < n:
        out.append(events.get(timeout=max(0.01, end - time.monotonic())))
    return out


def test_messages_become_events(osc_in):
    reader, events = osc_in
    assert reader.status().detail == f"listening on UDP 127.0.0.1:{reader.port}"
    client = SimpleUDPClient("127.0.0.1", reader.port)
    client.send_message("/1/fader3", 0.625)
    client.send_message("/1/toggle1", 1)
    a, b = take(events, 2)
    assert (a.device, a.control, a.value, a.raw) == ("touch", "1/fader3", 0.625, pytest.approx(0.625))
    assert (b.control, b.value) == ("1/toggle1", 1.0)


def test_a_message_without_a_number_is_counted_not_delivered(osc_in):
    reader, events = osc_in
    client = SimpleUDPClient("127.0.0.1", reader.port)
    client.send_message("/1/label", "hello")
    client.send_message("/1/fader1", float("nan"))
    client.send_message("/1/fader1", 0.5)
    (event,) = take(events, 1)
    assert event.value == 0.5
    assert reader.status().counters == {"no_number": 2}


def test_min_max_rescale():
    reader = open_device("osc:127.0.0.1:0?min=0&max=127", alias="box")
    got = []
    reader._emit = got.append
    reader._handle("/cc", 63.5)
    assert (got[0].control, got[0].raw, got[0].value) == ("cc", 63.5, 0.5)
    with pytest.raises(FasError, match="min= and max="):
        open_device("osc:0?min=1&max=1")
    with pytest.raises(FasError, match="expected PORT"):
        open_device("osc:nope")


def test_a_busy_port_is_a_reason_not_a_crash(osc_in):
    reader, _ = osc_in
    second = open_device(f"osc:127.0.0.1:{reader.port}", alias="again")
    second.start(lambda e: None)
    end = time.monotonic() + 5
    while second.status().state != "lost":
        assert time.monotonic() < end
        time.sleep(0.01)
    assert "cannot listen on UDP" in second.status().detail
    second.stop()


def test_osc_output_round_trip_into_osc_input(osc_in):
    """AU, muscle and jaw state out as OSC (the `osc:` sink), read back by the `osc:` input."""
    from fas_control.outputs import Frame, open_output
    from fas_control.state import FaceState

    reader, events = osc_in
    sink = open_output(f"osc:127.0.0.1:{reader.port}")
    sink.write_frame(Frame(7, 0, FaceState(aus={"12": 0.5}), {"zygomatic_major_left": 0.75}, jaw=1.25))
    got = {e.control: e.value for e in take(events, 4)}
    assert got == {"fas/frame": 7.0, "fas/au/12": 0.5, "fas/muscle/zygomatic_major_left": 0.75, "fas/jaw": 1.25}
    sink.close()


def test_shipped_touchosc_mapping_drives_the_face():
    from fas_control.events import ControlEvent
    from fas_control.pipeline import Pipeline

    pipeline = Pipeline.build("default", mapping_path=ROOT / "configs" / "mappings" / "touchosc-simple.toml")
    actions = pipeline.feed_frame([ControlEvent(1, "touch", "1/fader3", 0.8, 0.8),
                                   ControlEvent(2, "touch", "1/toggle1", 1, 1.0)])
    assert math.isclose(pipeline.state.aus["12"], 0.8)
    assert [a.name for a in actions] == ["record_start"]
