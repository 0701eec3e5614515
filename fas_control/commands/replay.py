"""Replay a take (log, OpenFace CSV or MIDI file) live or offline to a video / PNG folder."""
from __future__ import annotations

import sys
import time
import warnings

from fas_control.commands import numbers


BIG_TAKE_BYTES = 16 << 20


def add_arguments(p):
    p.add_argument("log", metavar="LOG", help="take log (.jsonl[.gz]), OpenFace CSV (.csv) or MIDI file (.mid)")
    p.add_argument("--mapping", help="replay through this mapping instead of the one the take recorded")
    p.add_argument("--face", help="face spec (default: the take's face, else default)")
    p.add_argument("--resolution", type=numbers.resolution, help="default-face vertex count")
    p.add_argument("--rig", help="rig file (for mesh: faces)")
    p.add_argument("--library", help="AU library (default: configs/au/<face>.toml)")
    p.add_argument("--from", dest="from_s", type=numbers.seconds, metavar="T", help="start T seconds into the take")
    p.add_argument("--to", dest="to_s", type=numbers.seconds, metavar="T", help="stop T seconds into the take")
    p.add_argument("--speed", type=numbers.speed, default=1.0, metavar="X", help="play X times faster (default 1)")
    p.add_argument("--fps", type=numbers.fps, help="frame rate (default: the take's, else 30)")
    p.add_argument("--size", type=numbers.pixels, default=512, help="frame size in pixels (square)")
    p.add_argument("--grid", action="store_true", help="frames on the fps time grid even for a live take "
                   "(default there: exactly the frames the live loop computed, from its frame marks)")
    p.add_argument("--out", metavar="FILE", help="render offline, as fast as possible, to an MP4 or a PNG folder")
    p.add_argument("--device", default="midi", help="device alias for the events of a .mid file (default midi)")
    p.add_argument("--openface-scale", type=int, choices=(1, 5), metavar="1|5",
                   help="top of an OpenFace CSV's intensity scale: 5 as OpenFace writes, 1 if already divided "
                        "by 5 (default: detected)")
    out = p.add_mutually_exclusive_group()
    out.add_argument("--window", action="store_true", help="real time: show a desktop window")
    out.add_argument("--preview", type=numbers.port, metavar="PORT", help="real time: browser preview on PORT")
    out.add_argument("--headless", action="store_true", help="real time without display (timing only)")
    p.add_argument("--host", default="127.0.0.1", help="preview address")
    p.add_argument("--quiet", action="store_true", help="no progress bar or notes")
    p.add_argument("--audio", metavar="FILE", help="the soundtrack (WAV/FLAC/OGG): muxed into --out in sync, "
                   "played in real time (docs/takes.md)")
    from fas_control.outputs.actuators import add_actuator_arguments
    from fas_control.render import add_gl_argument
    from fas_control.render.view import add_view_arguments

    add_gl_argument(p)
    add_actuator_arguments(p)
    add_view_arguments(p)


def _load(args):
    from fas_control.logs import read_source
    from fas_control.logs.replay import build_pipeline

    if args.openface_scale and str(args.log).lower().endswith(".csv"):
        from fas_control.logs.openface import read_openface
        take = read_openface(args.log, scale=args.openface_scale)
    else:
        take = read_source(args.log, device=args.device)
    with warnings.catch_warnings():
        if args.quiet:  # the emotion presets' missing-AU warnings are notes too
            warnings.simplefilter("ignore")
        pipeline, notes = build_pipeline(take, args.mapping, args.face, resolution=args.resolution,
                                         library_path=args.library, rig_path=args.rig)
    if not args.quiet:
        for line in take.problems + notes:
            print(f"replay: {line}", file=sys.stderr)
    fps = args.fps or float(take.header.get("fps") or 30.0)
    return take, pipeline, fps


def run(args):
    take, pipeline, fps = _load(args)
    told = len(take.problems)
    try:
        if getattr(args, "actuators", None):
            return replay_actuators(take, pipeline, args)
        if args.out:
            return render_offline(take, pipeline, fps, args)
        return replay_realtime(take, pipeline, fps, args)
    finally:  # a streamed take finds its bad records as it goes
        if not args.quiet:
            for line in take.problems[told:]:
                print(f"replay: {line}", file=sys.stderr)


def render_offline(take, pipeline, fps, args) -> int:
    """Every frame, in order, as fast as the machine can, with a progress bar."""
    from fas_control.logs.replay import frame_count, render_to_video, replay_frames

    exact = False if args.grid else None
    path = getattr(take, "path", None)
    big = args.to_s is None and path is not None and path.exists() and path.stat().st_size > BIG_TAKE_BYTES
    # counting a big take's live frames would read it all once more: its progress bar counts without a total
    total = None if big else frame_count(take, fps, args.from_s, args.to_s, args.speed, exact)
    frames = replay_frames(take, pipeline, fps, args.from_s, args.to_s, args.speed, exact)
    platform = None if getattr(args, "gl", "auto") == "auto" else args.gl
    from fas_control.render.view import view_options

    written = render_to_video(frames, pipeline.face, args.out, fps, args.size, platform, total, not args.quiet,
                              renderer_options=view_options(args))
    if getattr(args, "audio", None):  # the soundtrack, in sync (fas_control/audio/sync.py)
        from fas_control.audio.sync import add_soundtrack

        add_soundtrack(take, args.out, args.audio, fps, written, args.from_s, args.speed)
    if not args.quiet:
        print(f"replay: {written} frames at {fps:g} fps -> {args.out}", file=sys.stderr)
    return 0


