"""Issue 12: takes as tracks, overdub over a played take with a simulated device, punch edges
without jumps, soft takeover from the played value, arm buttons, bit-exact channel takes."""
from __future__ import annotations

import numpy as np
import pytest

from fas_control.events import ControlEvent
from fas_control.errors import FasError
from fas_control.mapping import MappingEngine
from fas_control.mapping.config import parse_mapping
from fas_control.takes.layering import Layering, LayeredEngine, parse_window
from fas_control.takes.tracks import Track, state_channels, track_from_take, write_track_take

RESOLUTION = 2000
FPS = 30.0


def base_track(seconds=3.0, fps=FPS) -> Track:
    n = int(seconds * fps) + 1
    t = (np.arange(n) * 1e9 / fps).astype(np.int64)
    x = np.arange(n) / n
    return Track(fps, t, {"AU12": 0.2 + 0.0 * x, "AU1": x, "jaw": 4 * np.sin(x * 3) ** 2}, header={"resolution": RESOLUTION})


def test_channel_take_round_trip_is_bit_exact(tmp_path):
    track = base_track()
    path = write_track_take(tmp_path / "base.jsonl", track, origin_ns=10**12)
    back = track_from_take(path)
    assert np.array_equal(back.times_ns, track.times_ns)
    for name, values in track.channels.items():
        assert np.array_equal(back.channels[name], values), name  # exact, not close
    assert back.header["channels"]["AU12"]["from"] == "edit"


MAPPING = """
name = "unit"
[devices]
box = { spec = "sim:serial?protocol=text" }
[[binding]]
control = "box.a"
target = "AU12"
takeover = "TAKEOVER"
[[binding]]
control = "box.b"
target = "action:toggle_track"
slot = "AU12"
"""


def engine(takeover="jump", **layering):
    mapping = parse_mapping(MAPPING.replace("TAKEOVER", takeover), "<unit>")
    return LayeredEngine(MappingEngine(mapping), base_track(), Layering(**layering))


def run(eng, moves, seconds=3.0, step_ms=10, origin=10**9):
    """Tick every step_ms; moves {t_s: value of box.a}; returns [(t_s, AU12)]."""
    out = []
    for i in range(int(seconds * 1000 / step_ms) + 1):
        t = origin + i * step_ms * 1_000_000
        for at, v in moves.items():
            if abs(at * 1e9 - (t - origin)) < step_ms * 1e6 / 2:
                eng.handle(ControlEvent(t, "box", "a", v, v))
        eng.tick(t)
        out.append(((t - origin) / 1e9, state_channels(eng.state)["AU12"]))
    return out


def test_punch_replaces_only_inside_the_window_with_crossfades():
    eng = engine(armed=["AU12"], punch=(1.0, 2.0), fade_s=0.1)
    values = run(eng, {0.0: 0.9})
    at = dict(values)
    assert at[0.5] == 0.2 and at[2.5] == 0.2            # outside: the played take
    assert at[1.5] == 0.9                               # inside: the live fader
    assert 0.2 < at[1.05] < 0.9 and 0.2 < at[1.95] < 0.9  # the edges fade
    steps = np.abs(np.diff([v for _, v in values]))
    assert steps.max() <= 0.7 * 0.01 / 0.1 + 1e-9      # no jump: at most the fade's slope per tick


def test_without_crossfade_the_punch_edge_jumps():  # the check above can fail
    eng = engine(armed=["AU12"], punch=(1.0, 2.0), fade_s=0.0)
    steps = np.abs(np.diff([v for _, v in run(eng, {0.0: 0.9})]))
    assert steps.max() == pytest.approx(0.7)


