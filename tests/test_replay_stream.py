"""Replay and export stream (issue 15.4): memory does not grow with the take, and --to stops
reading at its time instead of reading the rest of the log."""
from __future__ import annotations

import tracemalloc

import numpy as np

from fas_control.events import ControlEvent
from fas_control.logs import TakeWriter, make_header, open_take, read_take
from fas_control.logs.replay import frame_count, replay_frames, state_frames

NS = 1_000_000_000


class CountingPipeline:
    """Stands in for Pipeline: counts what it is fed, keeps nothing."""

    def __init__(self):
        self.fed = 0

    def feed(self, event):
        self.fed += 1
        return []

    def continuous(self, device, control):
        return False

    def tick(self, t_ns):
        pass

    def vertices(self):
        return np.zeros((1, 3))

    @property
    def state(self):
        return self

    def copy(self):
        return self.fed


def write_long_take(path, seconds=100, rate=1000):
    with TakeWriter(path, make_header(start_ns=0, fps=30.0)) as writer:
        for i in range(seconds * rate):
            writer.write(ControlEvent(i * NS // rate, "box", f"pot{i % 6}", i % 1024, (i % 1024) / 1023))
        writer.write_record("end", t_ns=seconds * NS)
    with open(path, "ab") as fh:  # a damaged record at the very end
        fh.write(b'{"type":"event", this is not json}\n')
    return path


def test_replay_streams_in_constant_memory(tmp_path):
    path = write_long_take(tmp_path / "long.jsonl")
    size = path.stat().st_size
    tracemalloc.start()
    take = open_take(path)
    pipeline = CountingPipeline()
    frames = sum(1 for _ in replay_frames(take, pipeline, 30.0, exact=False))
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert pipeline.fed == 100_000 and frames == 3001
    assert peak < size / 4, (peak, size)  # read whole, the take takes several times the file
    assert any("corrupted record skipped" in p for p in take.problems)


def test_to_stops_reading_at_its_time(tmp_path):
    path = write_long_take(tmp_path / "long.jsonl")
    take = open_take(path)
    pipeline = CountingPipeline()
    frames = list(replay_frames(take, pipeline, 30.0, to_s=2, exact=False))
    assert len(frames) == 61 and pipeline.fed == 2001
    assert not take.problems  # the damaged record at the end was never read
    assert frame_count(take, 30.0, to_s=2, exact=False) == 61
    states = list(state_frames(take, CountingPipeline(), 30.0, from_s=1, to_s=2))
    assert [k for k, _, _ in states] == list(range(30, 61))


def test_a_streamed_take_replays_like_one_read_whole(tmp_path):
    path = write_long_take(tmp_path / "long.jsonl", seconds=3)
    whole, streamed = CountingPipeline(), CountingPipeline()
    a = [(k, t) for k, t, _ in replay_frames(read_take(path), whole, 30.0, from_s=0.5, exact=False)]
    b = [(k, t) for k, t, _ in replay_frames(open_take(path), streamed, 30.0, from_s=0.5, exact=False)]
    assert a == b and whole.fed == streamed.fed == 3000
    assert open_take(path).end_ns == read_take(path).end_ns
