"""`fas-control live --play TAKE --arm TARGETS --record NEW` (issue 12): the options, the layered
engine in front of the live mapping, and after the take the complete new take (and loop passes)."""
from __future__ import annotations

import sys
from pathlib import Path

from fas_control.errors import FasError


def add_arguments(p) -> None:
    g = p.add_argument_group("layers (docs/takes.md)")
    g.add_argument("--play", metavar="TAKE", help="play this take; the armed channels come from the devices")
    g.add_argument("--punch", metavar="A:B", help="replace the armed channels only from A to B seconds")
    g.add_argument("--crossfade", type=float, default=0.1, metavar="S",
                   help="crossfade at each punch edge and arm change (default 0.1 s)")
    g.add_argument("--audio", metavar="FILE", help="play this soundtrack from the take's start (WAV/FLAC/OGG; "
                   "no sound card: a clock-only sink); the take's header records it")
    g.add_argument("--loop", metavar="A:B", help="repeat A..B of TAKE; each pass is kept (take list/choose)")


class LivePlan:
    """What --play asks for: the base track, the layering, the pass log the session records to."""

    def __init__(self, args, pipeline):
        from .layering import Layering, layer_pipeline, parse_window
        from .tracks import track_from_take

        if not args.record:
            raise FasError("--play needs --record NEW (the layered take is written there; TAKE is never changed)")
        self.base_path = Path(args.play)
        if self.base_path.resolve() == Path(args.record).resolve():
            raise FasError(f"--record {args.record}: the played take is never overwritten; name a new file")
        self.base = track_from_take(self.base_path)
        given = args.arm if isinstance(args.arm, str) else ""
        armed = [a.strip() for a in given.split(",") if a.strip()]
        self.layering = Layering(armed, parse_window(args.punch) if args.punch else None, args.crossfade,
                                 parse_window(args.loop, "--loop") if args.loop else None)
        self.engine = layer_pipeline(pipeline, self.base, self.layering)
        from fas_control.paths import unused_path

        self.new, note = unused_path(Path(args.record))
        if note:
            print(f"live: {note}", file=sys.stderr)

    def follow(self, timeline) -> None:
        """Under live --audio the live loop stamps frames on the soundtrack's clock; the played take
        starts where the first sample is heard (a sound card's latency after frame 0)."""
        self.layering.lead_s = timeline.lead_ns / 1e9

    def audio_at(self) -> tuple[float, tuple[float, float] | None]:
        """Where the soundtrack starts (the played take's audio offset, plus A with a loop) and the
        section it loops (the take's A:B on the soundtrack)."""
        from fas_control.audio.sync import audio_offset_s

        offset = audio_offset_s(self.base)
        loop = self.layering.loop
        if loop is None:
            return offset, None
        return offset + loop[0], (offset + loop[0], offset + loop[1])

    def pass_log(self) -> Path:
        from fas_control.paths import unused_path

        return unused_path(self.new.with_name(self.new.stem + ".performance.jsonl"))[0]

    def seconds(self, given: float | None) -> float | None:
        """Without --seconds a pass ends with TAKE (a loop runs until stopped)."""
        if given is not None or self.layering.loop is not None:
            return given
        return self.base.duration_s + 1.0 / max(self.base.fps, 1.0)

    def finish(self, pass_log: Path, say=lambda line: print(line, file=sys.stderr)) -> list[Path]:
        """Bake the recorded pass into NEW (and each loop pass into NEW.pass-N.jsonl)."""
        from .layering import bake, loop_pass_track
        from .tracks import write_track_take

        baked = bake(pass_log, self.base, self.layering, self.base_path)
        extra = {"layers": {**self.layering.as_dict(), "take": str(self.base_path), "performance": str(pass_log)}}
        written, chosen = [], ""
        if self.layering.loop is None:
            write_track_take(self.new, baked.track, extra)
            written.append(self.new)
        else:
            complete = [p for p in sorted(baked.passes) if p > 0]
            wholes: list[Path] = []
            for p in complete:
                track = loop_pass_track(baked, self.base, self.layering, p)
                path = self.new.with_name(f"{self.new.stem}.pass-{p}.jsonl")
                shown = baked.track.positions[baked.passes[p]]  # the section's part this pass played
                covers = [round(float(shown.min()) / 1e9, 6), round(float(shown.max()) / 1e9, 6)]
                whole = covers[0] - self.layering.loop[0] <= 1.5 / track.fps and \
                    self.layering.loop[1] - covers[1] <= 1.5 / track.fps
                more = {"layers": {**extra["layers"], "pass": p, "covers": covers, "whole": bool(whole)}}
                if isinstance(track.header.get("audio"), dict):  # a pass lies on the played take's timeline
                    from fas_control.audio.sync import audio_offset_s

                    more["audio"] = {**{k: v for k, v in track.header["audio"].items() if k != "loop"},
                                     "offset_s": audio_offset_s(self.base)}
                write_track_take(path, track, more)
                written.append(path)
                if whole or not wholes:
                    wholes.append(path)
            if written:
                import shutil

                shutil.copyfile(wholes[-1], self.new)  # the last pass that played the whole section
                written.append(self.new)
                chosen = f"; {self.new} is {wholes[-1].name} (take choose {self.new} N picks another)"
        say(f"layers: wrote {', '.join(map(str, written))} (the performance itself: {pass_log}){chosen}")
        return written


