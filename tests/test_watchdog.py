"""The shutdown watchdog (issue 15.10): a shutdown that hangs dumps every thread's stack and exits."""
from __future__ import annotations

import subprocess
import sys
import time

HANGS = """
import threading, time
from fas_control.live.watchdog import ShutdownWatchdog
stop = threading.Event()
ShutdownWatchdog(stop, timeout=1.0)
def stuck_reader_stop():
    threading.Event().wait()  # a device that never lets go
stop.set()
worker = threading.Thread(target=stuck_reader_stop, name="reader:stuck")
worker.start()
worker.join()
"""

FINISHES = """
import threading, time
from fas_control.live.watchdog import ShutdownWatchdog
stop = threading.Event()
dog = ShutdownWatchdog(stop, timeout=0.5)
stop.set()
dog.finished()
time.sleep(1.0)  # other work after a clean shutdown is not cut short
print("done")
"""


def test_a_hung_shutdown_leaves_every_stack_and_exits():
    start = time.monotonic()
    result = subprocess.run([sys.executable, "-c", HANGS], capture_output=True, text=True, timeout=60)
    assert result.returncode == 3
    assert time.monotonic() - start < 30
    assert "did not finish within 1 s" in result.stderr
    assert "most recent call first" in result.stderr and "stuck_reader_stop" in result.stderr


def test_a_finished_shutdown_stands_the_watchdog_down():
    result = subprocess.run([sys.executable, "-c", FINISHES], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0 and result.stdout.strip() == "done"
