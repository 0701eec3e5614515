"""kill -9 during a take: at most the last 100 ms are lost and the file still reads and replays."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

from fas_control.logs import read_take
from fas_control.logs.replay import replay_window

CHILD = r"""
import sys, time
from fas_control.events import ControlEvent
from fas_control.logs import TakeWriter, make_header
w = TakeWriter(sys.argv[1], make_header(devices={"box": "sim:hid"}, face="default", start_ns=time.monotonic_ns()))
print("ready", flush=True)
i = 0
while True:
    w.write(ControlEvent(time.monotonic_ns(), "box", "x", i, (i % 1000) / 1000))
    if i % 50 == 0:
        w.write_record("frame", k=i // 50, t_ns=time.monotonic_ns())
    i += 1
    time.sleep(0.0005)
"""
REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
# The writer flushes at most 100 ms after an event; the rest is slack for a loaded 2-core machine
# deciding when the killed child's threads last ran.
SCHEDULING_SLACK_NS = 150_000_000


def _record_and_kill(path, seconds: float) -> int:
    child = subprocess.Popen([sys.executable, "-c", CHILD, str(path)], cwd=REPO, stdout=subprocess.PIPE,
                             text=True, env={**os.environ, "PYTHONPATH": REPO})
    try:
        assert child.stdout.readline().strip() == "ready"
        time.sleep(seconds)
        kill_ns = time.monotonic_ns()
        os.kill(child.pid, signal.SIGKILL)
        child.wait(10)
    finally:
        if child.poll() is None:
            child.kill()
    assert child.returncode == -signal.SIGKILL
    return kill_ns


def test_kill_minus_9_loses_at_most_the_last_100_ms(tmp_path):
    path = tmp_path / "killed.jsonl"
    kill_ns = _record_and_kill(path, 1.0)
    take = read_take(path)
    raws = [e.raw for e in take.events]
    assert len(raws) > 200 and raws == list(range(len(raws)))  # nothing missing before the end
    lost_ns = kill_ns - take.events[-1].t_ns
    assert lost_ns <= 100_000_000 + SCHEDULING_SLACK_NS, f"lost {lost_ns / 1e6:.1f} ms"
    assert all("truncated last record" in p for p in take.problems)
    assert not any(r["type"] == "end" for r in take.records)
    assert [r["k"] for r in take.records if r["type"] == "frame"] == list(range(sum(r["type"] == "frame" for r in take.records)))


def test_killed_take_with_a_torn_last_record_replays(tmp_path):
    path = tmp_path / "killed.jsonl"
    _record_and_kill(path, 0.4)
    with open(path, "ab") as fh:  # power loss mid-write: half a record at the end
        fh.write(b'{"type":"event","t_ns":12345,"dev')
    take = read_take(path)
    assert len(take.problems) == 1 and "truncated last record" in take.problems[0]
    events, origin, first_ns, end_ns = replay_window(take, 30.0)
    last_logged = max([take.events[-1].t_ns] + [r["t_ns"] for r in take.records])
    assert end_ns == last_logged and origin == take.start_ns  # no end record: the take ends at its last record
    assert list(events) == take.events  # replay_window streams the events


def test_killed_take_replays_through_the_command(tmp_path, waters_dir, capsys):
    from fas_control.cli import main

    path = tmp_path / "killed.jsonl"
    _record_and_kill(path, 0.4)
    with open(path, "ab") as fh:
        fh.write(b'{"type":"ev')
    mapping = tmp_path / "m.toml"
    mapping.write_text('[devices]\nbox = { spec = "sim:hid" }\n\n[[binding]]\ncontrol = "box.x"\ntarget = "jaw"\n')
    rc = main(["replay", str(path), "--mapping", str(mapping), "--face", f"waters:{waters_dir}", "--headless",
               "--speed", "20"])
    err = capsys.readouterr().err
    assert rc == 0, err
    assert "truncated last record" in err and "frames shown" in err
