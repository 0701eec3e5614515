"""The main job: a scripted performance from simulated boxes through the whole pipeline.

A fader box (a simulated nanoKONTROL2) and a microcontroller (a simulated six-pot Arduino on a
pty) perform for a few seconds; the live loop maps, resolves, deforms and renders every frame and
records the take; the take is then replayed offline to `demo.mp4`, and the AU library is rendered
as a contact sheet.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

from fas_control.commands import numbers
from fas_control.paths import config_path

DEMO_MAPPING = "demo.toml"
DEMO_ACTUATORS = "maestro-head.toml"


def summary_start(log_path) -> int | None:
    """The take's start time (its header's start_ns), for the plot's time axis."""
    import json

    with open(log_path) as fh:
        return json.loads(fh.readline()).get("start_ns")


def add_arguments(p):
    p.add_argument("--out", default="out/demo", help="output folder (default out/demo)")
    p.add_argument("--seconds", type=numbers.seconds, default=12.5, help="length of the performance")
    p.add_argument("--live-fps", type=numbers.fps, default=60.0, help="the live loop's frame rate")
    p.add_argument("--fps", type=numbers.fps, default=30.0, help="the video's frame rate")
    p.add_argument("--size", type=numbers.pixels, default=512, help="video frame size in pixels (square)")
    p.add_argument("--resolution", type=numbers.resolution, help="default-face vertex count")
    p.add_argument("--no-sheet", action="store_true", help="skip the AU contact sheet")
    from fas_control.outputs.actuators import add_actuator_arguments

    add_actuator_arguments(p)
    p.add_argument("--no-servos", action="store_true", help="do not drive the simulated Maestro (and no plot)")


def run(args):
    from fas_control.facs.sheet import write_au_sheet
    from fas_control.live import LiveSession
    from fas_control.live.setup import device_specs, open_readers, stop_on_signals
    from fas_control.logs import read_take
    from fas_control.logs.replay import build_pipeline, frame_count, render_to_video, replay_frames
    from fas_control.pipeline import Pipeline

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    mapping_path = config_path("mappings", DEMO_MAPPING)
    log_path = out / "demo-take.jsonl"

    print(f"demo: live take ({args.seconds:g} s, {args.live_fps:g} fps) from a simulated fader box and "
          f"microcontroller -> {log_path}", file=sys.stderr)
    pipeline = Pipeline.build("default", mapping_path=mapping_path, resolution=args.resolution)
    twin, actuators = None, []
    if not args.no_servos:
        from fas_control.outputs.actuators import open_bank
        from fas_control.sim.maestro_box import MaestroBox

        head = args.actuators or config_path("actuators", DEMO_ACTUATORS)
        overrides = args.actuator_output
        if not overrides and not args.actuators:
            twin = MaestroBox()
            overrides = [f"head=maestro:{twin.path}"]
            print(f"demo: driving a simulated Maestro 12 ({head}) on {twin.path}", file=sys.stderr)
        actuators = [open_bank(head, pipeline, overrides)]
    readers = open_readers(device_specs(pipeline.mapping, {}))
    session = LiveSession(pipeline, readers, fps=args.live_fps, record_path=log_path, render=True,
                          actuators=actuators, arm=bool(actuators) and (args.arm or not args.actuators), size=(args.size, args.size),
                          header={"mapping": str(mapping_path), "face": "default", "resolution": args.resolution,
                                  "rig": getattr(pipeline.rig, "name", None)},
                          status_stream=sys.stderr)
    with stop_on_signals(session.stop_event):
        summary = session.run(duration_s=args.seconds)

    plot = None
    if twin is not None:
        import time

        time.sleep(0.2)  # the last servo frames reach the twin
        from fas_control.outputs.plot import plot_servos

        plot = out / "demo-servos.png"
        names = {a.channel: a.name for a in actuators[0].config.actuators}
        plot_servos(list(twin.history), names, plot, t0_ns=summary_start(log_path))
        twin.close()
        print(f"demo: servo plot -> {plot}", file=sys.stderr)
    take = read_take(log_path)
    replay, _ = build_pipeline(take)
    video = out / "demo.mp4"
    print(f"demo: rendering the take offline -> {video}", file=sys.stderr)
    written = render_to_video(replay_frames(take, replay, args.fps), replay.face, video, args.fps, args.size,
                              total=frame_count(take, args.fps), progress=True)
    sheet = None
    if not args.no_sheet:
        sheet = out / "demo-sheet.png"
        print(f"demo: AU contact sheet -> {sheet}", file=sys.stderr)
        write_au_sheet("default", pipeline.library_path, sheet, resolution=args.resolution)

    report = {**summary.as_dict(), "video": str(video), "video_frames": written,
              "sheet": str(sheet) if sheet else None,
              "servo_plot": str(plot) if plot else None, "log": str(log_path), "log_problems": take.problems}
    (out / "summary.json").write_text(json.dumps(report, indent=1) + "\n")
    stats = summary.stats
    print(f"demo: {stats['frames_computed']} frames computed, {stats['frames_rendered']} rendered live at "
          f"{stats['fps']:.1f} fps; input-to-frame latency p50 {stats['latency_p50_ms']:.1f} ms, "
          f"p99 {stats['latency_p99_ms']:.1f} ms; dropped {stats['frames_skipped'] + stats['frames_superseded']}; "
          f"{stats['events']} events; video {written} frames. Summary: {out / 'summary.json'}")
    return 0
