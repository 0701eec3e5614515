"""The stage in a real browser: headless Chromium drives the page served by `fas-control live --stage`."""
from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest

from tests.browser import CHROMIUM, Browser

pytestmark = [pytest.mark.render, pytest.mark.slow,
              pytest.mark.skipif(CHROMIUM is None, reason="needs the Debian package chromium (scripts/setup.sh)")]

ROOT = Path(__file__).resolve().parents[1]
NO_DEVICES = 'name = "stage only"\nface = "default"\n'
MISSING_DEVICE = '''name = "a box that is not there"
[devices]
box = "midi:NoSuchBox"
[[binding]]
control = "box.ch1.cc7"
target = "AU1"
takeover = "pickup"
'''


class Live:
    """`fas-control live --stage 0` in a folder of its own; `.url` once the stage listens."""

    def __init__(self, tmp_path: Path, mapping_text: str | None = None, mapping: Path | None = None, *extra):
        if mapping is None:
            mapping = tmp_path / "mapping.toml"
            mapping.write_text(mapping_text)
        self.mapping = mapping
        self.summary = tmp_path / "summary.json"
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "fas_control.cli", "live", "--mapping", str(mapping), "--stage", "0",
             "--headless", "--size", "256", "--fps", "30", "--seconds", "90", "--summary", str(self.summary), *extra],
            cwd=tmp_path, stderr=subprocess.PIPE, text=True)
        self.lines = []
        end = time.monotonic() + 60
        self.url = None
        while self.url is None:
            line = self.proc.stderr.readline()
            if not line:
                raise AssertionError("live ended before the stage started:\n" + "".join(self.lines))
            self.lines.append(line)
            if m := re.match(r"stage: (http://\S+)", line):
                self.url = m.group(1)
            assert time.monotonic() < end, "".join(self.lines)
        self.base = self.url.split("?")[0]

    def status(self) -> dict:
        with urllib.request.urlopen(self.base + "status" + self.url[len(self.base):], timeout=10) as r:
            text = r.read().decode()
        return json.loads(text, parse_constant=lambda c: pytest.fail(f"/status is not strict JSON: {c}"))

    def wait_status(self, check, timeout=45.0) -> dict:
        end = time.monotonic() + timeout
        while True:
            status = self.status()
            if check(status):
                return status
            assert time.monotonic() < end, f"/status never showed it: {json.dumps(status)[:2000]}"
            time.sleep(0.1)

    def stop(self) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
        try:
            rc = self.proc.wait(30)
        finally:
            self.lines += self.proc.stderr.readlines()
            self.proc.stderr.close()
        return rc


@pytest.fixture
def browser():
    b = Browser()
    yield b
    b.close()


def set_slider(page, control: str, value: float) -> None:
    """Move an on-screen slider the way a hand does: its value changes and it fires `input`."""
    page.js(f"""(() => {{ const el = document.querySelector('input[data-control="{control}"]');
        el.value = {value}; el.dispatchEvent(new Event('input', {{bubbles: true}})); return true; }})()""")


def test_page_without_devices_moves_the_face_and_records(tmp_path, browser):
    live = Live(tmp_path, NO_DEVICES)
    try:
        page = browser.open(live.url)
        page.wait("document.querySelector('#stats').textContent.includes('fps')")
        page.wait("document.querySelector('input[data-control=\"AU12\"]') !== null")
        page.wait("document.querySelector('.dev[data-alias=stage] .state').textContent === 'connected'")
        assert live.status()["aus"]["12"] == 0.0
        set_slider(page, "AU12", 0.75)
        status = live.wait_status(lambda s: abs(s["aus"].get("12", 0) - 0.75) < 1e-9)
        assert status["muscles"]["zygomatic_major_left"] > 0  # the AU reached the muscles
        page.wait("document.querySelector('#face').src.startsWith('blob:')")  # the face picture arrived
        assert not status["rec"]
        page.js("document.querySelector('#recbtn').click()")
        status = live.wait_status(lambda s: s["rec"])
        page.wait("document.querySelector('#rec').classList.contains('on')")
        set_slider(page, "AU12", 0.25)
        page.js("document.querySelector('[data-tab=muscle]').click()")
        page.wait("document.querySelector('input[data-control=\"jaw\"]') !== null")
        set_slider(page, "jaw", 0.5)
        final = live.wait_status(lambda s: abs(s["jaw"] - 2.0) < 1e-9 and abs(s["aus"]["12"] - 0.25) < 1e-9)
        take = tmp_path / final["take"]
    finally:
        rc = live.stop()
    assert rc == 0, "".join(live.lines)
    from fas_control.logs import read_take
    from fas_control.logs.replay import build_pipeline

    recorded = read_take(take)
    assert recorded.header["devices"]["stage"] == "web:"
    assert {e.control for e in recorded.events} >= {"AU12", "jaw"}  # (the press that started it came before)
    pipeline, _ = build_pipeline(recorded)  # the take's own copy of the mapping, stage bindings included
    pipeline.feed_frame(list(recorded.events))
    assert pipeline.state.aus["12"] == final["aus"]["12"] and pipeline.state.jaw == final["jaw"]