def replay_realtime(take, pipeline, fps, args) -> int:
    """Frames at their (speed-scaled) times on the wall clock, to the live outputs; late frames are skipped."""
    from fas_control.live.stats import LiveStats
    from fas_control.logs.replay import replay_frames
    from fas_control.outputs import Frame
    from fas_control.outputs.driver import FrameDriver
    from fas_control.outputs.preview import PreviewServer
    from fas_control.outputs.window import WindowOutput

    outputs = []
    if args.window:
        outputs.append(WindowOutput(title=f"fas-control replay {args.log}"))
    elif args.preview is not None:
        outputs.append(PreviewServer(args.preview, args.host))
        print(f"preview: {outputs[-1].url}", file=sys.stderr)
    stats = LiveStats()
    from fas_control.render.view import view_options

    driver = FrameDriver(pipeline.face, outputs, (args.size, args.size), stats=stats,
                         renderer_options=view_options(args))
    period_ns = 1e9 / fps
    wall0 = first_t = None
    shown = skipped = 0
    player = None
    if getattr(args, "audio", None):  # the soundtrack plays with the first frame (fas_control/audio)
        from fas_control.audio.player import open_player
        from fas_control.audio.soundtrack import Soundtrack
        from fas_control.audio.sync import audio_offset_s

        if float(args.speed) != 1.0:
            from fas_control.errors import FasError

            raise FasError("--audio plays at speed 1 only (drop --speed)")
        player = open_player(Soundtrack.load(args.audio))
    try:
        exact = False if args.grid else None
        for k, t_ns, vertices in replay_frames(take, pipeline, fps, args.from_s, args.to_s, args.speed, exact):
            if wall0 is None:
                wall0, first_t = time.monotonic_ns(), t_ns
                if player is not None:
                    player.start(at_s=audio_offset_s(take) + float(args.from_s or 0.0), start_ns=wall0)
            target = wall0 + (t_ns - first_t)
            now = time.monotonic_ns()
            if player is not None:  # frames follow the soundtrack's clock (a sound card's, not the monotonic one)
                target = now + (t_ns - first_t) - (player.position_ns(now) - int(round(player.at_s * 1e9)))
            if now < target:
                time.sleep((target - now) / 1e9)
            elif now - target > period_ns:
                skipped += 1
                continue
            stats.frame_computed()
            driver.push(Frame(k, t_ns, vertices=vertices))
            shown += 1
    except KeyboardInterrupt:
        pass
    finally:
        if player is not None:
            player.close()
        driver.close()
    if not args.quiet:
        print(f"replay: {shown} frames shown, {skipped} late frames skipped", file=sys.stderr)
    return 0


def replay_actuators(take, pipeline, args) -> int:
    """Drive the actuators in real time from the take: its own actuator evaluations when it has them
    (the same command stream as live, bit for bit), else on the bank's steady grid; then park them."""
    from fas_control.errors import FasError
    from fas_control.live.setup import stop_on_signals
    from fas_control.outputs.actuator_replay import park, replay_to_actuators
    from fas_control.outputs.actuators import open_bank
    from fas_control.outputs.driver import FrameDriver
    from fas_control.outputs.preview import PreviewServer
    from fas_control.outputs.window import WindowOutput

    if args.out or args.from_s is not None or args.to_s is not None:
        raise FasError("--actuators replays the whole take in real time: drop --out, --from and --to")
    import threading

    bank = open_bank(args.actuators, pipeline, args.actuator_output)
    outputs = [bank]
    if args.window:
        outputs.append(WindowOutput(title=f"fas-control replay {args.log}"))
    elif args.preview is not None:
        outputs.append(PreviewServer(args.preview, args.host))
    from fas_control.render.view import view_options

    driver = FrameDriver(pipeline.face, outputs, (args.size, args.size), renderer_options=view_options(args))
    stop = threading.Event()
    try:
        with stop_on_signals(stop):
            n = replay_to_actuators(take, pipeline, driver, speed=args.speed, arm=args.arm, stop=stop)
    finally:
        park(pipeline, driver, bank.last_t + int(1e9 / bank.rate_hz) if bank.last_t is not None else time.monotonic_ns())
        driver.close()
    if not args.quiet:
        print(f"replay: {n} actuator frames sent", file=sys.stderr)
    return 0
