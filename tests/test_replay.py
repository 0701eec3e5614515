"""Replay: frame k is a function of the events up to its time; two replays are bit-identical; a
recorded take replays to the face the live loop computed; the command renders offline."""
from __future__ import annotations

import time

import numpy as np
import pytest

from fas_control.errors import FasError
from fas_control.events import ControlEvent
from fas_control.logs import TakeWriter, make_header, read_take
from fas_control.logs.reader import Take
from fas_control.logs.replay import (au_mapping, build_pipeline, frame_count, frame_origin,
                                     mapping_for_take, replay_frames, replay_window)

NS = 1_000_000_000


class CountingPipeline:
    """Stands in for Pipeline: its 'vertices' record how many events it has been fed."""

    def __init__(self):
        self.fed: list[ControlEvent] = []

    def feed(self, event):
        self.fed.append(event)
        return []

    def continuous(self, device, control):
        return False  # no coalescing: every event is counted

    def tick(self, t_ns):
        pass

    def vertices(self):
        return np.array([[len(self.fed), sum(e.value for e in self.fed), 0.0]])


def _take(events, start_ns=0, records=(), **header):
    return Take(make_header(start_ns=start_ns, **header), list(events), list(records), [], None)


def _steady_events(seconds=2.0, rate=97.0, start_ns=0):
    n = int(seconds * rate)
    return [ControlEvent(start_ns + int(i * NS / rate), "box", "x", i, (i % 50) / 50) for i in range(n)]


def test_frame_k_holds_exactly_the_events_up_to_its_time():
    events = _steady_events()
    take = _take(events, records=[{"type": "end", "t_ns": 2 * NS}])
    frames = list(replay_frames(take, CountingPipeline(), 30.0))
    assert len(frames) == 61 and frames[-1][1] == 2 * NS
    for k, t, v in frames:
        assert t == (k * NS) // 30
        assert v[0, 0] == sum(e.t_ns <= t for e in events)