def take_seconds(args, plan: LivePlan | None, timeline) -> float | None:
    """How long the live take runs: --seconds; else a pass ends with TAKE (a loop runs until stopped),
    and a take with only a soundtrack ends with it; None: until stopped."""
    if plan is not None:
        return plan.seconds(args.seconds)
    if args.seconds is None and timeline is not None:
        return timeline.sink.soundtrack.seconds - timeline.at_s
    return args.seconds


def check_without_play(args) -> None:
    """--punch and --loop act on a played take: without --play they are an error, not ignored."""
    given = [o for o, v in (("--punch", getattr(args, "punch", None)), ("--loop", getattr(args, "loop", None))) if v]
    if given and not getattr(args, "play", None):
        raise FasError(f"{' and '.join(given)}: {'needs' if len(given) == 1 else 'need'} --play TAKE "
                       "(the take whose section is replaced or repeated)")


def open_soundtrack(args, header: dict, plan: LivePlan | None = None, sink=None):
    """The --audio timeline (on the sound card, else a clock-only sink; or `sink`), its entry put in
    the take header; None without --audio. The live loop starts it with frame 0."""
    if not getattr(args, "audio", None):
        return None
    from fas_control.audio.player import open_player
    from fas_control.audio.soundtrack import Soundtrack

    sound = Soundtrack.load(args.audio)
    timeline = soundtrack_timeline(sink or open_player(sound), header, plan)
    print(f"live: soundtrack {args.audio} ({sound.seconds:.2f} s) on the {timeline.sink.name}", file=sys.stderr)
    return timeline


def soundtrack_timeline(sink, header: dict, plan: LivePlan | None = None):
    """An AudioTimeline on `sink` (from the played take's start, or its loop), the header's audio entry."""
    from fas_control.audio.timeline import AudioTimeline

    at, loop = plan.audio_at() if plan is not None else (0.0, None)
    sink.prepare()
    timeline = AudioTimeline(sink, at, loop)
    header["audio"] = {**sink.soundtrack.header_entry(offset_s=timeline.offset_s),
                       **({"loop": list(loop)} if loop else {}), "clock": sink.name}
    if plan is not None:
        plan.follow(timeline)
    return timeline


def attach_soundtrack(readers: dict, timeline) -> None:
    """Give the `audio:` devices the soundtrack's timeline they follow (FasError without --audio)."""
    for alias, reader in readers.items():
        follow = getattr(reader, "follow_soundtrack", None)
        if follow is None:
            continue
        if timeline is None:
            raise FasError(f"{alias}={reader.spec}: follows the soundtrack: give --audio FILE")
        follow(timeline)
