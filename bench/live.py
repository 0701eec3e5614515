"""Live-loop benchmark (issue 7): render time per size, deform + normals + render, write-to-frame latency, memory.

Every figure is printed next to a baseline measured in the same run, as a ratio:
- render ms/frame at 256, 512 and 1024 px square, default face (30k vertices), changing vertices
  (normals + upload + draw + readback) vs plain pyrender drawing the same mesh, static (its default
  OffscreenRenderer; as bench/render_leak.py);
- the per-frame breakdown at 512 px for the default resolution and a lighter live one: deform
  (`sum`, every muscle active, a new activation every frame), VertexNormals (the call Renderer.render
  makes, its "area" weighting), Renderer.render (normals included) and the frame rate they allow, vs
  the frame period and issue 10's budget (deform + render <= 12 ms); render with the skin shading
  vs the plain metallic-roughness shading ("pbr") in the same run;
- input-to-rendered-frame latency, p50 and p99, from the moment the simulated serial box (a real pty,
  sim/serial_box.py) writes the bytes of a step change until the render thread hands the first frame
  that includes the step to the outputs, through the real SerialReader, mapping, AU resolver,
  deformer and LiveSession at 60 fps; vs the transport floor (pty os.write -> os.read, no parsing,
  bench/devices.py) and vs the fixed-grid floor (what a loop that only samples on its frame
  deadlines could do: transport + the wait for the next deadline, half a period at p50, a whole one
  at p99, + deform + render; the live loop starts a frame at once on an onset, so it can beat it);
- memory over --frames frames (bench/render_leak.py's leak check, 512 px, the live resolution unless
  --memory-resolution: RSS growth vs the RSS after 200 frames, GL object counts flat).
Targets (issue 7, a 2-core machine without a GPU): 60 fps at 512x512 for the default face; p99
latency under one frame period plus 5 ms.

    .venv/bin/python bench/live.py [--quick] [--frames 10000] [--live-resolution 8000] [--gl egl|osmesa]
    .venv/bin/python bench/live.py --breakdown-only [--view three-quarter]   # issue 10's 12 ms budget
"""
from __future__ import annotations

import argparse
import bisect
import contextlib
import io
import os
import re
import shutil
import sys
import tempfile
import threading
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench.devices import pty_floor  # noqa: E402
from bench.render_leak import leak, rss_mib, wobble  # noqa: E402
from fas_control.live.outputs import Output  # noqa: E402
from fas_control.render.gl import choose_platform  # noqa: E402

FPS = 60.0
SIZES = (256, 512, 1024)
BUDGET_MS = 12.0  # issue 10: deform + normals + draw at 512 px, default face, 2 cores, no GPU


# --- timing helpers ------------------------------------------------------------------------------
def median_ms(fn, frames: int, warmup: int = 2) -> float:
    """Median wall time of fn(i) over `frames` calls, in ms (the median shrugs off a busy neighbour)."""
    for i in range(warmup):
        fn(i)
    times = []
    for i in range(frames):
        start = time.perf_counter()
        fn(i)
        times.append(time.perf_counter() - start)
    return float(np.median(times) * 1e3)


def interleaved_ms(fns, frames: int, block: int = 5) -> list[tuple[float, float]]:
    """(median wall ms, mean CPU ms of this process, all threads) per call of each fn(i), timed in
    alternating blocks of `block` calls, so a busy neighbour slows each about equally (the ratio
    between them is the figure to trust; CPU time shows the cost without the wait for a core)."""
    times, cpu = [[] for _ in fns], [0.0 for _ in fns]
    for fn in fns:
        fn(0)
        fn(1)
    for start in range(0, max(frames, block), block):
        for k, fn in enumerate(fns):
            c0 = time.process_time()
            for i in range(start, start + block):
                t0 = time.perf_counter()
                fn(i)
                times[k].append(time.perf_counter() - t0)
            cpu[k] += time.process_time() - c0
    return [(float(np.median(t) * 1e3), c / len(t) * 1e3) for t, c in zip(times, cpu)]


