"""Stage benchmark (issue 13.4): does the stage cost the show?

The live loop (default face, a fader moving all the time through the `web:` device at 100 Hz,
rendered at --size px) runs headless (the picture rendered and dropped: the baseline, measured in
the same run) and with the stage serving three pages (three headless Chromium tabs, or three
WebSocket clients with --clients). Printed: fps and input-to-rendered latency p50/p99 of each, and
the stage/headless ratio; the target is within 10 % (ratio <= 1.10 for latency, >= 0.90 for fps).
Runs alternate (headless, stage, headless, stage, ...) so a busy neighbour hits both alike.

    .venv/bin/python bench/stage.py [--seconds 8] [--rounds 2] [--size 512] [--resolution N] [--clients]
"""
from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import threading
import time
import warnings
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

FPS = 60.0


def one_run(stage: bool, seconds: float, size: int, resolution, use_browser: bool, nice: int = 0,
            max_fps: float | None = None) -> dict:
    from fas_control.devices import open_device
    from fas_control.live import LiveSession
    from fas_control.outputs.base import Output
    from fas_control.pipeline import Pipeline
    from fas_control.stage.bindings import install
    from fas_control.stage.server import StageServer

    folder = Path(tempfile.mkdtemp(prefix="fas-bench-stage-"))
    mapping = folder / "m.toml"
    mapping.write_text('name = "bench"\n')
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        pipeline = Pipeline.build("default", mapping_path=mapping, resolution=resolution)
    _, alias = install(pipeline, mapping)
    web = open_device("web:", alias=alias)
    outputs, server, browser, clients = [], None, None, []
    if stage:
        server = StageServer(0, pipeline, web, alias, **({"max_fps": max_fps} if max_fps else {}))
        outputs.append(server)
    else:
        outputs.append(Output())  # renders, drops the picture: the same render work as the stage's
    session = LiveSession(pipeline, {alias: web}, fps=FPS, outputs=outputs, size=(size, size), render=True)
    if server is not None:
        server.attach(session)
        if use_browser:
            from tests.browser import Browser

            browser = Browser(nice=nice)
            pages = [browser.open(server.url) for _ in range(3)]
            for page in pages:
                page.wait("document.querySelector('#stats').textContent.includes('fps')", timeout=60)
            time.sleep(2.0)  # the browser settles after loading three pages
        else:
            clients = [_client(server.url) for _ in range(3)]
    result = {}
    runner = threading.Thread(target=lambda: result.update(summary=session.run(duration_s=seconds + 1.0)))
    runner.start()
    time.sleep(1.5)  # warm up: the first frames are not measured
    session.stats.__init__()
    start, j = time.monotonic(), 0
    while time.monotonic() - start < seconds:
        web.move("AU12", (j % 200) / 200)  # a saw: every sample a new value
        j += 1
        time.sleep(max(0.0, start + j / 100.0 - time.monotonic()))
    stats = session.stats.as_dict()
    runner.join(30)
    images = server.images_sent if server is not None else 0
    for c in clients:
        c.stop()
    if browser is not None:
        browser.close()
    return {"fps": stats["fps"], "p50": stats["latency_p50_ms"], "p99": stats["latency_p99_ms"],
            "images": images / seconds, "vertices": len(pipeline.face.vertices)}


class _client:
    """A page without a browser: a WebSocket client reading everything the stage sends."""

    def __init__(self, url: str):
        from websockets.sync.client import connect

        self.ws = connect(url.replace("http://", "ws://").split("?")[0] + "ws", max_size=2**24).__enter__()
        self.thread = threading.Thread(target=self._read, daemon=True)
        self.thread.start()

    def _read(self):
        try:
            for _ in self.ws:
                pass
        except Exception:  # noqa: BLE001 - closed
            pass

    def stop(self):
        self.ws.close()
        self.thread.join(5)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=8.0)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--size", type=int, default=512)
    ap.add_argument("--resolution", type=int, default=None, help="default-face vertex count")
    ap.add_argument("--clients", action="store_true", help="WebSocket clients instead of Chromium tabs")
    ap.add_argument("--browser-nice", type=int, default=0, help="run Chromium at this nice level (a browser that "
                    "gives way to the show, as on a machine of its own)")
    ap.add_argument("--max-fps", type=float, help="the stage's picture rate limit (default: the stage's own)")
    args = ap.parse_args(argv)
    from tests.browser import CHROMIUM

    use_browser = not args.clients and CHROMIUM is not None
    runs = {False: [], True: []}
    for _ in range(args.rounds):
        for stage in (False, True):
            runs[stage].append(one_run(stage, args.seconds, args.size, args.resolution, use_browser,
                                       args.browser_nice, args.max_fps))
    med = {s: {k: statistics.median(r[k] for r in rs) for k in ("fps", "p50", "p99", "images")} for s, rs in runs.items()}
    h, s = med[False], med[True]
    who = ("3 Chromium tabs" + (f" (nice {args.browser_nice})" if args.browser_nice else "")
           if use_browser else "3 WebSocket clients")
    print(f"stage bench: {runs[False][0]['vertices']} vertices, {args.size} px, {FPS:.0f} fps target, "
          f"fader at 100 Hz, {args.rounds} x {args.seconds:.0f} s each (medians)")
    print(f"{'':28}{'fps':>8}{'lat p50 ms':>12}{'lat p99 ms':>12}{'images/s':>10}")
    print(f"{'headless (baseline)':28}{h['fps']:8.2f}{h['p50']:12.2f}{h['p99']:12.2f}{'':>10}")
    print(f"{'stage, ' + who:28}{s['fps']:8.2f}{s['p50']:12.2f}{s['p99']:12.2f}{s['images']:10.1f}")
    print(f"{'ratio stage/headless':28}{s['fps'] / h['fps']:8.3f}{s['p50'] / h['p50']:12.3f}{s['p99'] / h['p99']:12.3f}")
    ok = s["fps"] / h["fps"] >= 0.9 and s["p50"] / h["p50"] <= 1.1 and s["p99"] / h["p99"] <= 1.1
    print("within 10 % of headless:", "yes" if ok else "NO")
    return 0


if __name__ == "__main__":
    sys.exit(main())
