"""Play a show: a list of takes with their soundtrack, from a start cue, with a timecode."""
from __future__ import annotations

import sys
import time

from fas_control.commands import numbers


def add_arguments(p):
    p.add_argument("showfile", help="a show file (TOML: fps, audio, [[cue]] name/take/at; docs/takes.md)")
    p.add_argument("--from", dest="start", metavar="CUE", help="start at this cue (a name, or seconds)")
    p.add_argument("--audio", metavar="FILE", help="the soundtrack (default: the show file's)")
    p.add_argument("--out", metavar="FILE", help="render offline to an MP4 (with the soundtrack) or a PNG folder")
    p.add_argument("--size", type=numbers.pixels, default=512)
    p.add_argument("--resolution", type=numbers.resolution, help="default-face vertex count")
    out = p.add_mutually_exclusive_group()
    out.add_argument("--window", action="store_true", help="show a desktop window")
    out.add_argument("--preview", type=numbers.port, metavar="PORT", help="browser preview on PORT")
    out.add_argument("--headless", action="store_true", help="no display (timing, outputs only)")
    p.add_argument("--output", action="append", metavar="SPEC", help="another sink (osc:, png:, ...)")
    p.add_argument("--seconds", type=numbers.seconds, help="stop after this many seconds")
    p.add_argument("--quiet", action="store_true", help="no status line")
    from fas_control.render import add_gl_argument

    add_gl_argument(p)


def _pipeline(show, args):
    from fas_control.logs import read_source
    from fas_control.logs.replay import build_pipeline

    take = read_source(show.cues[0].take)
    pipeline, _ = build_pipeline(take, resolution=args.resolution or show.resolution)
    pipeline.engine = None  # the show sets the state itself, frame by frame
    return pipeline


def frames(show, pipeline, start_s: float, end_s: float):
    """(k, show time, vertices) on the show's frame grid from start_s."""
    k = 0
    while True:
        t = start_s + k / show.fps
        if t > end_s + 1e-9:
            return
        pipeline.manual_state, _ = show.state_at(t)
        yield k, t, pipeline.vertices()
        k += 1


def run(args):
    from fas_control.takes.show import load_show

    show = load_show(args.showfile)
    audio = args.audio or show.audio
    start = show.start_of(args.start)
    end = show.duration_s if args.seconds is None else min(show.duration_s, start + args.seconds)
    pipeline = _pipeline(show, args)
    platform = None if getattr(args, "gl", "auto") == "auto" else args.gl
    if args.out:
        from fas_control.logs.replay import render_to_video

        gen = ((k, int(t * 1e9), v) for k, t, v in frames(show, pipeline, start, end))
        written = render_to_video(gen, pipeline.face, args.out, show.fps, args.size, platform)
        if audio is not None and str(args.out).lower().endswith((".mp4", ".mov", ".mkv")):
            from fas_control.audio.mux import mux_audio

            mux_audio(args.out, audio, start, written / show.fps)
        if not args.quiet:
            print(f"show: {written} frames from {start:.3f} s -> {args.out}", file=sys.stderr)
        return 0
    return _realtime(show, pipeline, audio, start, end, args, platform)


def _realtime(show, pipeline, audio, start, end, args, platform) -> int:
    """Frames follow the soundtrack's clock (the sound card's, or a clock-only sink's)."""
    import threading

    from fas_control.audio.player import open_player
    from fas_control.audio.soundtrack import Soundtrack
    from fas_control.live.setup import stop_on_signals
    from fas_control.outputs import Frame, open_output
    from fas_control.outputs.driver import FrameDriver
    from fas_control.outputs.preview import PreviewServer
    from fas_control.outputs.window import WindowOutput
    from fas_control.takes.show import timecode

    outputs = []
    if args.window:
        outputs.append(WindowOutput(title=f"fas-control show {args.showfile}"))
    elif args.preview is not None:
        outputs.append(PreviewServer(args.preview))
        print(f"preview: {outputs[-1].url}", file=sys.stderr)
    for spec in args.output or ():
        outputs.append(open_output(spec, fps=show.fps))
    driver = FrameDriver(pipeline.face, outputs, (args.size, args.size), platform=platform)
    player = open_player(Soundtrack.load(audio) if audio is not None else None)
    stop = threading.Event()
    shown = 0
    last_status = 0.0
    t = start
    tty = sys.stderr.isatty()
    try:
        with stop_on_signals(stop):
            player.start(at_s=start)
            while not stop.is_set():
                t = player.position_ns() / 1e9
                if t > end:
                    break
                k = int((t - start) * show.fps)
                pipeline.manual_state, cue = show.state_at(t)
                driver.push(Frame(k, int(t * 1e9), vertices=pipeline.vertices()))
                shown += 1
                if not args.quiet and time.monotonic() - last_status >= (0.1 if tty else 1.0):
                    last_status = time.monotonic()
                    line = f"{timecode(t, show.fps)}  cue {cue.name}  {player.name}"
                    print(("\r" + line) if tty else line, end="" if tty else "\n", file=sys.stderr, flush=True)
                next_t = start + (k + 1) / show.fps
                wait = next_t - player.position_ns() / 1e9
                if wait > 0:
                    stop.wait(wait)
    finally:
        player.close()
        driver.close()
    if not args.quiet:
        print(("\n" if tty else "") + f"show: {shown} frames, {timecode(min(end, t), show.fps)}",
              file=sys.stderr)
    return 0