def wobbles(face, n: int = 8) -> list[np.ndarray]:
    """A few different deformations, computed once, so the timed loop only renders."""
    return [wobble(face, k) for k in range(n)]


def plain_pyrender_ms(face, layout, size: int, frames: int) -> float:
    """Plain pyrender, static mesh, default flags (the baseline of bench/render_leak.py)."""
    import pyrender
    import trimesh

    scene = pyrender.Scene(bg_color=(0.3, 0.3, 0.3, 1.0))
    scene.add(pyrender.Mesh.from_trimesh(trimesh.Trimesh(face.vertices, face.faces, process=False)))
    scene.add(pyrender.PerspectiveCamera(yfov=layout.y_fov), pose=layout.camera_pose)
    scene.add(pyrender.DirectionalLight(intensity=3.0), pose=layout.camera_pose)
    plain = pyrender.OffscreenRenderer(size, size)
    try:
        return median_ms(lambda i: plain.render(scene), frames)
    finally:
        plain.delete()


def render_sizes(face, frames: int) -> list[dict]:
    from fas_control.render import Renderer

    rows, shapes = [], wobbles(face)
    for size in SIZES:
        with Renderer(face, size, size) as ours:
            ms = median_ms(lambda i: ours.render(shapes[i % len(shapes)]), frames)
            layout, info = ours.face_scene.layout, f"{ours.platform} / {ours.gl_renderer}"
        rows.append({"size": size, "ours": ms, "plain": plain_pyrender_ms(face, layout, size, frames), "info": info})
        print(f"  render {size}x{size}: ours {rows[-1]['ours']:.2f} ms, plain pyrender {rows[-1]['plain']:.2f} ms",
              flush=True)
    return rows


# --- the per-frame breakdown ---------------------------------------------------------------------
def frame_normals(renderer, normals):
    """The VertexNormals call Renderer.render makes each frame: `area_sums` (not normalised, float32)
    on its own GL path with "area" weighting, else the normalised `__call__`; for a skin cut into a
    per-frame and a static part (render/split.py), the per-frame part's normals."""
    split = getattr(renderer, "_split", None)
    if split is not None:
        return lambda vertices: renderer._split_normals(np.take(vertices, split.drawn, axis=0))
    fast = getattr(renderer, "_draw", None) is not None and hasattr(normals, "area_sums")
    return normals.area_sums if fast and normals.weighting == "area" else normals


