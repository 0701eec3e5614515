"""A show file (issue 12.7): takes placed on one timeline with an optional soundtrack.

    fps = 30
    audio = "song.wav"            # show time 0 is its first sample (paths relative to the show file)
    [[cue]]
    name = "verse"
    take = "verse.jsonl"
    at = 0.0                      # seconds on the show timeline (default: when the previous cue ends)

At show time T the face shows the latest cue that has started (its take's value at T - at); after a
take ends its last frame holds until the next cue."""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from fas_control.errors import ConfigError, FasError
from fas_control.state import FaceState

from .tracks import Track, set_channel, track_from_take

CUE_KEYS = ("name", "take", "at")
TOP_KEYS = ("fps", "audio", "cue", "name", "face", "resolution")


@dataclass
class Cue:
    name: str
    take: Path
    at_s: float
    track: Track

    @property
    def end_s(self) -> float:
        return self.at_s + self.track.duration_s


@dataclass
class Show:
    path: Path
    fps: float
    cues: list[Cue]
    audio: Path | None = None
    resolution: int | None = None

    @property
    def duration_s(self) -> float:
        return max(c.end_s for c in self.cues)

    def start_of(self, cue: str | None) -> float:
        """A start cue as show time: a cue name, or seconds."""
        if cue is None:
            return 0.0
        for c in self.cues:
            if c.name == cue:
                return c.at_s
        try:
            value = float(cue)
        except ValueError:
            raise FasError(f"--from {cue}: no such cue (cues: {', '.join(c.name for c in self.cues)})") from None
        if not math.isfinite(value) or not 0 <= value <= self.duration_s:
            raise FasError(f"--from {cue}: the show is {self.duration_s:.3f} s long")
        return value

    def cue_at(self, t_s: float) -> Cue:
        current = self.cues[0]
        for c in self.cues:
            if c.at_s <= t_s + 1e-12:
                current = c
        return current

    def state_at(self, t_s: float) -> tuple[FaceState, Cue]:
        cue = self.cue_at(t_s)
        state = FaceState()
        for name, value in cue.track.values_at(int(round((t_s - cue.at_s) * 1e9))).items():
            set_channel(state, name, value)
        return state, cue


def timecode(t_s: float, fps: float) -> str:
    """HH:MM:SS:FF at the show's frame rate."""
    frames = int(math.floor(t_s * fps + 1e-9))
    per_s = int(round(fps))
    s, ff = divmod(frames, per_s) if per_s else (frames, 0)
    return f"{s // 3600:02d}:{s // 60 % 60:02d}:{s % 60:02d}:{ff:02d}"


def load_show(path) -> Show:
    from fas_control.configfile import key_lines, parse_toml, read_config_text

    path = Path(path)
    text = read_config_text(path)
    data = parse_toml(text, path)
    lines = key_lines(text)

    def bad(where, field, message):
        return ConfigError(path, lines.line(*where) or 0, field, message)

    for key in data:
        if key not in TOP_KEYS:
            raise bad((key,), key, f"unknown key (known: {', '.join(TOP_KEYS)})")
    fps = data.get("fps", 30)
    if isinstance(fps, bool) or not isinstance(fps, (int, float)) or not 0 < fps <= 1000:
        raise bad(("fps",), "fps", "must be a frame rate above 0 and at most 1000")
    audio = data.get("audio")
    if audio is not None:
        if not isinstance(audio, str):
            raise bad(("audio",), "audio", "must be a file name")
        audio = (path.parent / audio)
        if not audio.exists():
            raise bad(("audio",), "audio", f"{audio}: no such file")
    items = data.get("cue")
    if not isinstance(items, list) or not items:
        raise bad(("cue",), "cue", "a show needs [[cue]] tables (name, take, at)")
    cues, previous_end = [], 0.0
    for i, item in enumerate(items):
        where = ("cue", i)
        for key in item:
            if key not in CUE_KEYS:
                raise bad(where + (key,), f"cue[{i}].{key}", f"unknown key (known: {', '.join(CUE_KEYS)})")
        take = item.get("take")
        if not isinstance(take, str):
            raise bad(where, f"cue[{i}].take", "missing: the take log this cue plays")
        take_path = path.parent / take
        if not take_path.exists():
            raise bad(where + ("take",), f"cue[{i}].take", f"{take_path}: no such take")
        at = item.get("at", previous_end)
        if isinstance(at, bool) or not isinstance(at, (int, float)) or not math.isfinite(at) or at < 0:
            raise bad(where + ("at",), f"cue[{i}].at", "must be seconds, 0 or more")
        if cues and at < cues[-1].at_s:
            raise bad(where + ("at",), f"cue[{i}].at", f"{at} is before the cue above ({cues[-1].at_s})")
        name = str(item.get("name", f"cue{i + 1}"))
        track = track_from_take(take_path)
        cues.append(Cue(name, take_path, float(at), track))
        previous_end = cues[-1].end_s
    resolution = data.get("resolution")
    return Show(path, float(fps), cues, audio, resolution if isinstance(resolution, int) else None)