def test_soft_takeover_picks_up_from_the_played_value():
    eng = engine("pickup", armed=["AU12"], punch=(1.0, 2.0), fade_s=0.1)
    at = dict(run(eng, {0.0: 0.9, 1.2: 0.8, 1.4: 0.19, 1.6: 0.5}))
    assert at[1.3] == 0.2   # the fader is away from the take's 0.2: the value holds
    assert at[1.7] == 0.5   # it crossed 0.2 at 1.4: from then on it drives
    eng = engine("jump", armed=["AU12"], punch=(1.0, 2.0))
    assert dict(run(eng, {0.0: 0.9, 1.2: 0.8}))[1.3] == 0.8


def test_an_arm_button_fades_the_channel_in_and_out():
    mapping = parse_mapping(MAPPING.replace("TAKEOVER", "jump"), "<unit>")
    eng = LayeredEngine(MappingEngine(mapping), base_track(), Layering([]))
    origin = 10**9
    out = {}
    for i in range(301):
        t = origin + i * 10_000_000
        s = i / 100
        if i == 0:
            eng.handle(ControlEvent(t, "box", "a", 0.6, 0.6))
        if i in (100, 200):  # press (arm), press again (disarm)
            eng.handle(ControlEvent(t, "box", "b", 1, 1.0))
        if i in (101, 201):
            eng.handle(ControlEvent(t, "box", "b", 0, 0.0))
        eng.tick(t)
        out[round(s, 2)] = state_channels(eng.state)["AU12"]
    assert out[0.5] == 0.2 and out[1.5] == 0.6 and out[2.5] == 0.2
    assert np.abs(np.diff(list(out.values()))).max() < 0.1


def test_arming_a_target_the_mapping_does_not_drive_is_one_clear_error():
    with pytest.raises(FasError, match="--arm AU9: not a target of the live mapping"):
        engine(armed=["AU9"])
    with pytest.raises(FasError, match="--punch 3:2"):
        parse_window("3:2")


LIVE_MAPPING = """
name = "overdub"
face = "default"
[devices]
pots = { spec = "sim:serial?protocol=text&script=demo", profile = "arduino-six-pots" }
[[binding]]
control = "pots.pot1"
target = "AU12"
[[binding]]
control = "pots.pot2"
target = "jaw"
"""


def test_overdub_with_a_simulated_box_writes_a_complete_take_that_replays_exactly(tmp_path):
    from fas_control.commands import live as live_command
    from fas_control.live import LiveSession
    from fas_control.live.setup import device_specs, open_readers
    from fas_control.logs import read_source
    from fas_control.pipeline import Pipeline
    from fas_control.takes.live_layers import LivePlan
    import argparse
    import hashlib

    base = write_track_take(tmp_path / "base.jsonl", base_track(2.0), origin_ns=10**12)
    before = hashlib.sha256(base.read_bytes()).hexdigest()
    mapping = tmp_path / "map.toml"
    mapping.write_text(LIVE_MAPPING)
    p = argparse.ArgumentParser()
    live_command.add_arguments(p)
    args = p.parse_args(["--mapping", str(mapping), "--play", str(base), "--arm", "AU12",
                         "--record", str(tmp_path / "new.jsonl"), "--headless"])
    pipeline = Pipeline.build("default", mapping_path=mapping, resolution=RESOLUTION)
    plan = LivePlan(args, pipeline)
    shown = {}  # frame time -> channels as the live loop showed them
    session = LiveSession(pipeline, open_readers(device_specs(pipeline.mapping, {})), fps=FPS,
                          record_path=plan.pass_log(), size=(64, 64),
                          header={"mapping": str(mapping), "face": "default", "resolution": RESOLUTION},
                          frame_taps=[lambda k, t, v: shown.__setitem__(t, state_channels(pipeline.state))])
    summary = session.run(duration_s=plan.seconds(None))
    new, = plan.finish(summary.logs[-1], say=lambda line: None)

    assert hashlib.sha256(base.read_bytes()).hexdigest() == before  # TAKE never modified
    track = track_from_take(new)
    origin = read_source(new).start_ns
    assert len(track.times_ns) == len(shown) > 20
    played = base_track(2.0)
    for i, t in enumerate(track.times_ns.tolist()):
        assert {n: float(track.channels[n][i]) for n in shown[origin + t]} == shown[origin + t]
        assert track.channels["AU1"][i] == played.value("AU1", t)   # unarmed: the take's
        assert track.channels["jaw"][i] == played.value("jaw", t)   # (the box's jaw pot is not armed)
    assert len(set(track.channels["AU12"].tolist())) > 5  # armed: the box's moving pot1
    sources = read_source(new).header["channels"]
    assert sources["AU12"]["from"] == "live" and sources["jaw"]["from"] == "take"
    assert sources["jaw"]["take"] == str(base) and sources["AU12"]["pass"].endswith(".performance.jsonl")

    assert_replays_identically(new, len(shown) - 1)