def breakdown(resolution: int | None, size: int, frames: int, view: str = "front") -> dict:
    """deform (sum), normals, render (normals included) in ms at `size` for the default face, with
    the skin shading and, as the same run's baselines, the plain metallic-roughness one ("pbr") and
    the whole skin redrawn every frame ("whole": Renderer(moving=False), the renderer before the
    moving/static cut of render/split.py)."""
    from fas_control.model import Deformer, load_face
    from fas_control.render import Renderer, VertexNormals
    from fas_control.render.split import movable_vertices

    face, rig = load_face("default", resolution=resolution)
    deformer = Deformer(face, rig, combine="sum")
    names = deformer.muscle_names
    poses = []  # every muscle active, a different activation each frame, the jaw moving
    for k in range(16):
        acts = {m: 0.5 + 0.4 * np.sin(0.3 * k + i) for i, m in enumerate(names)}
        poses.append((acts, 1.0 + 0.8 * np.sin(0.2 * k)))
    deform_ms = median_ms(lambda i: deformer.deform(*poses[i % len(poses)]), max(frames, 50))
    shapes = [deformer.deform(*p) for p in poses]
    moving = movable_vertices(deformer)  # what the live loop hands its renderer
    with Renderer(face, size, size, view=view, moving=moving) as renderer, \
            Renderer(face, size, size, view=view, shading="pbr", moving=moving) as plain, \
            Renderer(face, size, size, view=view, moving=False) as whole:
        weighting = getattr(getattr(renderer, "_normals", None), "weighting", "area")
        normals = frame_normals(renderer, VertexNormals(face.faces, len(face.vertices), weighting=weighting))
        whole_normals = frame_normals(whole, VertexNormals(face.faces, len(face.vertices), weighting=weighting))
        normals_ms, whole_normals_ms = (t for t, _ in interleaved_ms(
            [lambda i: normals(shapes[i % len(shapes)]), lambda i: whole_normals(shapes[i % len(shapes)])],
            max(frames, 50)))
        (render_ms, render_cpu), (pbr_ms, pbr_cpu), (whole_ms, whole_cpu) = interleaved_ms(
            [lambda i: renderer.render(shapes[i % len(shapes)]), lambda i: plain.render(shapes[i % len(shapes)]),
             lambda i: whole.render(shapes[i % len(shapes)])], frames)
        share = getattr(renderer, "split_share", None)
    return {"vertices": len(face.vertices), "resolution": resolution, "deform": deform_ms, "normals": normals_ms,
            "render": render_ms, "render_pbr": pbr_ms, "render_cpu": render_cpu, "pbr_cpu": pbr_cpu,
            "render_whole": whole_ms, "whole_cpu": whole_cpu, "whole_normals": whole_normals_ms, "share": share}


def print_breakdown(parts, period_ms: float) -> None:
    """The breakdown table: skin shading against the pbr baseline of the same run, and the 12 ms budget."""
    print(f"per-frame breakdown at 512x512 (median ms; frame period {period_ms:.2f} ms; budget "
          f"deform + render <= {BUDGET_MS:g} ms):")
    print(f"{'vertices':>9s} {'deform':>8s} {'normals':>8s} {'render':>8s} {'(draw)':>8s} {'pbr':>8s} "
          f"{'skin/pbr':>8s} {'cpu':>6s} {'pbr cpu':>7s} {'total':>8s} {'fps':>7s} {'fps 2-thr':>9s} {'budget':>7s} "
          f"{'60 fps':>7s}")
    for p in parts:
        total = p["deform"] + p["render"]
        pipelined = max(p["deform"], p["render"])  # loop thread deforms while the render thread draws
        print(f"{p['vertices']:9d} {p['deform']:8.2f} {p['normals']:8.2f} {p['render']:8.2f} "
              f"{p['render'] - p['normals']:8.2f} {p['render_pbr']:8.2f} {p['render'] / p['render_pbr']:8.2f} "
              f"{p['render_cpu']:6.2f} {p['pbr_cpu']:7.2f} "
              f"{total:8.2f} {1e3 / total:7.1f} {1e3 / pipelined:9.1f} "
              f"{'yes' if total <= BUDGET_MS else 'no':>7s} {'yes' if total <= period_ms else 'no':>7s}")
    print("whole skin redrawn every frame (Renderer(moving=False), same run: the baseline of the moving/static cut):")
    print(f"{'vertices':>9s} {'cut':>6s} {'normals':>8s} {'whole':>8s} {'render':>8s} {'(draw)':>8s} {'whole':>8s} "
          f"{'cut/whole':>9s} {'cpu':>6s} {'whole cpu':>9s} {'total':>8s} {'whole':>8s}")
    for p in parts:
        if "render_whole" not in p:
            continue
        share = "-" if p["share"] is None else f"{p['share']:.2f}"
        print(f"{p['vertices']:9d} {share:>6s} {p['normals']:8.2f} {p['whole_normals']:8.2f} {p['render']:8.2f} "
              f"{p['render'] - p['normals']:8.2f} {p['render_whole']:8.2f} {p['render'] / p['render_whole']:9.2f} "
              f"{p['render_cpu']:6.2f} {p['whole_cpu']:9.2f} {p['deform'] + p['render']:8.2f} "
              f"{p['deform'] + p['render_whole']:8.2f}")
    print("  cut = share of the skin's triangles drawn per frame (render/split.py; the rest is in the backdrop);")
    print("  normals / whole = the per-frame normals of the cut / of the whole skin; total / whole = deform + render")
    print("  render = Renderer.render (normals + upload + draw + readback), skin shading; (draw) = render - normals;")
    print("  pbr = the same with the plain metallic-roughness shading (the baseline); skin/pbr = their ratio;")
    print("  cpu, pbr cpu = CPU ms per render summed over this process's threads (llvmpipe draws on several)")
    print("  fps = 1000 / (deform + render); fps 2-thr = 1000 / max(deform, render), the loop's two threads overlapped")


