"""Actuator output benchmark (issue 11 point 6): input event -> servo command on the wire, and servo frame steadiness.

Every figure is printed next to a baseline measured in the same run, as a ratio:
- command latency p50/p99: from the moment a simulated serial box (a real pty, sim/serial_box.py)
  writes a step change until the Maestro twin (a real pty, sim/maestro_box.py) has read the first
  servo command that moved because of it, through the real SerialReader, mapping, AU resolver,
  actuator bank and LiveSession at 60 fps while the face renders at 512x512 (so rendering competes);
  vs a bare pyserial write of a Set Target into the same twin (write -> twin read), in the same run,
  on the idle machine and (a child process beside the live run) under the same render load; and
  input write -> our write() returned (the command left the program) vs a bare write()'s own time;
- servo frame lateness (sent - its 50 Hz grid time) p50/p99/max and the frame interval's standard
  deviation; vs a bare Python thread that sleeps to the same grid and does a pyserial write.
Targets: command latency p99 under 2 ms; servo frames at a steady 50 Hz.

    .venv/bin/python bench/outputs.py [--quick] [--seconds 10]
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import threading
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

ACTUATORS = """name = "bench"
rate_hz = 50
[outputs]
box = "maestro:{path}"
[[actuator]]
name = "smile"
output = "box"
channel = 0
source = "AU12"
min_us = 1000
max_us = 2000
default_us = 1000
max_speed = 10000000   # no speed limit worth the name: a step shows in the first command
max_accel = 1000000000
"""


def _raised_priority() -> None:
    """In the twin's process: a real controller has its own CPU, so the twin should not wait for ours.
    SCHED_FIFO above every thread of ours where allowed (at nice -10 it still waited up to 8 ms for a
    core while llvmpipe rasterised: that is the twin's wake-up, not when our bytes left), else nice -10."""
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(TWIN_RT_PRIORITY))
        return
    except (OSError, AttributeError):
        pass
    try:
        os.setpriority(os.PRIO_PROCESS, 0, TWIN_NICE)
    except OSError:
        pass


TWIN_NICE = -10
TWIN_RT_PRIORITY = 20  # above the servo thread (10) and the readers (9)


def _priority_of(pid: int) -> str:
    """`SCHED_FIFO 20` or `nice -10`: how a process runs."""
    if hasattr(os, "sched_getscheduler") and os.sched_getscheduler(pid) == os.SCHED_FIFO:
        return f"SCHED_FIFO {os.sched_getparam(pid).sched_priority}"
    return f"nice {os.getpriority(os.PRIO_PROCESS, pid)}"


class ChildTwin:
    """The Maestro twin in its own process (a real controller is another machine: it must not share our GIL),
    at a raised priority where allowed, so its read time is when our bytes left, not when it got a core."""

    CODE = ("import sys, json; sys.path.insert(0, sys.argv[1]); from sim.maestro_box import MaestroBox\n"
            "t = MaestroBox(); print(t.path, flush=True); sys.stdin.readline()\n"
            "print(json.dumps([(c.t_ns, c.channel, c.value) for c in t.targets()]), flush=True); t.close()\n")

    def __init__(self):
        import subprocess

        self.proc = subprocess.Popen([sys.executable, "-c", self.CODE, str(Path(__file__).resolve().parent.parent)],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
                                     preexec_fn=_raised_priority)
        self.path = self.proc.stdout.readline().strip()
        self.priority = _priority_of(self.proc.pid)

    def finish(self) -> list[tuple[int, int, int]]:
        import json

        self.proc.stdin.write("stop\n")
        self.proc.stdin.flush()
        commands = json.loads(self.proc.stdout.readline())
        self.proc.wait(10)
        return commands


def ms(a, q):
    return float(np.percentile(a, q) / 1e6) if len(a) else float("nan")


def bare_write_latency(n: int) -> tuple[np.ndarray, np.ndarray]:
    """pyserial write of one Set Target -> the twin has read it, and -> write() returned (ns)."""
    import serial

    from fas_control.outputs.maestro import encode_targets

    twin = ChildTwin()
    port = serial.Serial(twin.path, 115200, timeout=0.2)
    sent, returned = [], []
    for i in range(n):
        t = time.monotonic_ns()
        port.write(encode_targets([1], [4000 + i]))
        returned.append(time.monotonic_ns() - t)
        sent.append(t)
        time.sleep(np.random.default_rng(i).uniform(0.004, 0.012))
    time.sleep(0.2)
    port.close()
    got = {value: t for t, ch, value in twin.finish() if ch == 1}
    return np.array([got[4000 + i] - t for i, t in enumerate(sent) if 4000 + i in got]), np.array(returned)


