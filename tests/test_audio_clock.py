"""Issue 12.4: under `live --audio` every take follows the soundtrack's clock, not the monotonic one.
A test sink (an AudioSink like the sound card's) runs its clock 3 % fast and hears its first sample
20 ms after the start: the recorded stamps, the played take's position and the loop's wraps follow
that clock exactly, and the layered take still holds what the live loop showed."""
from __future__ import annotations

import argparse

import numpy as np
import soundfile

from fas_control.audio.player import AudioSink, wrap_ns
from fas_control.audio.soundtrack import Soundtrack
from fas_control.logs import read_source
from fas_control.pipeline import FrameMark
from fas_control.takes.tracks import state_channels, track_from_take, write_track_take

from .test_takes_layers import FPS, LIVE_MAPPING, RESOLUTION, assert_replays_identically, base_track

FAST = 1.03        # the sink's clock against the monotonic clock
LATENCY_S = 0.02   # its first sample is heard this long after the start


class DriftingSink(AudioSink):
    """A sound card whose clock runs FAST times the monotonic clock, LATENCY_S late."""

    name = "drifting test card"
    latency_s = LATENCY_S

    def __init__(self, soundtrack):
        super().__init__(soundtrack)
        self.asked: dict[int, int] = {}  # monotonic time -> elapsed it answered
        self._start = 0

    def _begin(self, start_ns: int) -> None:
        self._start = start_ns

    def elapsed_ns(self, t_ns: int) -> int:
        elapsed = int((t_ns - self._start) * FAST) - int(LATENCY_S * 1e9)
        self.asked[t_ns] = elapsed
        return elapsed


def live_args(tmp_path, *extra):
    from fas_control.commands import live as live_command

    mapping = tmp_path / "map.toml"
    mapping.write_text(LIVE_MAPPING)
    wav = tmp_path / "song.wav"
    soundfile.write(str(wav), np.zeros(48000 * 3, np.float32), 48000)
    p = argparse.ArgumentParser()
    live_command.add_arguments(p)
    return p.parse_args(["--mapping", str(mapping), "--audio", str(wav), "--headless", *extra]), mapping, wav


def run_live(args, mapping, seconds, plan=None, taps=()):
    """The live command's own pieces (LivePlan, open_soundtrack, LiveSession) with the drifting sink."""
    from fas_control.live import LiveSession
    from fas_control.live.setup import device_specs, open_readers
    from fas_control.pipeline import Pipeline
    from fas_control.takes.live_layers import LivePlan, open_soundtrack

    pipeline = Pipeline.build("default", mapping_path=mapping, resolution=RESOLUTION)
    plan = LivePlan(args, pipeline) if args.play else None
    header = {"mapping": str(mapping), "face": "default", "resolution": RESOLUTION}
    sink = DriftingSink(Soundtrack.load(args.audio))
    timeline = open_soundtrack(args, header, plan, sink=sink)
    frames = {}  # k -> monotonic deadline
    session = LiveSession(pipeline, open_readers(device_specs(pipeline.mapping, {})), fps=FPS,
                          record_path=plan.pass_log() if plan else args.record, size=(64, 64), header=header,
                          timeline=timeline,
                          frame_taps=[lambda k, t, v: frames.__setitem__(k, t), *[tap(pipeline) for tap in taps]])
    try:
        summary = session.run(duration_s=seconds)
    finally:
        timeline.stop()
    return summary, sink, timeline, frames, plan


def test_a_plain_take_is_stamped_on_the_soundtrack_clock(tmp_path):
    args, mapping, _ = live_args(tmp_path, "--record", str(tmp_path / "plain.jsonl"))
    summary, sink, timeline, frames, _ = run_live(args, mapping, 1.5)
    t0 = timeline.origin_ns
    take = read_source(summary.logs[-1])
    assert take.header["audio"]["offset_s"] == -LATENCY_S and take.header["audio"]["clock"] == sink.name
    marks = [m for m in take.marked_items() if isinstance(m, FrameMark)]
    assert len(marks) > 30
    for m in marks:  # each frame: the sink's time at its deadline (plus the latency, so frame 0 is ~t0)
        assert m.t_ns == t0 + sink.asked[frames[m.k]] + int(LATENCY_S * 1e9)
    last = marks[-1]
    assert (last.t_ns - t0) - (frames[last.k] - t0) > 0.02 * (frames[last.k] - t0)  # not the monotonic clock
    stamps = {t0 + e + int(LATENCY_S * 1e9) for e in sink.asked.values()}
    events = list(take.iter_events())
    assert len(events) > 10 and all(e.t_ns in stamps for e in events)  # every event on the sink's clock too


