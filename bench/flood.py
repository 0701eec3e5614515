"""Input flood benchmark (issue 15.1): the live loop's frame rate and input-to-frame latency while a
serial box floods it, next to the same loop idle, measured in the same run.

A SerialBox's real pty (sim/serial_box.py) carries the text protocol (six pots per line, every value
changing); a separate process writes it, paced to --rate events/s, so the box does not share our
GIL. The real SerialReader parses it, the live loop (render thread, 512 px unless --size) maps,
resolves, deforms and renders, and the take is recorded. Phases, one session: idle (no input),
normal (a box at 100 lines/s), flood (--rate events/s for --seconds). Per phase: frames rendered
per second, input-to-rendered-frame latency p50/p99 over every event (arrival at the reader ->
the render thread hands the frame to the outputs), events logged, events dropped, RSS.
Targets: flood frame rate within 10 % of idle, p99 under 2 frame periods.

    .venv/bin/python bench/flood.py [--rate 50000] [--seconds 5] [--size 256] [--resolution 8000] [--no-record]
"""
from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import threading
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench.render_leak import rss_mib  # noqa: E402
from fas_control.live.stats import LiveStats  # noqa: E402

FPS = 60.0
POTS = 6

WRITER = r"""
import os, sys, time
fd, rate, seconds = int(sys.argv[1]), float(sys.argv[2]), float(sys.argv[3])
lines_per_s = rate / 6
os.set_blocking(fd, True)
cycle = 4096  # distinct lines, made once: the box's own work is not what we measure
lines = [(" ".join(f"pot{c}={(i + c * 97) % 1024}" for c in range(6)) + "\n").encode() for i in range(cycle)]
ends = [0]
for line in lines * 2:
    ends.append(ends[-1] + len(line))
wire = b"".join(lines * 2)
start = time.monotonic()
sent = 0
while True:
    now = time.monotonic() - start
    if now >= seconds:
        break
    due = min(int(now * lines_per_s) - sent, cycle)
    if due > 0:
        at = sent % cycle
        os.write(fd, wire[ends[at]:ends[at + due]])
        sent += due
    time.sleep(0.001)
print(sent * 6)
"""


class RecordingStats(LiveStats):
    """LiveStats that also keeps every latency of the current phase (the live window holds 2000)."""

    def __init__(self):
        super().__init__()
        self.phase: list[int] = []

    def frame_rendered(self, arrivals_ns=(), now_ns=None):
        now_ns = time.monotonic_ns() if now_ns is None else now_ns
        arrivals = list(arrivals_ns)
        self.phase.extend(now_ns - t for t in arrivals)
        super().frame_rendered(arrivals, now_ns)


def thread_cpu() -> dict[str, float]:
    """CPU seconds used so far by each of our threads, by name."""
    ticks = os.sysconf("SC_CLK_TCK")
    out = {}
    for t in threading.enumerate():
        try:
            fields = Path(f"/proc/self/task/{t.native_id}/stat").read_text().rsplit(")", 1)[1].split()
        except (OSError, TypeError):
            continue
        out[t.name] = (int(fields[11]) + int(fields[12])) / ticks
    return out