# --- latency through the live loop ---------------------------------------------------------------
class FrameClock(Output):
    """An Output that notes when the render thread hands frame k over (monotonic ns)."""

    def __init__(self):
        self.done: dict[int, int] = {}

    def write(self, k, t_ns, image):
        self.done[k] = time.monotonic_ns()

    def close(self):
        pass


def live_latency(resolution: int | None, size: int, seconds: float, render_ms: float) -> dict:
    """Step changes written into a SerialBox's pty at random phases; write -> first rendered frame with it."""
    from fas_control.live import LiveSession
    from fas_control.live.setup import device_specs, open_readers
    from fas_control.pipeline import Pipeline
    from fas_control.sim.serial_box import SerialBox

    box = SerialBox("text", "idle")
    folder = Path(tempfile.mkdtemp(prefix="fas-bench-live-"))
    mapping = folder / "latency.toml"  # no smoothing, deadband or hysteresis: a step shows at once
    mapping.write_text(f'[devices]\nbox = {{ spec = "serial:{box.path}?protocol=text" }}\n\n'
                       f'[[binding]]\ncontrol = "box.pot0"\ntarget = "AU12"\n')
    with warnings.catch_warnings():  # the default library lacks a few emotions' AUs: not our figure
        warnings.simplefilter("ignore")
        pipeline = Pipeline.build("default", mapping_path=mapping, resolution=resolution)
    readers = open_readers(device_specs(pipeline.mapping, {}))
    clock = FrameClock()
    sent: list[tuple[int, float]] = []  # (write ns, value) per step
    first: dict[int, tuple[int, int]] = {}  # step -> (first frame k that includes it, its deadline)
    unseen = [0]

    def tap(k, t_ns, vertices):  # on the frame loop thread, right after the frame's state was computed
        value = next(iter(pipeline.state.aus.values()), None)
        if value is None:
            return
        n = len(sent)
        for j in range(n - 1, unseen[0] - 1, -1):
            if abs(sent[j][1] - value) < 1e-6:  # step j is in this frame, and so is every step before it
                for i in range(unseen[0], j + 1):
                    first[i] = (k, t_ns)
                unseen[0] = j + 1
                break

    session = LiveSession(pipeline, readers, fps=FPS, outputs=[clock], size=(size, size), frame_taps=[tap])
    rss_before = rss_mib()
    result: dict = {}
    runner = threading.Thread(target=lambda: result.update(summary=session.run()), name="live", daemon=True)
    runner.start()
    reader = next(iter(readers.values()))
    deadline = time.monotonic() + 60
    while (reader.status().state != "connected" or not clock.done) and time.monotonic() < deadline:
        time.sleep(0.01)
    time.sleep(0.5)  # let the loop settle
    period = 1.0 / FPS
    gap = max(2 * period, render_ms / 1e3)  # steps at least a frame and a render apart
    rng = np.random.default_rng(7)
    stats_before = dict(session.stats.as_dict())
    end = time.monotonic() + seconds
    j = 0
    while time.monotonic() < end:
        raw = 100 + (j * 397) % 800  # consecutive steps always differ
        data = box.encode([raw, 0, 0, 0, 0, 0])
        sent.append((time.monotonic_ns(), raw / 1023))
        box.write(data)
        j += 1
        time.sleep(rng.uniform(gap, 2 * gap))  # a random phase against the frame grid
    time.sleep(max(0.3, 3 * render_ms / 1e3))
    stats = session.stats.as_dict()
    session.stop_event.set()
    runner.join(30)
    box.close()
    shutil.rmtree(folder, ignore_errors=True)
    rss_after = rss_mib()

    done = sorted(clock.done.items())
    ks = [k for k, _ in done]
    total, wait, shown = [], [], []
    for step, (t_write, _) in enumerate(sent):
        if step not in first:
            continue
        k, t_deadline = first[step]
        i = bisect.bisect_left(ks, k)
        if i == len(ks):
            continue
        total.append(done[i][1] - t_write)
        wait.append(t_deadline - t_write)
        shown.append(done[i][1] - t_deadline)
    ms = lambda a, q: float(np.percentile(a, q) / 1e6) if len(a) else float("nan")  # noqa: E731
    frames = stats["frames_computed"] - stats_before["frames_computed"]
    rendered = stats["frames_rendered"] - stats_before["frames_rendered"]
    return {"steps": len(sent), "measured": len(total), "p50": ms(total, 50), "p99": ms(total, 99),
            "wait_p50": ms(wait, 50), "wait_p99": ms(wait, 99), "render_p50": ms(shown, 50),
            "render_p99": ms(shown, 99), "arrival_p50": stats["latency_p50_ms"],
            "arrival_p99": stats["latency_p99_ms"], "fps": stats["fps"],
            "rendered_share": rendered / frames if frames else float("nan"),
            "superseded": stats["frames_superseded"], "skipped": stats["frames_skipped"],
            "rss_before": rss_before, "rss_after": rss_after, "vertices": len(pipeline.face.vertices),
            "seconds": seconds}


