"""The desktop window output, on a real X server (Xvfb), read back from the screen."""
from __future__ import annotations

import os
import shutil
import subprocess
import time

import numpy as np
import pytest

from fas_control.errors import FasError
from fas_control.live.outputs import WindowOutput


@pytest.fixture
def xvfb(monkeypatch):
    if shutil.which("Xvfb") is None:
        pytest.fail("Xvfb not found: install xvfb (scripts/setup.sh does)")
    for number in range(91, 120):
        if not os.path.exists(f"/tmp/.X11-unix/X{number}") and not os.path.exists(f"/tmp/.X{number}-lock"):
            break
    display = f":{number}"
    proc = subprocess.Popen(["Xvfb", display, "-screen", "0", "640x480x24", "-nolisten", "tcp"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 10
    while not os.path.exists(f"/tmp/.X11-unix/X{number}") and time.monotonic() < deadline:
        time.sleep(0.05)
    monkeypatch.setenv("DISPLAY", display)
    yield display
    proc.terminate()
    proc.wait(5)


def test_window_shows_the_frames(xvfb):
    from PIL import ImageGrab

    window = WindowOutput("fas-control test")
    frame = np.zeros((120, 160, 3), dtype=np.uint8)
    frame[..., 0] = 230  # a red picture
    try:
        deadline = time.monotonic() + 10
        while window.shown < 3 and time.monotonic() < deadline:
            window.write(0, 0, frame)
            time.sleep(0.05)
        time.sleep(0.3)
        screen = np.asarray(ImageGrab.grab(xdisplay=xvfb))
    finally:
        window.close()
    assert window.shown >= 3
    red = (screen[..., 0] > 200) & (screen[..., 1] < 40) & (screen[..., 2] < 40)
    assert red.sum() >= 0.9 * 120 * 160, "the frame is not on the screen"


def test_window_without_a_display_says_what_to_do(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(FasError, match="--preview PORT or --headless"):
        WindowOutput()