def phase(session, stats: RecordingStats, seconds: float, action=None) -> dict:
    """Run `action` (a callable that returns how many events it made) or just wait; the figures."""
    stats.phase = []
    rendered0, events0, dropped0 = stats.frames_rendered, stats.events, session._buffer.dropped_total
    rss0 = rss_mib()
    cpu0 = thread_cpu()
    start = time.monotonic()
    made = action() if action is not None else None
    left = seconds - (time.monotonic() - start)
    if left > 0:
        time.sleep(left)
    elapsed = time.monotonic() - start
    time.sleep(0.2)  # the last frames of the phase
    lat = np.array(stats.phase, dtype=np.int64)
    pct = (lambda q: float(np.percentile(lat, q) / 1e6)) if lat.size else (lambda q: float("nan"))
    cpu = {name: round((t - cpu0.get(name, 0.0)) / elapsed, 2) for name, t in thread_cpu().items()}
    return {"fps": (stats.frames_rendered - rendered0) / (elapsed + 0.2), "events": stats.events - events0,
            "made": made, "dropped": session._buffer.dropped_total - dropped0, "p50": pct(50), "p99": pct(99),
            "rss_growth": rss_mib() - rss0, "cpu": {k: v for k, v in cpu.items() if v >= 0.02}}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rate", type=float, default=50_000, help="flood events/s (default 50000)")
    ap.add_argument("--seconds", type=float, default=5.0, help="seconds per phase (default 5)")
    ap.add_argument("--size", type=int, default=256)
    ap.add_argument("--resolution", type=int, default=8000)
    ap.add_argument("--no-record", action="store_true", help="no take log (to see what logging costs)")
    args = ap.parse_args(argv)

    from fas_control.live import LiveSession
    from fas_control.live.setup import device_specs, open_readers
    from fas_control.pipeline import Pipeline
    from fas_control.sim.serial_box import SerialBox

    box = SerialBox("text", "idle")
    folder = Path(tempfile.mkdtemp(prefix="fas-bench-flood-"))
    mapping = folder / "flood.toml"
    targets = ["AU12", "AU1", "AU2", "AU4", "AU26", "jaw"]
    mapping.write_text(f'[devices]\nbox = {{ spec = "serial:{box.path}?protocol=text" }}\n'
                       + "".join(f'\n[[binding]]\ncontrol = "box.pot{i}"\ntarget = "{t}"\n'
                                 for i, t in enumerate(targets)))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        pipeline = Pipeline.build("default", mapping_path=mapping, resolution=args.resolution)
    readers = open_readers(device_specs(pipeline.mapping, {}))
    session = LiveSession(pipeline, readers, fps=FPS, size=(args.size, args.size),
                          record_path=None if args.no_record else folder / "flood.jsonl", header={"mapping": str(mapping)})
    stats = session.stats = RecordingStats()
    result: dict = {}
    runner = threading.Thread(target=lambda: result.update(summary=session.run()), name="live", daemon=True)
    runner.start()
    deadline = time.monotonic() + 60
    while readers["box"].status().state != "connected" and time.monotonic() < deadline:
        time.sleep(0.01)
    time.sleep(1.0)

    def normal():
        end = time.monotonic() + args.seconds
        j = 0
        while time.monotonic() < end:
            box.write(box.encode([(j * 7 + c * 97) % 1024 for c in range(POTS)]))
            j += 1
            time.sleep(0.01)
        return j * POTS

    def flood():
        out = subprocess.run([sys.executable, "-c", WRITER, str(box.master), str(args.rate), str(args.seconds)],
                             pass_fds=[box.master], capture_output=True, text=True, check=True)
        return int(out.stdout.strip())

    figures = {"idle": phase(session, stats, args.seconds), "normal (100 lines/s)": phase(session, stats, args.seconds, normal),
               f"flood ({args.rate:g} ev/s)": phase(session, stats, args.seconds, flood)}
    session.stop_event.set()
    runner.join(60)
    box.close()
    from fas_control.logs import read_take

    logged = 0 if args.no_record else len(read_take(folder / "flood.jsonl").events)
    shutil.rmtree(folder, ignore_errors=True)

    period_ms = 1e3 / FPS
    print(f"flood bench: {args.size} px, {len(pipeline.face.vertices)} vertices, {FPS:g} fps "
          f"(period {period_ms:.1f} ms), take recorded, {os.cpu_count()} CPUs")
    print(f"{'phase':<24}{'fps':>7}{'vs idle':>9}{'events':>9}{'made':>9}{'dropped':>9}"
          f"{'p50 ms':>8}{'p99 ms':>8}{'p99/period':>11}{'RSS +MiB':>9}")
    idle_fps = figures["idle"]["fps"]
    for name, f in figures.items():
        print(f"{name:<24}{f['fps']:7.1f}{f['fps'] / idle_fps:9.3f}{f['events']:9d}{f['made'] or 0:9d}"
              f"{f['dropped']:9d}{f['p50']:8.1f}{f['p99']:8.1f}{f['p99'] / period_ms:11.2f}{f['rss_growth']:9.1f}")
    for name, f in figures.items():
        print(f"  {name}: CPU share per thread: " + ", ".join(f"{k} {v:.2f}" for k, v in f["cpu"].items()))
    flood_f = figures[f"flood ({args.rate:g} ev/s)"]
    ok_fps = flood_f["fps"] >= 0.9 * idle_fps
    ok_p99 = flood_f["p99"] < 2 * period_ms
    print(f"events in the log: {logged} of {sum((f['made'] or 0) for f in figures.values())} sent "
          f"(dropped {sum(f['dropped'] for f in figures.values())})")
    print(f"target: flood fps within 10 % of idle: {'met' if ok_fps else 'MISSED'}; "
          f"p99 under 2 frames: {'met' if ok_p99 else 'MISSED'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