def test_from_to_and_speed_window():
    events = _steady_events()
    take = _take(events, records=[{"type": "end", "t_ns": 2 * NS}])
    normal = {t: v for _, t, v in replay_frames(take, CountingPipeline(), 30.0)}
    window = list(replay_frames(take, CountingPipeline(), 30.0, from_s=0.5, to_s=1.5))
    assert window[0][1] == NS // 2 and window[-1][1] == 3 * NS // 2
    assert all(np.array_equal(v, normal[t]) for _, t, v in window)  # the face at T needs the events before T
    fast = list(replay_frames(take, CountingPipeline(), 30.0, speed=2))
    assert len(fast) == 31
    for k, t, v in fast:  # frame k at 2x shows the take at 2k/30 s
        assert np.array_equal(v, normal[(2 * k * NS) // 30])
    assert frame_count(take, 30.0, 0.5, 1.5) == len(window)
    assert frame_count(take, 30.0, speed=2) == len(fast)
    with pytest.raises(FasError, match="--speed"):
        replay_window(take, 30.0, speed=0)
    with pytest.raises(FasError, match="--from 9"):
        replay_window(take, 30.0, from_s=9)


def test_frames_fall_on_the_live_loops_deadlines():
    start = 10 * NS
    take = _take(_steady_events(start_ns=start), start_ns=start - 5_000_000, fps=60.0,
                 records=[{"type": "start", "t_ns": start, "fps": 60.0}])
    assert frame_origin(take, 60.0) == start
    assert frame_origin(take, 30.0) == start - 5_000_000  # another frame rate: the grid starts at the take


def test_mapping_comes_from_the_option_or_the_copy_in_the_log(tmp_path):
    mapping = tmp_path / "m.toml"
    mapping.write_text("name = 'a'\n")
    take = _take([ControlEvent(1, "box", "x", 1, 1.0)], mapping=str(mapping))
    assert mapping_for_take(take, tmp_path / "other.toml")[0] == tmp_path / "other.toml"
    mapping.write_text("name = 'changed'\n")
    path, notes = mapping_for_take(take)  # the recorded path is never opened: the copy is used
    assert path != mapping and path.read_text() == "name = 'a'\n"
    path.unlink()
    with pytest.raises(FasError, match="records no mapping; give --mapping"):
        mapping_for_take(_take([ControlEvent(1, "box", "x", 1, 1.0)]))
    au_take = _take([ControlEvent(1, "openface", "AU12", 2.5, 0.5), ControlEvent(1, "openface", "AU45", 1, 0.2)],
                    devices={"openface": "openface:x.csv"})
    assert mapping_for_take(au_take) == (None, [])
    mapping = au_mapping(au_take, known_aus={12})
    assert [(b.device, b.control, b.target.kind, b.target.name) for b in mapping.bindings] == [
        ("openface", "AU12", "au", "12")]


# --- through the real pipeline --------------------------------------------------------------
@pytest.fixture(scope="module")
def face_spec(waters_dir):
    """The default face when its rig ships, else the Waters geoface."""
    from fas_control.pipeline import Pipeline

    try:
        Pipeline.build("default", resolution=300)
        return "default"
    except FasError:
        return f"waters:{waters_dir}"


def _mapping_file(tmp_path, face_spec, device="box"):
    from fas_control.pipeline import Pipeline

    muscles = Pipeline.build(face_spec, resolution=300).deformer.muscle_names
    path = tmp_path / "replay-test.toml"
    path.write_text(f'[devices]\n{device} = {{ spec = "sim:hid?script=demo" }}\n\n'
                    f'[[binding]]\ncontrol = "{device}.x"\ntarget = "muscle:{muscles[0]}"\n\n'
                    f'[[binding]]\ncontrol = "{device}.y"\ntarget = "muscle:{muscles[-1]}"\n\n'
                    f'[[binding]]\ncontrol = "{device}.z"\ntarget = "jaw"\n')
    return path


def _recorded_take(tmp_path, face_spec, seconds=1.0):
    events = []
    for i in range(int(seconds * 200)):
        t = 1_000 * NS + i * 5_000_000
        events += [ControlEvent(t, "box", "x", i, 0.5 + 0.5 * np.sin(i / 9)),
                   ControlEvent(t + 1, "box", "y", i, 0.5 + 0.5 * np.cos(i / 13)),
                   ControlEvent(t + 2, "box", "z", i, (i % 40) / 40)]
    mapping = _mapping_file(tmp_path, face_spec)
    with TakeWriter(tmp_path / "take.jsonl", make_header(mapping_path=mapping, face=face_spec, resolution=300,
                                                         start_ns=events[0].t_ns)) as w:
        for e in events:
            w.write(e)
        w.write_record("end", t_ns=events[-1].t_ns)
    return tmp_path / "take.jsonl", events


def test_two_replays_are_bit_identical(tmp_path, face_spec):
    path, _ = _recorded_take(tmp_path, face_spec)
    runs = []
    for _ in range(2):
        take = read_take(path)
        pipeline, _ = build_pipeline(take)
        runs.append([(k, t, v.copy()) for k, t, v in replay_frames(take, pipeline, 30.0)])
    assert len(runs[0]) == len(runs[1]) >= 30
    for (k1, t1, v1), (k2, t2, v2) in zip(*runs):
        assert (k1, t1) == (k2, t2) and v1.tobytes() == v2.tobytes()
    assert len({v.tobytes() for _, _, v in runs[0]}) > 10  # the face moved: the comparison means something


def test_round_trip_with_a_simulated_device(tmp_path, face_spec):
    from fas_control.devices import open_device
    from fas_control.logs.replay import build_pipeline
    from fas_control.pipeline import frames

    mapping = _mapping_file(tmp_path, face_spec)
    reader = open_device("sim:hid?script=demo&rate=250", alias="box")
    seen: list[ControlEvent] = []
    writer = TakeWriter(tmp_path / "sim.jsonl", make_header(devices=[reader], mapping_path=mapping, face=face_spec,
                                                            resolution=300))

    def emit(event):
        seen.append(event)
        writer.write(event)

    reader.start(emit)
    time.sleep(0.6)
    reader.stop()
    writer.close()
    take = read_take(tmp_path / "sim.jsonl")
    assert len(seen) > 50 and take.events == seen and take.problems == []
    live, _ = build_pipeline(take)
    replayed, _ = build_pipeline(read_take(tmp_path / "sim.jsonl"))
    expected = [(k, t, v.copy()) for k, t, v in frames(seen, live, 30.0, take.start_ns, take.end_ns)]
    got = [(k, t, v.copy()) for k, t, v in replay_frames(take, replayed, 30.0)]
    assert [(k, t) for k, t, _ in got] == [(k, t) for k, t, _ in expected]
    assert all(np.array_equal(a, b) for (_, _, a), (_, _, b) in zip(got, expected))


def test_offline_replay_equals_what_the_live_loop_computed(tmp_path, face_spec):
    from fas_control.devices import open_device
    from fas_control.live import LiveSession
    from fas_control.pipeline import Pipeline

    mapping = _mapping_file(tmp_path, face_spec)
    pipeline = Pipeline.build(face_spec, mapping_path=mapping, resolution=300)
    computed = []
    original = pipeline.vertices
    pipeline.vertices = lambda *a: computed.append(original(*a).copy()) or computed[-1]
    reader = open_device("sim:hid?script=demo&rate=40", alias="box")
    session = LiveSession(pipeline, {"box": reader}, fps=30.0, record_path=tmp_path / "live.jsonl",
                          header={"mapping": str(mapping), "face": face_spec, "resolution": 300}, render=False,
                          frame_taps=[lambda k, t, v: None],  # a tap asks the loop for the vertices
                          early_start=False)  # the time-grid comparison below needs every frame on the grid
    session.run(duration_s=1.0)
    take = read_take(tmp_path / "live.jsonl")
    marks = [r for r in take.records if r["type"] == "frame"]
    assert len(marks) == len(computed) >= 20 and len(take.events) > 30
    # exact (the default for a live take at its fps): every frame the live loop computed, bit for bit
    exact_pipeline, _ = build_pipeline(take)
    exact = {k: (t, v.copy()) for k, t, v in replay_frames(take, exact_pipeline, 30.0)}
    assert frame_count(take, 30.0) == len(exact) == marks[-1]["k"] - marks[0]["k"] + 1
    for mark, vertices in zip(marks, computed):
        assert exact[mark["k"]][0] == mark["t_ns"] and np.array_equal(exact[mark["k"]][1], vertices), mark
    # the time grid gives the same frames, except where an event stamped just before a deadline
    # reached the live queue just after it
    grid_pipeline, _ = build_pipeline(take)
    replayed = {t: v.copy() for _, t, v in replay_frames(take, grid_pipeline, 30.0, exact=False)}
    raced = {m["t_ns"] for m in marks if any(0 <= m["t_ns"] - e.t_ns < 3_000_000 for e in take.events)}
    compared = [(m, v) for m, v in zip(marks, computed) if m["t_ns"] not in raced]
    assert len(compared) >= len(marks) // 2
    for mark, vertices in compared:
        assert np.array_equal(replayed[mark["t_ns"]], vertices), f"frame {mark['k']}"


def test_frames_the_live_loop_skipped_repeat_the_frame_before():
    events = [ControlEvent(10 + i * 10_000_000, "box", "x", i, i / 10) for i in range(10)]
    marks = [{"type": "frame", "k": k, "t_ns": 10 + k * 10_000_000 + 5} for k in (0, 1, 2, 5, 6)]
    stream = sorted(events + marks, key=lambda x: x.t_ns if isinstance(x, ControlEvent) else x["t_ns"])
    take = Take(make_header(start_ns=10, fps=100.0), events, marks + [{"type": "end", "t_ns": 10 + 90_000_000}], [],
                None, stream)
    got = [(k, v[0, 0]) for k, _, v in replay_frames(take, CountingPipeline(), 100.0)]
    assert got == [(0, 1), (1, 2), (2, 3), (3, 3), (4, 3), (5, 6), (6, 7)]
    assert frame_count(take, 100.0) == 7
    assert len(list(replay_frames(take, CountingPipeline(), 100.0, exact=False))) == 10


@pytest.mark.render
def test_replay_command_renders_png_frames(tmp_path, face_spec):
    from fas_control.cli import main

    path, _ = _recorded_take(tmp_path, face_spec, seconds=0.5)
    out = tmp_path / "frames"
    out.mkdir()
    rc = main(["replay", str(path), "--out", str(out), "--fps", "10", "--size", "64", "--quiet"])
    assert rc == 0
    pngs = sorted(out.glob("*.png"))
    assert len(pngs) == frame_count(read_take(path), 10.0) == 6
    import imageio.v3 as iio

    first, last = iio.imread(pngs[0]), iio.imread(pngs[-1])
    assert first.shape == (64, 64, 3) and not np.array_equal(first, last)


@pytest.mark.render
def test_openface_fixture_replays_offline(tmp_path, fixtures_dir, face_spec):
    from fas_control.cli import main

    out = tmp_path / "of"
    out.mkdir()
    rc = main(["replay", str(fixtures_dir / "openface-demo.csv"), "--face", face_spec, "--resolution", "300",
               "--out", str(out), "--fps", "5", "--to", "1", "--size", "48", "--quiet"])
    assert rc == 0 and len(list(out.glob("*.png"))) == 6


def test_replay_refuses_a_take_without_mapping(tmp_path, capsys):
    from fas_control.cli import main

    with TakeWriter(tmp_path / "t.jsonl", make_header(start_ns=0)) as w:
        w.write(ControlEvent(1, "box", "x", 1, 1.0))
    assert main(["replay", str(tmp_path / "t.jsonl"), "--headless"]) == 2
    assert "records no mapping; give --mapping FILE" in capsys.readouterr().err


@pytest.mark.render
def test_replay_command_writes_mp4_from_a_window(tmp_path, face_spec):
    import imageio.v3 as iio

    from fas_control.cli import main

    path, _ = _recorded_take(tmp_path, face_spec, seconds=1.0)
    out = tmp_path / "clip.mp4"
    rc = main(["replay", str(path), "--out", str(out), "--fps", "20", "--size", "64", "--from", "0.25",
               "--to", "0.75", "--quiet"])
    assert rc == 0
    frames = list(iio.imiter(out))
    assert len(frames) == frame_count(read_take(path), 20.0, 0.25, 0.75) == 11
    assert frames[0].shape == (64, 64, 3)


def test_openface_replay_binds_known_aus_reports_the_rest_once_and_is_deterministic(fixtures_dir, face_spec):
    from fas_control.logs import read_source

    take = read_source(fixtures_dir / "openface-demo.csv")
    pipeline, notes = build_pipeline(take, face_spec=face_spec, resolution=300)
    library = getattr(pipeline.resolver, "library", None)
    known = set(library.aus) if library is not None else {int(e.control[2:]) for e in take.events}
    in_csv = {int(e.control[2:]) for e in take.events}
    bound = {int(b.target.name) for b in pipeline.mapping.bindings}
    assert bound == in_csv & known
    for n in sorted(in_csv - known):
        assert sum(f"AU{n:02d}: AU{n} is not in the face's AU library" in line for line in notes) == 1
    first = [v.copy() for _, _, v in replay_frames(take, pipeline, 10.0, to_s=3)]
    again_pipeline, _ = build_pipeline(take, face_spec=face_spec, resolution=300)
    second = [v.copy() for _, _, v in replay_frames(take, again_pipeline, 10.0, to_s=3)]
    assert len(first) == len(second) == 31
    assert all(a.tobytes() == b.tobytes() for a, b in zip(first, second))
    if library is not None:
        assert len({v.tobytes() for v in first}) > 5


def test_midi_take_exported_to_mid_replays_to_the_same_face(tmp_path, face_spec):
    from fas_control.devices import open_device
    from fas_control.cli import main
    from fas_control.logs.midifile import read_midi_file
    from fas_control.pipeline import Pipeline

    muscles = Pipeline.build(face_spec, resolution=300).deformer.muscle_names
    mapping = tmp_path / "midi.toml"
    mapping.write_text(f'[devices]\nfaders = {{ spec = "sim:midi?transport=inproc" }}\n\n'
                       f'[[binding]]\ncontrol = "faders.ch1.cc0"\ntarget = "muscle:{muscles[0]}"\n\n'
                       f'[[binding]]\ncontrol = "faders.ch1.cc1"\ntarget = "jaw"\n')
    reader = open_device("sim:midi?transport=inproc&script=demo", alias="faders")
    with TakeWriter(tmp_path / "midi.jsonl", make_header(devices=[reader], mapping_path=mapping, face=face_spec,
                                                         resolution=300)) as writer:
        reader.start(writer.write)
        time.sleep(0.6)
        reader.stop()
    take = read_take(tmp_path / "midi.jsonl")
    assert len(take.events) > 50
    assert main(["export", str(tmp_path / "midi.jsonl"), "--midi", str(tmp_path / "take.mid"), "--quiet"]) == 0
    back = read_midi_file(tmp_path / "take.mid", device="faders", start_ns=take.start_ns)
    assert [(e.control, e.raw, e.value) for e in back.events] == [(e.control, e.raw, e.value) for e in take.events]
    assert max(abs(a.t_ns - b.t_ns) for a, b in zip(back.events, take.events)) <= 25_000
    original, _ = build_pipeline(take)
    imported, _ = build_pipeline(back, mapping_path=mapping, face_spec=face_spec, resolution=300)
    end = take.events[-1].t_ns
    a = {t: v.copy() for _, t, v in frames_of(take.events, original, take.start_ns, end)}
    b = {t: v.copy() for _, t, v in frames_of(back.events, imported, take.start_ns, end)}
    near_tick = {t for t in a if any(abs(t - e.t_ns) <= 25_000 for e in take.events)}
    assert len(a) == len(b) >= 15
    assert all(np.array_equal(a[t], b[t]) for t in a if t not in near_tick)


def frames_of(events, pipeline, start_ns, end_ns):
    from fas_control.pipeline import frames

    return frames(events, pipeline, 30.0, start_ns, end_ns)


def test_real_time_replay_keeps_the_takes_pace(tmp_path, face_spec, capsys):
    import argparse

    from fas_control.commands.replay import replay_realtime

    path, _ = _recorded_take(tmp_path, face_spec, seconds=0.6)
    take = read_take(path)
    options = dict(log=str(path), window=False, preview=None, headless=True, from_s=None, to_s=None, grid=False,
                   size=64, quiet=False)
    walls = {}
    for speed in (1.0, 4.0):
        pipeline, _ = build_pipeline(take)
        t0 = time.monotonic()
        assert replay_realtime(take, pipeline, 20.0, argparse.Namespace(speed=speed, **options)) == 0
        walls[speed] = time.monotonic() - t0
    # frames wait for their wall-clock time: 0.6 s of take (frames 0..12 at 20 fps), 0.15 s at 4x
    assert walls[1.0] >= 0.55 and walls[4.0] < walls[1.0] / 2
    assert "13 frames shown" in capsys.readouterr().err


def test_real_time_replay_to_the_preview_renders_frames(tmp_path, face_spec, capsys):
    import argparse

    from fas_control.commands.replay import replay_realtime
    from fas_control.live import outputs

    served = []
    original = outputs.PreviewServer.write
    outputs.PreviewServer.write = lambda self, k, t, image: served.append(image.shape) or original(self, k, t, image)
    try:
        path, _ = _recorded_take(tmp_path, face_spec, seconds=0.6)
        take = read_take(path)
        pipeline, _ = build_pipeline(take)
        options = dict(log=str(path), window=False, preview=0, host="127.0.0.1", headless=False, from_s=None,
                       to_s=None, grid=False, size=48, quiet=False, speed=1.0)
        assert replay_realtime(take, pipeline, 20.0, argparse.Namespace(**options)) == 0
    finally:
        outputs.PreviewServer.write = original
    assert served and served[0] == (48, 48, 3)
    assert "frames shown" in capsys.readouterr().err
