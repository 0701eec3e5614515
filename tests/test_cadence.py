"""live/cadence.py: when a steady stream's next event is due, and when the frame loop should not wait."""
from __future__ import annotations

import math

import pytest

from fas_control.live.cadence import BURST_NS, SLACK, InputCadence

MS = 1_000_000
PERIOD = 1e9 / 60.0


def stream(interval_ms: float, n: int, start_ms: float = 0.0) -> InputCadence:
    cadence = InputCadence(PERIOD)
    for i in range(n):
        cadence.arrived(int((start_ms + i * interval_ms) * MS))
    return cadence


def test_a_fader_at_100_hz_is_due_one_interval_later():
    cadence = stream(10.0, 9)
    last = 80 * MS
    assert cadence.next_due(last + 2 * MS) == last + int(SLACK * 10 * MS)
    assert cadence.arrivals == 9


@pytest.mark.parametrize("interval_ms", [20.0, 17.0, 3.0])  # slower than frames; much faster than frames
def test_no_wait_outside_a_quarter_to_one_frame_period(interval_ms):
    cadence = stream(interval_ms, 9)
    assert cadence.next_due(int(8 * interval_ms * MS)) is None


def test_no_wait_before_a_stream_or_after_it_stops():
    assert stream(10.0, 3).next_due(21 * MS) is None  # an onset: too few arrivals to call it a stream
    cadence = stream(10.0, 9)
    assert cadence.next_due(80 * MS + int(2 * PERIOD) + 1) is None  # the fader stopped two frames ago


def test_one_packet_of_several_controls_is_one_arrival():
    cadence = InputCadence(PERIOD)
    for i in range(6):
        for control in range(6):  # six pots in one packet, a few microseconds apart
            cadence.arrived(i * 10 * MS + control * 5_000)
    assert cadence.arrivals == 6
    assert cadence.next_due(50 * MS) == 50 * MS + int(SLACK * 10 * MS)
    assert 5_000 * 6 < BURST_NS


def test_the_interval_is_the_median_so_one_late_packet_does_not_move_it():
    cadence = InputCadence(PERIOD)
    times = [0, 10, 20, 30, 45, 50, 60, 70, 80]  # one packet 5 ms late, the next on time
    for t in times:
        cadence.arrived(t * MS)
    assert cadence.next_due(81 * MS) == 80 * MS + int(SLACK * 10 * MS)


def test_the_live_loop_waits_for_a_streams_next_event_and_keeps_its_frame_rate(tmp_path):
    """A box sending every 10 ms at 60 fps: frames wait in their slot for the stream's next event
    (cadence_holds), and never run above 60 fps (one frame a slot)."""
    from fas_control.live import LiveSession
    from fas_control.pipeline import Pipeline
    from tests.steady_reader import SteadyReader

    (tmp_path / "m.toml").write_text('[devices]\nbox = "sim:serial?protocol=text&script=idle"\n'
                                     '[[binding]]\ncontrol = "box.pot0"\ntarget = "AU12"\n')
    pipeline = Pipeline.build("default", mapping_path=tmp_path / "m.toml", resolution=1000)
    times = []
    session = LiveSession(pipeline, {"box": SteadyReader(period=0.010)}, fps=60, render=False,
                          frame_taps=[lambda k, t, v: times.append(t)])
    session.run(duration_s=2.0)
    assert session.cadence_holds > 10
    span_s = (times[-1] - times[0]) / 1e9
    assert len(times) - 1 <= 60 * span_s + 1, (len(times), span_s)
    slots = [math.ceil((t - session._t0) * 60 / 1e9 - 1e-6) for t in times]  # the slot (k-1, k] of each frame
    assert len(slots) == len(set(slots)), sorted(s for s in set(slots) if slots.count(s) > 1)
