"""Export a take's AUs as OpenFace CSV or its MIDI events as .mid; import a .csv/.mid as a take log."""
from __future__ import annotations

import sys
import warnings

from fas_control.commands import numbers
from fas_control.errors import FasError


def add_arguments(p):
    p.add_argument("source", metavar="SOURCE", help="take log (.jsonl[.gz]), OpenFace CSV (.csv) or MIDI file (.mid)")
    p.add_argument("--openface", metavar="CSV", help="write the AU intensities per frame with OpenFace column names (0-5)")
    p.add_argument("--midi", metavar="MID", help="write the MIDI-originated events as a standard MIDI file")
    p.add_argument("--log", metavar="JSONL", help="write SOURCE as a take log (import a .csv or .mid); .gz compresses")
    p.add_argument("--mapping", help="for --openface: map the events through this mapping instead of the take's")
    p.add_argument("--face", help="for --openface: face spec (its AU library decides the AUs)")
    p.add_argument("--fps", type=numbers.fps, help="for --openface: frame rate (default: the take's, else 30)")
    p.add_argument("--from", dest="from_s", type=numbers.seconds, metavar="T", help="start T seconds into the take")
    p.add_argument("--to", dest="to_s", type=numbers.seconds, metavar="T", help="stop T seconds into the take")
    p.add_argument("--device", default="midi", help="device alias for the events of a .mid file (default midi)")
    p.add_argument("--quiet", action="store_true")


def run(args):
    from fas_control.logs import read_source

    if not (args.openface or args.midi or args.log):
        raise FasError("export: say what to write: --openface CSV, --midi MID and/or --log JSONL")
    take = read_source(args.source, device=args.device)
    say = (lambda *a: None) if args.quiet else (lambda msg: print(f"export: {msg}", file=sys.stderr))
    told = len(take.problems)
    for line in take.problems:
        say(line)
    try:
        return _export(args, take, say)
    finally:  # a streamed take finds its bad records as it goes
        for line in take.problems[told:]:
            say(line)


def _export(args, take, say) -> int:
    if args.log:
        from fas_control.logs import write_take

        target = str(args.log)
        compress = target.endswith(".gz")
        final = write_take(target[:-3] if compress else target, take, compress=compress)
        say(f"{sum(1 for _ in take.iter_events())} events -> {final}")
    if args.midi:
        from fas_control.logs.midifile import write_midi_file

        n = write_midi_file(take.iter_events(), args.midi, take.start_ns, devices=take.header.get("devices"))
        say(f"{n} MIDI events -> {args.midi}")
    if args.openface:
        from fas_control.logs.export import write_openface_csv
        from fas_control.logs.replay import build_pipeline, frame_origin, state_frames

        with warnings.catch_warnings():
            if args.quiet:  # the emotion presets' missing-AU warnings are notes too
                warnings.simplefilter("ignore")
            pipeline, notes = build_pipeline(take, args.mapping, args.face)
        for line in notes:
            say(line)
        fps = args.fps or float(take.header.get("fps") or 30.0)
        frames = ((k, t, state.aus) for k, t, state in state_frames(take, pipeline, fps, args.from_s, args.to_s))
        library = getattr(getattr(pipeline, "resolver", None), "library", None)
        n = write_openface_csv(args.openface, frames, frame_origin(take, fps),
                               extra_aus=[int(a) for a in getattr(library, "aus", {}) or {}])
        say(f"{n} frames of AU intensities -> {args.openface}")
    return 0
