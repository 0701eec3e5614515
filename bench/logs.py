"""Benchmark the take logs: events/s written and read, and offline replay to MP4 (times real time).

Each figure is printed next to a baseline measured in the same run:
  write: TakeWriter (queue + background thread + JSON + flush/fsync) vs. json.dumps + write in one loop
  read:  read_take (parse, validate, ControlEvents) vs. bare json.loads of the same lines
  replay: replay to MP4 (pipeline + render + encode) vs. the pipeline alone (vertices, no pixels)
Usage: .venv/bin/python bench/logs.py [--events N] [--seconds S] [--size PX] [--fps F] [--face SPEC]
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from fas_control.errors import FasError  # noqa: E402
from fas_control.events import ControlEvent  # noqa: E402
from fas_control.logs import TakeWriter, make_header, read_take  # noqa: E402
from fas_control.logs.format import encode, event_record  # noqa: E402

NS = 1_000_000_000


def synthetic_events(n: int, start_ns: int = 0, rate_hz: float = 100.0, controls=("x", "y", "z")):
    """n events from a three-fader box moving smoothly, `rate_hz` samples per control per second."""
    out = []
    for i in range(n):
        c = i % len(controls)
        t = start_ns + int((i // len(controls)) * NS / rate_hz) + c
        value = 0.5 + 0.5 * math.sin(i / 37.0 + c)
        out.append(ControlEvent(t, "box", controls[c], int(value * 1023), value))
    return out


def bench_write(events, folder: Path) -> tuple[float, float]:
    t0 = time.perf_counter()
    with TakeWriter(folder / "bench.jsonl", make_header(start_ns=events[0].t_ns)) as writer:
        for e in events:
            writer.write(e)
    ours = len(events) / (time.perf_counter() - t0)
    t0 = time.perf_counter()
    with open(folder / "baseline.jsonl", "wb") as fh:
        for e in events:
            fh.write(encode(event_record(e)))
    base = len(events) / (time.perf_counter() - t0)
    return ours, base


def bench_read(folder: Path, n: int) -> tuple[float, float]:
    t0 = time.perf_counter()
    take = read_take(folder / "bench.jsonl")
    ours = len(take.events) / (time.perf_counter() - t0)
    assert len(take.events) == n
    t0 = time.perf_counter()
    with open(folder / "bench.jsonl", "rb") as fh:
        count = sum(1 for line in fh if json.loads(line))
    base = (count - 2) / (time.perf_counter() - t0)
    return ours, base


def replay_take(folder: Path, face_spec: str, seconds: float) -> Path:
    """A `seconds`-long take of three faders on two muscles and the jaw, with its mapping."""
    from fas_control.pipeline import Pipeline

    muscles = Pipeline.build(face_spec).deformer.muscle_names
    mapping = folder / "bench-mapping.toml"
    mapping.write_text(f'[devices]\nbox = {{ spec = "sim:hid?script=demo" }}\n\n'
                       f'[[binding]]\ncontrol = "box.x"\ntarget = "muscle:{muscles[0]}"\n\n'
                       f'[[binding]]\ncontrol = "box.y"\ntarget = "muscle:{muscles[-1]}"\n\n'
                       f'[[binding]]\ncontrol = "box.z"\ntarget = "jaw"\n')
    events = synthetic_events(int(seconds * 100) * 3, start_ns=NS)
    path = folder / "replay.jsonl"
    with TakeWriter(path, make_header(mapping_path=mapping, face=face_spec, start_ns=NS)) as writer:
        for e in events:
            writer.write(e)
        writer.write_record("end", t_ns=NS + int(seconds * NS))
    return path


def bench_replay(path: Path, fps: float, size: int) -> tuple[float, float, int]:
    from fas_control.logs.replay import build_pipeline, render_to_video, replay_frames

    take = read_take(path)
    seconds = take.duration_s
    pipeline, _ = build_pipeline(take)
    t0 = time.perf_counter()
    frames = sum(1 for _ in replay_frames(take, pipeline, fps))
    base = seconds / (time.perf_counter() - t0)
    pipeline, _ = build_pipeline(take)
    t0 = time.perf_counter()
    render_to_video(replay_frames(take, pipeline, fps), pipeline.face, path.with_suffix(".mp4"), fps, size)
    ours = seconds / (time.perf_counter() - t0)
    return ours, base, frames


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--events", type=int, default=200_000)
    p.add_argument("--seconds", type=float, default=60.0, help="length of the replayed take")
    p.add_argument("--size", type=int, default=512)
    p.add_argument("--fps", type=float, default=30.0)
    p.add_argument("--face", default="default")
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="bench-logs-") as tmp:
        folder = Path(tmp)
        events = synthetic_events(args.events, start_ns=NS)
        w, wb = bench_write(events, folder)
        print(f"write: {w:12,.0f} events/s   baseline json+write in one loop {wb:12,.0f} events/s   ratio {w / wb:.2f}")
        r, rb = bench_read(folder, len(events))
        print(f"read:  {r:12,.0f} events/s   baseline bare json.loads        {rb:12,.0f} events/s   ratio {r / rb:.2f}")
        face = args.face
        try:
            take = replay_take(folder, face, args.seconds)
        except FasError as exc:
            fallback = Path(__file__).resolve().parent.parent.parent / "shared" / "waters-geoface"
            print(f"replay: face {face!r} unavailable ({exc}); using waters:{fallback}")
            face = f"waters:{fallback}"
            take = replay_take(folder, face, args.seconds)
        x, xb, frames = bench_replay(take, args.fps, args.size)
        print(f"replay to MP4: {x:8.2f}x real time ({frames} frames, {args.seconds:g} s, {args.size}x{args.size}, "
              f"{args.fps:g} fps, face {face})   baseline pipeline only {xb:8.2f}x   ratio {x / xb:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