# --- continuous fader motion (issue 11 point 1; the actuators branch) ---------------------------
def continuous_latency(resolution: int | None, size: int, seconds: float, rate_hz: float = 100.0) -> dict:
    """A pot moving all the time (a new value every 1/rate_hz s, each one new): sample write -> the
    first rendered frame that shows it (or a later sample), through the real reader, LiveSession and
    frame driver at 60 fps; vs the fixed-grid floor measured in the same run (a frame period + the
    frame's own deform + render as the loop did them: deadline -> rendered p50)."""
    from fas_control.live import LiveSession
    from fas_control.live.setup import device_specs, open_readers
    from fas_control.pipeline import Pipeline
    from fas_control.sim.serial_box import SerialBox

    box = SerialBox("text", "idle")
    folder = Path(tempfile.mkdtemp(prefix="fas-bench-cont-"))
    mapping = folder / "continuous.toml"
    mapping.write_text(f'[devices]\nbox = {{ spec = "serial:{box.path}?protocol=text" }}\n\n'
                       f'[[binding]]\ncontrol = "box.pot0"\ntarget = "AU12"\n')
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        pipeline = Pipeline.build("default", mapping_path=mapping, resolution=resolution)
    readers = open_readers(device_specs(pipeline.mapping, {}))
    clock = FrameClock()
    shown: dict[int, tuple[int, float]] = {}  # frame k -> (deadline, value it shows)

    def tap(k, t_ns, vertices):
        value = next(iter(pipeline.state.aus.values()), None)
        if value is not None:
            shown[k] = (t_ns, value)

    session = LiveSession(pipeline, readers, fps=FPS, outputs=[clock], size=(size, size), frame_taps=[tap])
    result: dict = {}
    runner = threading.Thread(target=lambda: result.update(summary=session.run()), name="live", daemon=True)
    runner.start()
    deadline = time.monotonic() + 60
    while (readers["box"].status().state != "connected" or not clock.done) and time.monotonic() < deadline:
        time.sleep(0.01)
    time.sleep(0.5)
    sent: list[tuple[int, int]] = []  # (write ns, raw)
    start = time.monotonic_ns()
    j = 0
    while time.monotonic_ns() - start < seconds * 1e9:
        raw = 1 + j % 1022  # a slow saw: every sample a new value
        sent.append((time.monotonic_ns(), raw))
        box.write(box.encode([raw, 0, 0, 0, 0, 0]))
        j += 1
        time.sleep(max(0.0, (start + j * 1e9 / rate_hz - time.monotonic_ns()) / 1e9))
    time.sleep(0.3)
    session.stop_event.set()
    runner.join(30)
    box.close()
    shutil.rmtree(folder, ignore_errors=True)
    by_raw = {}
    for k in sorted(shown):
        t_deadline, value = shown[k]
        raw = int(round(value * 1023))
        if k in clock.done:
            by_raw.setdefault(raw, []).append((k, clock.done[k], t_deadline))
    total, render = [], []
    done_ks = sorted(clock.done)
    for n, (t_write, raw) in enumerate(sent):
        later = [x for r in range(raw, min(raw + 60, 1023)) for x in by_raw.get(r, []) if x[1] >= t_write]
        if not later or raw > 960:  # a wrap of the saw: skip
            continue
        k, t_done, t_deadline = min(later, key=lambda x: x[1])
        total.append(t_done - t_write)
        render.append(t_done - t_deadline)
    ms = lambda a, q: float(np.percentile(a, q) / 1e6) if len(a) else float("nan")  # noqa: E731
    return {"p50": ms(total, 50), "p99": ms(total, 99), "render_p50": ms(render, 50), "render_p99": ms(render, 99),
            "measured": len(total), "samples": len(sent), "fps": result.get("summary").stats["fps"]
            if result.get("summary") else float("nan"), "vertices": len(pipeline.face.vertices)}