def bare_grid(seconds: float, rate: float = 50.0) -> tuple[np.ndarray, np.ndarray]:
    """This thread sleeps to a 50 Hz grid and writes a Set Target: lateness and intervals (ns)."""
    import serial

    from fas_control.outputs.maestro import encode_targets

    twin = ChildTwin()
    port = serial.Serial(twin.path, 115200, timeout=0.2)
    period = int(1e9 / rate)
    late, sent = [], []
    t = time.monotonic_ns() + period
    end = t + int(seconds * 1e9)
    while t < end:
        time.sleep(max(0.0, (t - time.monotonic_ns()) / 1e9))
        port.write(encode_targets([2], [6000]))
        now = time.monotonic_ns()
        late.append(now - t)
        sent.append(now)
        t += period
    port.close()
    twin.finish()
    return np.array(late), np.diff(sent)


def first_moves(steps, commands) -> np.ndarray:
    """For each step time: ns until the first command (t, value) after it whose value moved, before the next step."""
    import bisect

    times = [t for t, _ in commands]
    lat = []
    for n, t in enumerate(steps):
        end_t = steps[n + 1] if n + 1 < len(steps) else float("inf")
        i = bisect.bisect_right(times, t)
        prior = commands[i - 1][1] if i else None
        moved = next((ct for ct, v in commands[i:] if ct < end_t and v != prior), None)
        if moved is not None:
            lat.append(moved - t)
    return np.array(lat)


def record_sends(transport, channel: int = 0) -> list:
    """Wrap a transport's send: [(ns when it returned, target)] for `channel`, i.e. when the command
    left the program (written to the kernel's serial driver)."""
    sent, send = [], transport.send

    def recorded(channels, values):
        send(channels, values)
        t = time.monotonic_ns()
        sent.extend((t, int(v)) for c, v in zip(channels, values) if c == channel)

    transport.send = recorded
    return sent


def bare_writer_child(path: str, seconds: float) -> None:
    """`--bare-writer PATH SECONDS` (a child process, beside the live run): bare pyserial writes of a
    Set Target into its own twin at the servo thread's priority, so the baseline feels the same
    render load as the live run, without our interpreter; prints the send times as JSON."""
    import json

    import serial

    from fas_control.live.servo import raise_priority
    from fas_control.outputs.maestro import encode_targets

    raise_priority(realtime=True)
    port = serial.Serial(path, 115200, timeout=0.2)
    rng = np.random.default_rng(5)
    sent = []
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        t = time.monotonic_ns()
        port.write(encode_targets([1], [4000 + len(sent)]))
        sent.append(t)
        time.sleep(rng.uniform(0.004, 0.012))
    port.close()
    print(json.dumps(sent), flush=True)


class LoadedBaseline:
    """The bare write run in a child process while the live run renders (the same load as the live run)."""

    def __init__(self, seconds: float):
        import subprocess

        self.twin = ChildTwin()
        self.proc = subprocess.Popen([sys.executable, str(Path(__file__).resolve()), "--bare-writer", self.twin.path,
                                      str(seconds)], stdout=subprocess.PIPE, text=True)

    def finish(self) -> np.ndarray:
        import json

        sent = json.loads(self.proc.stdout.readline() or "[]")
        self.proc.wait(10)
        time.sleep(0.2)
        got = {value: t for t, ch, value in self.twin.finish() if ch == 1}
        return np.array([got[4000 + i] - t for i, t in enumerate(sent) if 4000 + i in got])


