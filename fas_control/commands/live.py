"""Live puppeteering: devices in, a living face out, the take logged."""
from __future__ import annotations

import json
import sys

from fas_control.commands import numbers


def add_arguments(p):
    p.add_argument("--device", action="append", metavar="ALIAS=SPEC", help="a device (repeatable); "
                   "default: the mapping's [devices] table")
    p.add_argument("--mapping", required=True, help="mapping file (configs/mappings/*.toml)")
    p.add_argument("--face", default="default", help="default | waters:PATH | mesh:PATH")
    p.add_argument("--resolution", type=numbers.resolution, help="default-face vertex count")
    p.add_argument("--rig", help="rig file (for mesh: faces)")
    p.add_argument("--library", help="AU library (default: configs/au/<face>.toml)")
    p.add_argument("--record", metavar="LOG", help="record the take to this log file (an existing file is kept: "
                   "the take goes to LOG-2, LOG-3, ..., and a line says so); action:record_toggle writes "
                   "takes/take-DATE-TIME.jsonl in the current folder")
    p.add_argument("--fps", type=numbers.fps, default=60.0)
    p.add_argument("--size", type=numbers.pixels, default=512, help="rendered frame size in pixels (square)")
    out = p.add_mutually_exclusive_group()
    out.add_argument("--window", action="store_true", help="show a desktop window")
    out.add_argument("--preview", type=numbers.port, metavar="PORT", help="browser preview on http://127.0.0.1:PORT/")
    out.add_argument("--headless", action="store_true", help="no display output (tests, recording)")
    p.add_argument("--host", default="127.0.0.1", help="preview address (default 127.0.0.1 only)")
    p.add_argument("--video", metavar="FILE", help="also write the rendered frames to an MP4 or PNG folder")
    p.add_argument("--output", action="append", metavar="SPEC", help="another sink, e.g. osc:127.0.0.1:9000 "
                   "or png:FOLDER (repeatable; docs/actuators.md)")
    p.add_argument("--seconds", type=numbers.seconds, help="stop after this many seconds")
    p.add_argument("--summary", metavar="FILE", help="write the take's summary as JSON")
    p.add_argument("--quiet", action="store_true", help="no status line")
    p.add_argument("--stage", type=numbers.port, metavar="PORT", help="the stage: a control surface in the "
                   "browser on http://127.0.0.1:PORT/ (docs/stage.md)")
    p.add_argument("--listen", metavar="ADDR", help="serve the stage on this address too (prints an access token)")
    from fas_control.outputs.actuators import add_actuator_arguments

    add_actuator_arguments(p, arm_tracks=True)
    from fas_control.takes.live_layers import add_arguments as add_layer_arguments

    add_layer_arguments(p)


def run(args):
    from fas_control.live import LiveSession
    from fas_control.outputs.preview import PreviewServer
    from fas_control.outputs.video import VideoOutput
    from fas_control.outputs.window import WindowOutput
    from fas_control.live.setup import device_specs, open_readers, parse_device_args, stop_on_signals
    from fas_control.pipeline import Pipeline

    pipeline = Pipeline.build(args.face, mapping_path=args.mapping, resolution=args.resolution,
                              library_path=args.library, rig_path=args.rig)
    stage = None
    if args.stage is not None:
        from fas_control.stage.live import StageSetup

        stage = StageSetup(pipeline, args.mapping)  # the mapping gets the `web:` device and its bindings
    plan = None
    if getattr(args, "play", None):  # layers: TAKE plays, the armed channels come from the devices
        from fas_control.takes.live_layers import LivePlan

        plan = LivePlan(args, pipeline)
    from fas_control.takes.live_layers import attach_soundtrack, check_without_play, open_soundtrack, take_seconds

    check_without_play(args)

    audio_header = {}
    timeline = open_soundtrack(args, audio_header, plan)  # --audio: the take is stamped on its clock
    specs = device_specs(pipeline.mapping,
                         parse_device_args(args.device))
    outputs = []
    session = None
    try:
        if args.window:
            outputs.append(WindowOutput())
        if args.preview is not None:
            preview = PreviewServer(args.preview, args.host, status=lambda: session.status() if session else {})
            outputs.append(preview)
            print(f"preview: {preview.url}", file=sys.stderr)
        if args.video:
            outputs.append(VideoOutput(args.video, args.fps))
        for spec in args.output or ():
            from fas_control.outputs import open_output

            outputs.append(open_output(spec, fps=args.fps))
        actuators = []
        if args.actuators:
            from fas_control.outputs.actuators import open_bank

            actuators.append(open_bank(args.actuators, pipeline, args.actuator_output))
            outputs.append(actuators[-1])  # closed with the others on a failed start
        readers = open_readers(specs)
        try:
            attach_soundtrack(readers, timeline)  # `audio:` devices follow the soundtrack
        except BaseException:
            for reader in readers.values():
                reader.stop()
            raise
        if stage is not None:
            outputs.append(stage.start(args.stage, readers, args.listen))
    except BaseException:
        for out in outputs:
            out.close()
        raise
    header = {"mapping": str(args.mapping), "face": args.face, "resolution": args.resolution,
              "rig": getattr(pipeline.rig, "name", None)}
    record = None
    if args.record and plan is not None:
        record = plan.pass_log()
        header["layers"] = plan.layering.as_dict()
    elif args.record:
        from fas_control.paths import unused_path

        record, note = unused_path(args.record)
        if note:
            print(f"live: {note}", file=sys.stderr)
    if actuators:
        outputs.remove(actuators[0])
        header["actuators"] = str(args.actuators)
    header.update(audio_header)
    session = LiveSession(pipeline, readers, fps=args.fps, outputs=outputs, record_path=record,
                          actuators=actuators, arm=args.arm is True,
                          lost_device_s=actuators[0].config.lost_device_s if actuators else None,
                          header=header, size=(args.size, args.size),
                          status_stream=None if args.quiet else sys.stderr, timeline=timeline)
    if stage is not None:
        stage.attach(session)
    from fas_control.live.watchdog import ShutdownWatchdog

    from fas_control.live.loop import PARK_TIMEOUT_S
    from fas_control.live.watchdog import SHUTDOWN_TIMEOUT_S

    # from the stop on, 5 s to shut down (plus the time the actuators may take to get home), then stacks + exit
    watchdog = ShutdownWatchdog(session.stop_event, SHUTDOWN_TIMEOUT_S + (PARK_TIMEOUT_S if actuators else 0.0))
    with stop_on_signals(session.stop_event):
        try:
            summary = session.run(duration_s=take_seconds(args, plan, timeline))
        finally:
            if timeline is not None:
                timeline.stop()
    watchdog.finished()
    if plan is not None and summary.logs:
        plan.finish(summary.logs[-1])
    failed = list(summary.stats.get("write_errors") or ())
    if args.summary:
        try:
            with open(args.summary, "w") as fh:
                json.dump(summary.as_dict(), fh, indent=1)
        except OSError as exc:
            failed.append(f"{args.summary}: cannot write the summary: {exc.strerror or exc}")
            print(f"fas-control: error: {failed[-1]}", file=sys.stderr)
    if failed:
        print(f"fas-control: error: the take ran, but {len(failed)} file(s) were not written whole: "
              + "; ".join(failed), file=sys.stderr)
        return 1
    return 0