def print_continuous(c: dict) -> None:
    period_ms = 1e3 / FPS
    floor = period_ms + c["render_p50"]
    print(f"continuous fader motion, {c['vertices']} vertices at 512x512, 60 fps ({c['measured']}/{c['samples']} "
          f"samples measured, {c['fps']:.1f} fps):")
    table([("input->rendered p50 ms, continuous motion (vs period + render p50)", c["p50"], floor, "-", None),
           ("input->rendered p99 ms, continuous motion (vs period + render p50)", c["p99"], floor, "< 21.70",
            c["p99"] < 21.7)])
    print(f"  deadline->rendered p50 {c['render_p50']:.2f} p99 {c['render_p99']:.2f} ms")
    print(f"  (at most {FPS:.0f} frames/s while a new sample comes every 10 ms: on a fixed grid a sample waits up to a "
          f"period for its frame, p99 >= ~{period_ms:.1f} + deadline->rendered (the baseline); a frame that waits in its "
          f"slot for the stream's next sample (live/cadence.py) cuts the wait to about one sample interval)")


# --- memory: bench/render_leak.py's leak check ----------------------------------------------------
class _Tee(io.TextIOBase):
    def __init__(self, *streams):
        self.streams = streams

    def write(self, s):
        for stream in self.streams:
            stream.write(s)
        return len(s)

    def flush(self):
        for stream in self.streams:
            stream.flush()