def live_run(seconds: float, size: int) -> dict:
    from fas_control.live import LiveSession
    from fas_control.live.setup import open_readers
    from fas_control.outputs.actuators import open_bank
    from fas_control.pipeline import Pipeline
    from fas_control.sim.serial_box import SerialBox

    twin = ChildTwin()
    box = SerialBox("text", "idle")
    folder = Path(tempfile.mkdtemp(prefix="fas-bench-outputs-"))
    mapping = folder / "map.toml"
    mapping.write_text(f'[devices]\nbox = {{ spec = "serial:{box.path}?protocol=text" }}\n'
                       '[[binding]]\ncontrol = "box.pot0"\ntarget = "AU12"\n')
    (folder / "act.toml").write_text(ACTUATORS.format(path=twin.path))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        pipeline = Pipeline.build("default", mapping_path=mapping)
    bank = open_bank(folder / "act.toml", pipeline)
    written = record_sends(bank.controllers[0].transport)
    readers = open_readers({"box": f"serial:{box.path}?protocol=text"})
    session = LiveSession(pipeline, readers, fps=60, actuators=[bank], arm=True, render=True, size=(size, size))
    out = {}
    thread = threading.Thread(target=lambda: out.update(summary=session.run()), daemon=True)
    thread.start()
    end = time.monotonic() + 30
    while readers["box"].status().state != "connected" and time.monotonic() < end:
        time.sleep(0.01)
    time.sleep(1.0)
    loaded = LoadedBaseline(seconds)
    rng = np.random.default_rng(3)
    steps = []  # (write ns, index of the first twin command after it)
    end = time.monotonic() + seconds
    j = 0
    lateness_from = len(session.servo_lateness_ns)
    while time.monotonic() < end:
        raw = 100 + (j * 397) % 800
        data = box.encode([raw, 0, 0, 0, 0, 0])
        t = time.monotonic_ns()
        box.write(data)
        steps.append(t)
        j += 1
        time.sleep(rng.uniform(0.02, 0.05))  # random phases against the frame and servo grids
    time.sleep(0.3)
    stats = session.stats.as_dict()
    session.stop_event.set()
    thread.join(30)
    box.close()
    commands = [(t, v) for t, ch, v in twin.finish() if ch == 0]
    lat = first_moves(steps, commands)
    left = first_moves(steps, list(written))
    loaded_bare = loaded.finish()
    late = np.array(session.servo_lateness_ns[lateness_from:])
    return {"lat": lat, "left": left, "loaded_bare": loaded_bare, "steps": len(steps), "late": late, "fps": stats["fps"],
            "frames_rendered": stats["frames_rendered"], "twin_priority": twin.priority,
            "servo_raised": bool(getattr(getattr(session, "_servo", None), "raised", False))}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--seconds", type=float, default=None)
    parser.add_argument("--size", type=int, default=512)
    parser.add_argument("--bare-writer", nargs=2, metavar=("PATH", "SECONDS"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.bare_writer:
        bare_writer_child(args.bare_writer[0], float(args.bare_writer[1]))
        return 0
    seconds = args.seconds or (3.0 if args.quick else 10.0)
    print(f"bench/outputs.py: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f}", flush=True)
    bare, bare_returned = bare_write_latency(100 if args.quick else 400)
    grid_late, grid_iv = bare_grid(min(seconds, 5.0))
    live = live_run(seconds, args.size)
    lat, late, left, loaded = live["lat"], live["late"], live["left"], live["loaded_bare"]
    iv = np.diff(np.arange(len(late)) * 20e6 + late) if len(late) > 1 else np.array([])
    rows = [
        ("command latency p50 (ms), input write -> twin read", ms(lat, 50), ms(bare, 50), "-", None),
        ("command latency p99 (ms)", ms(lat, 99), ms(bare, 99), "< 2 ms", ms(lat, 99) < 2.0),
        ("  same, baseline: a bare write while rendering, p50", ms(lat, 50), ms(loaded, 50), "-", None),
        ("  same, baseline: a bare write while rendering, p99", ms(lat, 99), ms(loaded, 99), "-", None),
        ("command left (write() returned) p50 (ms)", ms(left, 50), ms(bare_returned, 50), "-", None),
        ("command left (write() returned) p99 (ms)", ms(left, 99), ms(bare_returned, 99), "< 2 ms", ms(left, 99) < 2.0),
        ("servo frame lateness p50 (ms)", ms(late, 50), ms(grid_late, 50), "-", None),
        ("servo frame lateness p99 (ms)", ms(late, 99), ms(grid_late, 99), "-", None),
        ("servo frame lateness max (ms)", float(late.max() / 1e6) if len(late) else float("nan"),
         float(grid_late.max() / 1e6), "-", None),
        ("servo frame interval std (ms), 50 Hz", float(np.std(iv) / 1e6) if len(iv) else float("nan"),
         float(np.std(grid_iv) / 1e6), "-", None),
    ]
    print(f"\nlive loop at 60 fps rendering {args.size}x{args.size} ({live['fps']:.1f} fps, "
          f"{live['frames_rendered']} frames), {live['steps']} steps, {len(lat)} measured; "
          f"{len(late)} servo frames. Baseline: bare pyserial write into the same twin (twin at "
          f"{live['twin_priority']}, servo thread raised: {live['servo_raised']}).")
    print("Twin read = a real pty: the kernel hands the bytes on in a worker thread (flush_to_ldisc) that "
          "waits for a core like any task;\na USB Maestro has no such hop on the way out. 'Left' = our write() "
          "returned (baseline: a bare write()'s own time).")
    print(f"{'figure':52s} {'measured':>9s} {'baseline':>9s} {'ratio':>7s} {'target':>8s} {'met':>4s}")
    for name, m, b, target, met in rows:
        ratio = m / b if b and np.isfinite(b) and np.isfinite(m) else float("nan")
        print(f"{name:52s} {m:9.3f} {b:9.3f} {ratio:7.2f} {target:>8s} {'-' if met is None else ('yes' if met else 'no'):>4s}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
