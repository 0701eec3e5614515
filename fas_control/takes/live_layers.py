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

    def follow(self, player) -> None:
        """The played take's timeline follows the soundtrack's clock (live --audio)."""
        if player is not None and self.layering.loop is None:
            self.engine.clock = player.position_at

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

        baked = bake(pass_log, self.base, self.layering, self.base_path, clock_log=self.engine.clock_log)
        extra = {"layers": {**self.layering.as_dict(), "take": str(self.base_path), "performance": str(pass_log)}}
        written = []
        if self.layering.loop is None:
            write_track_take(self.new, baked.track, extra)
            written.append(self.new)
        else:
            complete = [p for p in sorted(baked.passes) if p > 0]
            for p in complete:
                track = loop_pass_track(baked, self.base, self.layering, p)
                path = self.new.with_name(f"{self.new.stem}.pass-{p}.jsonl")
                write_track_take(path, track, {"layers": {**extra["layers"], "pass": p}})
                written.append(path)
            if written:
                import shutil

                shutil.copyfile(written[-1], self.new)
                written.append(self.new)
        say(f"layers: wrote {', '.join(map(str, written))} (the performance itself: {pass_log})")
        return written


def open_soundtrack(args, header: dict):
    """The --audio player (sound card or clock-only), its entry put in the take header; None without --audio."""
    if not getattr(args, "audio", None):
        return None
    from fas_control.audio.player import open_player
    from fas_control.audio.soundtrack import Soundtrack

    sound = Soundtrack.load(args.audio)
    header["audio"] = sound.header_entry(offset_s=0.0)
    player = open_player(sound)
    print(f"live: soundtrack {args.audio} ({sound.seconds:.2f} s) on the {player.name}", file=sys.stderr)
    return player