def test_loop_passes_wrap_with_the_soundtrack_and_keep_its_clock(tmp_path):
    base = write_track_take(tmp_path / "base.jsonl", base_track(2.0), origin_ns=10**12)
    args, mapping, _ = live_args(tmp_path, "--play", str(base), "--arm", "AU12", "--loop", "0.5:1.0",
                                 "--record", str(tmp_path / "loop.jsonl"))
    shown = {}  # k -> (take position, pass) as the live loop showed it

    def tap(pipeline):
        eng = pipeline.engine
        return lambda k, t, v: shown.__setitem__(k, (eng.position(eng.t_ns), eng.pass_index(eng.t_ns)))

    summary, sink, timeline, frames, plan = run_live(args, mapping, 1.8, taps=[tap])
    assert sink.loop == (0.5, 1.0) and sink.at_s == 0.5
    heard = [wrap_ns(500_000_000 + sink.asked[frames[k]], sink.loop) for k in sorted(frames)]  # the sink's answers
    positions = [shown[k][0] for k in sorted(shown)]
    assert positions == heard  # the take shown is where the soundtrack is heard, frame by frame
    wraps = sum(1 for a, b in zip(positions, positions[1:]) if b < a)
    assert wraps == sum(1 for a, b in zip(heard, heard[1:]) if b < a) >= 2  # in step with the audio's restarts
    passes = [p for _, p in (shown[k] for k in sorted(shown))]
    assert passes[0] == 0 and max(passes) == wraps + 1  # before the loop is heard, then one pass per wrap
    monotonic = [(frames[k] - timeline.origin_ns) for k in sorted(frames)]
    assert (heard[-1] - 500_000_000) % 500_000_000 != monotonic[-1] % 500_000_000  # the drift shows
    written = plan.finish(summary.logs[-1], say=lambda line: None)
    pass_one = track_from_take(written[0])
    want = sorted(pos for pos, p in shown.values() if p == 1)  # pass 1's frames, on the played take's time
    inside = (pass_one.times_ns >= want[0]) & (pass_one.times_ns <= want[-1])
    assert pass_one.times_ns[inside].tolist() == want and len(want) > 10
    audio = read_source(written[0]).header["audio"]
    assert audio["offset_s"] == 0.0 and "loop" not in audio  # a pass lies on the played take's timeline


def test_an_overdub_on_a_drifting_clock_holds_what_the_live_loop_showed(tmp_path):

    base = write_track_take(tmp_path / "base.jsonl", base_track(1.5), origin_ns=10**12)
    args, mapping, _ = live_args(tmp_path, "--play", str(base), "--arm", "AU12",
                                 "--record", str(tmp_path / "new.jsonl"))
    shown = {}

    def tap(pipeline):
        return lambda k, t, v: shown.__setitem__(k, state_channels(pipeline.state))

    summary, sink, timeline, frames, plan = run_live(args, mapping, 1.2, taps=[tap])
    new, = plan.finish(summary.logs[-1], say=lambda line: None)
    track = track_from_take(new)
    assert len(track.times_ns) == len(shown) > 20
    for i, k in enumerate(track.ks.tolist()):
        assert {n: float(track.channels[n][i]) for n in shown[k]} == shown[k]
    played = base_track(1.5)
    last = len(track.times_ns) - 1
    position = sink.asked[frames[int(track.ks[last])]]  # the take's time where the sound was heard
    assert track.channels["AU1"][last] == played.value("AU1", position)
    assert read_source(new).header["audio"]["offset_s"] == -LATENCY_S

    assert_replays_identically(new, len(shown) - 1)


class PortAudioStream:
    """An OutputStream as PortAudio runs one (the device side, simulated): a stream clock, and a
    callback per block saying at which stream time its first sample reaches the DAC."""

    latency = 0.01

    def __init__(self, samplerate, channels, dtype, callback):
        self.rate, self.channels, self.callback = samplerate, channels, callback
        self.time = 50.0
        self.blocks = []

    def start(self):
        pass

    def stop(self):
        pass

    def close(self):
        pass

    def play_block(self, frames, dac_time):
        from types import SimpleNamespace

        out = np.full((frames, self.channels), 9.0, np.float32)
        self.callback(out, frames, SimpleNamespace(outputBufferDacTime=dac_time), None)
        self.blocks.append(out.copy())


def test_the_sound_card_sink_counts_the_cards_frames_and_loops_the_samples(tmp_path):
    import time

    from fas_control.audio.player import SoundCardSink

    rate = 48000
    samples = (np.arange(rate, dtype=np.float32) / rate)  # sample i holds i / rate: where it came from
    soundfile.write(str(tmp_path / "ramp.wav"), samples, rate, subtype="FLOAT")
    sink = SoundCardSink(Soundtrack.load(tmp_path / "ramp.wav"), stream_factory=PortAudioStream)
    sink.prepare()
    assert sink.latency_s == 0.01
    sink.start(at_s=0.5, loop=(0.5, 0.6))
    stream = sink._stream
    card = 1.0 / 1.01  # the card's clock: 480 frames take 9.9 ms of stream time (1 % fast)
    for i in range(25):
        stream.play_block(480, 50.01 + i * 0.01 * card)
    played = np.concatenate(stream.blocks)[:, 0]
    index = 24000 + np.arange(len(played))
    index = np.where(index < 28800, index, 24000 + (index - 24000) % 4800)  # restarts at A = 0.5 s
    assert np.array_equal(played, samples[index])
    stream.time = 50.01 + 24 * 0.01 * card + 0.002  # 2 ms into the last block's sound
    elapsed = sink.elapsed_ns(time.monotonic_ns())
    assert abs(elapsed - (24 * 480 / rate + 0.002) * 1e9) < 1e6  # the frames heard, not the stream seconds
    assert abs(sink.position_ns(time.monotonic_ns()) - (0.5 + (0.242 % 0.1)) * 1e9) < 1e6