def memory(resolution: int | None, size: int, frames: int) -> dict:
    from fas_control.model.faces.default import make_default_face

    face = make_default_face(resolution)
    captured = io.StringIO()
    start = time.perf_counter()
    with contextlib.redirect_stdout(_Tee(sys.stdout, captured)):
        ok = leak(face, size, frames, every=max(100, frames // 10))
    text = captured.getvalue()
    growth = re.search(r"RSS growth ([-\d.]+) MiB", text)
    base = re.search(r"frame\s+200: rss\s+([\d.]+) MiB", text)
    flat = re.search(r"GL objects flat: (\w+)", text)
    return {"ok": ok, "growth": float(growth.group(1)) if growth else float("nan"),
            "base": float(base.group(1)) if base else float("nan"), "gl_flat": bool(flat and flat.group(1) == "True"),
            "frames": frames, "size": size, "vertices": len(face.vertices), "seconds": time.perf_counter() - start}


# --- report --------------------------------------------------------------------------------------
def fmt(x: float, spec: str = "9.2f") -> str:
    if isinstance(x, (int, float)) and np.isfinite(x):
        return format(x, spec)
    return format("-", ">" + spec.split(".")[0] + "s")  # a NaN or a missing figure


def table(rows) -> None:
    print(f"{'figure':58s} {'measured':>9s} {'baseline':>9s} {'ratio':>7s} {'target':>12s} {'met':>4s}")
    for name, measured, baseline, target, met in rows:
        ratio = measured / baseline if baseline and np.isfinite(baseline) and np.isfinite(measured) else float("nan")
        yes = "-" if met is None else ("yes" if met else "no")
        print(f"{name:58s} {fmt(measured)} {fmt(baseline)} {fmt(ratio, '7.2f')} {target:>12s} {yes:>4s}")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="short runs, for a smoke check")
    parser.add_argument("--frames", type=int, default=None, help="frames of the memory run (default 10000, quick 400)")
    parser.add_argument("--memory-size", type=int, default=512, help="image size of the memory run (default 512)")
    parser.add_argument("--memory-resolution", type=int, default=None,
                        help="default-face vertices for the memory run (default: the live resolution)")
    parser.add_argument("--live-resolution", type=int, default=8000, help="the lighter live resolution (default 8000)")
    parser.add_argument("--seconds", type=float, default=None, help="latency run per resolution (default 15, quick 3)")
    parser.add_argument("--render-frames", type=int, default=None, help="timed frames per render figure (default 30)")
    parser.add_argument("--gl", default=None, help="egl or osmesa (default: auto)")
    parser.add_argument("--continuous-only", action="store_true", help="only the continuous-motion latency figure")
    parser.add_argument("--breakdown-only", action="store_true",
                        help="only the per-frame breakdown at 512 px (deform, normals, render vs the pbr baseline)")
    parser.add_argument("--view", default="front", help="camera view of the breakdown (default front)")
    args = parser.parse_args(argv)
    if args.continuous_only:
        choose_platform(args.gl)
        print_continuous(continuous_latency(None, 512, args.seconds or (3.0 if args.quick else 10.0)))
        return 0
    frames = args.frames if args.frames is not None else (400 if args.quick else 10_000)
    if frames <= 200:
        parser.error("--frames must be above 200 (the leak check's baseline is taken at frame 200)")
    seconds = args.seconds if args.seconds is not None else (3.0 if args.quick else 15.0)
    render_frames = args.render_frames or (5 if args.quick else 30)
    choose_platform(args.gl)
    from fas_control.model.faces.default import DEFAULT_RESOLUTION, make_default_face

    started = time.perf_counter()
    period_ms = 1e3 / FPS
    print(f"bench/live.py: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f}, "
          f"{'quick' if args.quick else 'full'} run", flush=True)

    if args.breakdown_only:
        parts = [breakdown(None, 512, render_frames, args.view), breakdown(args.live_resolution, 512, render_frames, args.view)]
        print()
        print_breakdown(parts, period_ms)
        print(f"default face = {DEFAULT_RESOLUTION} requested vertices; view {args.view}; "
              f"whole run {time.perf_counter() - started:.0f} s, load average now {os.getloadavg()[0]:.2f}")
        return 0 if parts[0]["deform"] + parts[0]["render"] <= BUDGET_MS else 1

    print("render time per frame, default face:", flush=True)
    sizes = render_sizes(make_default_face(None), render_frames)
    print(f"  ({sizes[0]['info']})")

    print("per-frame breakdown at 512x512:", flush=True)
    parts = [breakdown(None, 512, render_frames), breakdown(args.live_resolution, 512, render_frames)]

    print("pty transport floor:", flush=True)
    floor = pty_floor(100 if args.quick else 400, 0.002)
    floor_p50, floor_p99 = (float(np.percentile(floor, q) / 1e6) for q in (50, 99))

    lives = []
    for part in parts:
        print(f"live loop, {part['vertices']} vertices, 512x512 at {FPS:g} fps, {seconds:g} s of steps:", flush=True)
        lives.append(live_latency(part["resolution"], 512, seconds, part["render"]))

    print("continuous fader motion at the default resolution:", flush=True)
    continuous = continuous_latency(None, 512, seconds)

    mem_resolution = args.memory_resolution or args.live_resolution
    print(f"memory over {frames} frames (bench/render_leak.py leak check):", flush=True)
    mem = memory(mem_resolution, args.memory_size, frames)

    print()
    print_breakdown(parts, period_ms)
    print()

    rows = []
    for s in sizes:
        target = f"<= {period_ms:.2f}" if s["size"] == 512 else "-"
        rows.append((f"render {s['size']}x{s['size']} ms/frame, 30k verts (vs plain pyrender)", s["ours"], s["plain"],
                     target, s["ours"] <= period_ms if s["size"] == 512 else None))
    default_live = lives[0]
    for live in lives:
        tag = f"{live['vertices'] // 1000}k verts"
        is_default = live is default_live
        rows.append((f"live fps at 512, {tag} (vs the asked {FPS:g})", live["fps"], FPS,
                     f">= {0.98 * FPS:.1f}" if is_default else "-",
                     live["fps"] >= 0.98 * FPS if is_default else None))
        p = next(x for x in parts if x["vertices"] == live["vertices"])
        design = p["deform"] + p["render"]
        rows.append((f"latency p50 ms write->frame, {tag} (vs fixed-grid floor)", live["p50"],
                     floor_p50 + period_ms / 2 + design, "-", None))
        rows.append((f"latency p99 ms write->frame, {tag} (vs fixed-grid floor)", live["p99"],
                     floor_p99 + period_ms + design, f"< {period_ms + 5:.2f}", live["p99"] < period_ms + 5))
        rows.append((f"latency p99 ms write->frame, {tag} (vs pty floor p99)", live["p99"], floor_p99, "-", None))
    rows.append((f"memory: RSS growth MiB over {mem['frames']} frames (vs RSS at 200)", mem["growth"], mem["base"],
                 "< 16, GL flat", mem["ok"]))
    table(rows)
    print()
    print_continuous(continuous)
    print()
    print(f"transport floor (pty os.write -> os.read): p50 {floor_p50:.3f} ms, p99 {floor_p99:.3f} ms")
    for live in lives:
        print(f"live {live['vertices']} vertices: {live['measured']}/{live['steps']} steps measured; "
              f"write->deadline p50 {live['wait_p50']:.2f} p99 {live['wait_p99']:.2f} ms, "
              f"deadline->rendered p50 {live['render_p50']:.2f} p99 {live['render_p99']:.2f} ms; "
              f"LiveStats arrival->rendered p50 {live['arrival_p50']:.2f} p99 {live['arrival_p99']:.2f} ms; "
              f"{100 * live['rendered_share']:.0f}% of computed frames rendered "
              f"(superseded {live['superseded']}, skipped {live['skipped']}); "
              f"RSS {live['rss_before']:.0f} -> {live['rss_after']:.0f} MiB")
    print(f"memory run: {mem['vertices']} vertices at {mem['size']}x{mem['size']}, GL objects flat: {mem['gl_flat']}, "
          f"{mem['seconds']:.0f} s")
    print(f"default face = {DEFAULT_RESOLUTION} requested vertices; whole run {time.perf_counter() - started:.0f} s, "
          f"load average now {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