def test_live_with_a_soundtrack_records_it_and_the_layered_take_keeps_it(tmp_path, capsys):
    import soundfile

    from fas_control.cli import main
    from fas_control.logs import read_source

    wav = tmp_path / "song.wav"
    soundfile.write(str(wav), np.zeros(24000, np.float32), 48000)
    base = write_track_take(tmp_path / "base.jsonl", base_track(1.0), origin_ns=10**12)
    mapping = tmp_path / "map.toml"
    mapping.write_text(LIVE_MAPPING)
    assert main(["live", "--mapping", str(mapping), "--play", str(base), "--arm", "AU12,jaw", "--audio", str(wav),
                 "--punch", "0.3:0.7", "--record", str(tmp_path / "new.jsonl"), "--headless", "--quiet",
                 "--fps", "30", "--resolution", "2000"]) == 0
    err = capsys.readouterr().err
    assert "clock-only" in err or "sound card" in err
    header = read_source(tmp_path / "new.jsonl").header
    assert header["audio"]["path"] == str(wav) and header["audio"]["offset_s"] == 0.0
    assert header["layers"]["punch"] == [0.3, 0.7] and header["channels"]["jaw"]["punch"] == [0.3, 0.7]
    assert header["channels"]["AU1"]["from"] == "take"


def test_the_played_take_starts_where_the_first_sample_is_heard():
    """Frame times are on the soundtrack's clock (audio/timeline.py); lead_s (a card's latency, negative)
    says which take time the first frame shows, and a loop wraps only past its end."""
    eng = engine(armed=["AU12"], lead_s=-0.02)
    origin = 10**9
    eng.tick(origin)
    eng.tick(origin + 100_000_000)
    assert eng.position(origin) == -20_000_000 and eng.position(origin + 100_000_000) == 80_000_000
    played = base_track()
    assert state_channels(eng.state)["AU1"] == played.value("AU1", 80_000_000)
    looped = engine(armed=["AU12"], loop=(1.0, 2.0), lead_s=-0.02)
    looped.tick(origin)
    assert looped.position(origin) == 980_000_000 and looped.pass_index(origin) == 0  # before A is heard
    assert looped.position(origin + 1_020_000_000) == 1_000_000_000 and looped.pass_index(origin + 1_020_000_000) == 2


def test_punch_or_loop_without_a_played_take_is_one_clear_error(tmp_path, capsys):
    from fas_control.cli import main

    mapping = tmp_path / "map.toml"
    mapping.write_text(LIVE_MAPPING)
    assert main(["live", "--mapping", str(mapping), "--loop", "1:2", "--headless", "--seconds", "0.1"]) == 2
    assert capsys.readouterr().err.strip().endswith("--loop: needs --play TAKE (the take whose section is "
                                                     "replaced or repeated)")


def assert_replays_identically(path, min_frames):
    """Two replays of the take at `path` give the same vertices, frame for frame."""
    from fas_control.logs import read_source
    from fas_control.logs.replay import build_pipeline, replay_frames

    def replay():
        take = read_source(path)
        pipe, _ = build_pipeline(take)
        return [v.copy() for _, _, v in replay_frames(take, pipe, FPS)]
    first, second = replay(), replay()
    assert len(first) >= min_frames and all(np.array_equal(a, b) for a, b in zip(first, second))