def test_page_with_devices_shows_strips_and_a_missing_device_reason(tmp_path, browser):
    live = Live(tmp_path, MISSING_DEVICE)
    try:
        page = browser.open(live.url)
        reason = page.wait("document.querySelector('.dev[data-alias=box] .why')?.textContent")
        status = live.status()
        assert status["devices"]["box"]["state"] in ("retrying", "lost")
        assert reason == status["devices"]["box"]["detail"] and reason
        strip = page.wait("document.querySelector('.strip[data-control=\"box.ch1.cc7\"]')?.textContent")
        assert "AU1" in strip
    finally:
        assert live.stop() == 0, "".join(live.lines)


def test_three_pages_and_the_demo_devices(tmp_path, browser):
    live = Live(tmp_path, mapping=ROOT / "configs" / "mappings" / "demo.toml")
    try:
        pages = [browser.open(live.url) for _ in range(3)]
        for page in pages:
            page.wait("document.querySelectorAll('.strip').length > 5")
        status = live.wait_status(lambda s: s["pages"] == 3 and s["devices"]["faders"]["events"] > 0)
        assert status["devices"]["stage"]["detail"] == "3 stage page(s) open"
        # the page may still show the state from before the box connected: wait for it to say so
        assert pages[0].wait("document.querySelector('.dev[data-alias=faders] .state')?.textContent === 'connected'")
    finally:
        assert live.stop() == 0, "".join(live.lines)


def test_au_editor_saves_and_learn_binds_a_moving_fader(tmp_path, browser):
    import shutil

    library = tmp_path / "au.toml"
    shutil.copy(ROOT / "configs" / "au" / "default.toml", library)
    mapping = tmp_path / "demo.toml"
    shutil.copy(ROOT / "configs" / "mappings" / "demo.toml", mapping)
    live = Live(tmp_path, None, mapping, "--library", str(library))
    try:
        page = browser.open(live.url)
        page.wait("document.querySelectorAll('#edit-au option').length > 5")
        page.js("document.querySelector('[data-tab=editor]').click()")
        page.js("document.querySelector('#edit-au').value = '12'; document.querySelector('#edit-open').click()")
        page.wait("document.querySelector('#edit-sliders input[data-control=\"muscle:zygomatic_major_left\"]') !== null")
        # the editor put AU12's muscles on the sliders: the face shows them
        live.wait_status(lambda s: s["muscles"].get("zygomatic_major_left", 0) > 0.1)
        set_slider(page, "muscle:zygomatic_major_left", 0.9)
        live.wait_status(lambda s: abs(s["muscles"]["zygomatic_major_left"] - 1.8) < 0.05)
        page.js("document.querySelector('#edit-save').click()")
        live.wait_status(lambda s: any("saved AU 12" in m for m in s["messages"]))
        assert (tmp_path / "au.toml.bak").exists()
        from fas_control.facs import load_library

        assert load_library(library).aus[12].muscles["zygomatic_major_left"] == pytest.approx(1.8, abs=0.05)
        # learn: click a target's learn button, then a fader moves (the simulated box plays its script)
        page.js("document.querySelector('[data-tab=AU]').click()")
        page.wait("document.querySelector('button.learn[data-target=\"AU9\"]') !== null")
        page.js("document.querySelector('button.learn[data-target=\"AU9\"]').click()")
        status = live.wait_status(lambda s: any(m.startswith("learned ") and m.split(" -> ")[1].startswith("AU9")
                                                for m in s["messages"]), timeout=40)
        control = [m for m in status["messages"] if m.startswith("learned ")][-1].split()[1]
        import tomllib

        bindings = tomllib.loads(mapping.read_text())["binding"]
        assert [b["target"] for b in bindings if b["control"] == control] == ["AU9"]
        # not recording: the learned binding drives the face at once (its strip shows the new target)
        live.wait_status(lambda s: any(b["control"] == control and b["target"] == "AU9" for b in s["bindings"]))
    finally:
        assert live.stop() == 0, "".join(live.lines)
