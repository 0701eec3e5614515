"""Edit takes channel by channel (each edit writes a new take) and choose among loop passes."""
from __future__ import annotations

import json
import sys
from pathlib import Path

from fas_control.commands import numbers
from fas_control.errors import FasError


def add_arguments(p):
    sub = p.add_subparsers(dest="take_command", required=True)
    c = sub.add_parser("channels", help="a take's channels and where each came from")
    c.add_argument("take")
    for name, helptext in (("thin", "thin a channel to keyframes (Ramer-Douglas-Peucker)"),
                           ("shift", "move a channel in time"), ("scale", "stretch a channel in time"),
                           ("import", "replace a channel with a CSV's t_s,value rows")):
        e = sub.add_parser(name, help=helptext)
        e.add_argument("take")
        e.add_argument("channel", help="AU12, L12, jaw, muscle:NAME, emotion:NAME")
        if name == "thin":
            e.add_argument("--error", type=float, default=0.01, help="largest difference kept out (value units)")
        elif name == "shift":
            e.add_argument("seconds", type=float, help="later by this much (negative: earlier)")
        elif name == "scale":
            e.add_argument("factor", type=float, help="2: twice as slow")
            e.add_argument("--about", type=float, default=0.0, metavar="S", help="the time that stays put")
        else:
            e.add_argument("csv")
        e.add_argument("--out", required=True, help="the new take (the take itself is never changed)")
    x = sub.add_parser("export", help="a channel as CSV (t_s,value per frame)")
    x.add_argument("take")
    x.add_argument("channel")
    x.add_argument("--csv", required=True)
    a = sub.add_parser("from-audio", help="a take whose channel (the jaw) follows a soundtrack's envelope")
    a.add_argument("audio", help="WAV, FLAC or OGG")
    a.add_argument("--target", default="jaw", help="the channel it drives (default jaw)")
    a.add_argument("--gain", type=float, default=2.0, help="the channel's whole range per unit of envelope above the threshold (default 2)")
    a.add_argument("--threshold", type=float, default=0.02, help="envelope below this: closed (default 0.02)")
    a.add_argument("--attack", type=float, default=0.01, metavar="S", help="attack time constant (default 0.01 s)")
    a.add_argument("--release", type=float, default=0.08, metavar="S", help="release time constant (default 0.08 s)")
    a.add_argument("--fps", type=numbers.fps, default=60.0)
    a.add_argument("--into", metavar="TAKE", help="add the channel to this take's channels (TAKE is not changed)")
    a.add_argument("--out", required=True)
    v = sub.add_parser("example-voice", help="write a speech-like test soundtrack (WAV) to try the audio commands")
    v.add_argument("out", help="the WAV file to write")
    v.add_argument("--seconds", type=float, default=4.0)
    ls = sub.add_parser("list", help="the loop passes recorded for a take (NEW.pass-N.jsonl)")
    ls.add_argument("take")
    ch = sub.add_parser("choose", help="make pass N the take (NEW := NEW.pass-N.jsonl)")
    ch.add_argument("take")
    ch.add_argument("number", type=int)


def passes(take: Path) -> dict[int, Path]:
    found = {}
    for path in take.parent.glob(f"{take.stem}.pass-*.jsonl"):
        number = path.name[len(take.stem) + len(".pass-"):-len(".jsonl")]
        if number.isdigit():
            found[int(number)] = path
    return dict(sorted(found.items()))


def _out(args) -> Path:
    out = Path(args.out)
    if out.exists() and out.resolve() == Path(args.take).resolve():
        raise FasError(f"--out {out}: an edit writes a new take; the take itself is never changed")
    from fas_control.paths import unused_path

    out, note = unused_path(out)
    if note:
        print(f"take: {note}", file=sys.stderr)
    return out


def run(args):
    from fas_control.takes import edits
    from fas_control.takes.tracks import track_from_take, write_track_take

    cmd = args.take_command
    if cmd in ("list", "choose"):
        found = passes(Path(args.take))
        if cmd == "list":
            if not found:
                raise FasError(f"{args.take}: no loop passes ({Path(args.take).stem}.pass-N.jsonl) next to it")
            for n, path in found.items():
                track = track_from_take(path)
                live = sorted(c for c, s in track.sources.items() if s.get("from") == "live")
                layers = track.header.get("layers") if isinstance(track.header.get("layers"), dict) else {}
                covers = layers.get("covers")
                part = "" if not covers else (f"  {'whole' if layers.get('whole') else 'partial'}: "
                                              f"{covers[0]:.2f}-{covers[1]:.2f} s")
                print(f"pass {n}: {path}  {track.duration_s:.2f} s  live: {', '.join(live) or '-'}{part}")
            return 0
        if args.number not in found:
            raise FasError(f"{args.take}: no pass {args.number} (passes: {', '.join(map(str, found)) or 'none'})")
        import shutil

        shutil.copyfile(found[args.number], args.take)
        print(f"take: {args.take} is now pass {args.number} ({found[args.number]})", file=sys.stderr)
        return 0
    if cmd == "from-audio":
        return _from_audio(args)
    if cmd == "example-voice":
        from fas_control.audio.voice import write_speech_like

        out = write_speech_like(args.out, args.seconds)
        print(f"take: wrote {out} ({args.seconds:g} s of speech-like test sound)", file=sys.stderr)
        return 0
    track = track_from_take(args.take)
    if cmd == "channels":
        for name in sorted(track.channels):
            print(f"{name}: {json.dumps(track.sources.get(name, {}), sort_keys=True)}")
        return 0
    if cmd == "export":
        edits.export_csv(track, args.channel, args.csv)
        return 0
    note = ""
    if cmd == "thin":
        track, kept = edits.thin(track, args.channel, args.error)
        note = f" ({kept} keyframes of {len(track.times_ns)} frames)"
    elif cmd == "shift":
        track = edits.shift(track, args.channel, args.seconds)
    elif cmd == "scale":
        track = edits.scale(track, args.channel, args.factor, args.about)
    else:
        track = edits.import_csv(track, args.channel, args.csv)
    out = _out(args)
    write_track_take(out, track, {"edited_from": str(args.take)})
    print(f"take: wrote {out}{note}", file=sys.stderr)
    return 0


def _from_audio(args) -> int:
    """take from-audio: the envelope channel as a new take (or added to --into's channels)."""
    import numpy as np

    from fas_control.audio.jaw import JawSettings, audio_track
    from fas_control.audio.soundtrack import Soundtrack
    from fas_control.takes.tracks import track_from_take, write_track_take

    fps = args.fps
    settings = JawSettings(args.gain, args.threshold, args.attack, args.release)
    sound = Soundtrack.load(args.audio)
    track = audio_track(sound, fps, settings, args.target)
    if args.into:
        base = track_from_take(args.into)
        from fas_control.audio.jaw import jaw_values
        from fas_control.takes.tracks import RANGES, channel_kind

        name = next(iter(track.channels))
        merged = base.copy()
        merged.channels[name] = jaw_values(sound, base.times_ns / 1e9, base.fps, settings,
                                           RANGES[channel_kind(name)][1])
        merged.sources[name] = track.sources[name]
        merged.header["audio"] = track.header["audio"]
        track = merged
    args.take = args.into or args.audio
    out = _out(args)
    write_track_take(out, track, {"audio": track.header["audio"]})
    top = float(np.max(next(iter(track.channels.values())))) if args.into is None else None
    print(f"take: wrote {out}" + (f" (peak {top:.3g})" if top is not None else ""), file=sys.stderr)
    return 0
