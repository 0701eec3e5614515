"""Replay memory and --to time (issue 15.4): a take streamed from disk (open_take) next to the same
take read whole (read_take, the old way), measured in the same run on the same file.

For a generated take of --events events (six pots at 1 kHz, about 110 bytes a record): peak Python
memory (tracemalloc) of a grid replay through a counting pipeline, and the time of `--to 2`
(replay_frames up to two seconds), each streamed vs read whole, as ratios.

    .venv/bin/python bench/replay_stream.py [--events 200000]
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from fas_control.events import ControlEvent  # noqa: E402
from fas_control.logs import TakeWriter, make_header, open_take, read_take  # noqa: E402
from fas_control.logs.replay import replay_frames  # noqa: E402

NS = 1_000_000_000


class CountingPipeline:
    def __init__(self):
        self.fed = 0

    def feed(self, event):
        self.fed += 1
        return []

    def continuous(self, device, control):
        return True

    def tick(self, t_ns):
        pass

    def vertices(self):
        return np.zeros((1, 3))


def replay(open_fn, path, **window) -> int:
    pipeline = CountingPipeline()
    for _ in replay_frames(open_fn(path), pipeline, 30.0, exact=False, **window):
        pass
    return pipeline.fed


def measure(open_fn, path, **window) -> tuple[float, float, int]:
    """(peak MiB, best seconds of 3, events fed) for one replay: timed without tracemalloc, then traced."""
    seconds = float("inf")
    for _ in range(3):  # best of three: a busy neighbour only ever adds time
        start = time.perf_counter()
        fed = replay(open_fn, path, **window)
        seconds = min(seconds, time.perf_counter() - start)
    tracemalloc.start()
    replay(open_fn, path, **window)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return peak / 2**20, seconds, fed


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--events", type=int, default=200_000)
    args = ap.parse_args(argv)
    folder = Path(tempfile.mkdtemp(prefix="fas-bench-replay-"))
    path = folder / "take.jsonl"
    with TakeWriter(path, make_header(start_ns=0, fps=30.0)) as writer:
        for i in range(args.events):
            writer.write(ControlEvent(i * NS // 6000, "box", f"pot{i % 6}", i % 1024, (i % 1024) / 1023))
        writer.write_record("end", t_ns=args.events * NS // 6000)
    size = path.stat().st_size / 2**20
    print(f"replay bench: {args.events} events, {args.events / 6000:.0f} s, log {size:.1f} MiB")
    print(f"{'':<22}{'whole (read_take)':>20}{'streamed (open_take)':>22}{'ratio':>8}")
    whole = measure(read_take, path)
    streamed = measure(open_take, path)
    print(f"{'peak memory, MiB':<22}{whole[0]:20.1f}{streamed[0]:22.1f}{streamed[0] / whole[0]:8.3f}")
    print(f"{'full replay, s':<22}{whole[1]:20.2f}{streamed[1]:22.2f}{streamed[1] / whole[1]:8.3f}")
    whole_to = measure(read_take, path, to_s=2)
    streamed_to = measure(open_take, path, to_s=2)
    print(f"{'--to 2, s':<22}{whole_to[1]:20.3f}{streamed_to[1]:22.3f}{streamed_to[1] / whole_to[1]:8.3f}")
    print(f"{'--to 2, peak MiB':<22}{whole_to[0]:20.1f}{streamed_to[0]:22.1f}{streamed_to[0] / whole_to[0]:8.3f}")
    assert whole[2] == streamed[2] and whole_to[2] == streamed_to[2]
    path.unlink()
    folder.rmdir()
    return 0


if __name__ == "__main__":
    sys.exit(main())
