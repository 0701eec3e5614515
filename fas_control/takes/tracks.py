"""A take as tracks: one value per channel (a mapping target: AU12, L12, jaw, muscle:NAME,
emotion:NAME) per frame, and the channel take that stores tracks as an ordinary take log.

A channel take is a normal take: one device `tracks` (spec `take:tracks`) whose controls are the
channel names, bound one to one to their targets by a mapping embedded in the header (input and
output ranges equal, powers of two, so a value passes through bit-exactly). `replay`, `export`
and the live loop treat it like any other take."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fas_control.errors import FasError
from fas_control.events import ABS, ControlEvent
from fas_control.state import FaceState

TRACKS_DEVICE = "tracks"
TRACKS_SPEC = "take:tracks"
RANGES = {"au": (0.0, 1.0), "muscle": (0.0, 2.0), "jaw": (0.0, 4.0), "emotion": (0.0, 1.0)}


def channel_kind(name: str) -> str:
    """au | muscle | emotion | jaw for a channel name (fas_control.mapping.parse_target's forms)."""
    from fas_control.mapping.config import parse_target

    try:
        target = parse_target(name)
    except ValueError as exc:
        raise FasError(f"channel {name!r}: {exc}") from None
    if target.is_action:
        raise FasError(f"channel {name!r}: an action is not a channel")
    return target.kind


def canonical(name: str) -> str:
    """The channel name as str(Target) writes it (au12 -> AU12, r12 -> R12)."""
    from fas_control.mapping.config import parse_target

    try:
        return str(parse_target(name))
    except ValueError as exc:
        raise FasError(f"channel {name!r}: {exc}") from None


def state_channels(state: FaceState) -> dict[str, float]:
    """A FaceState as {channel: value}."""
    out = {(f"AU{k}" if k[0].isdigit() else k): float(v) for k, v in state.aus.items()}
    out.update({f"emotion:{k}": float(v) for k, v in state.emotions.items()})
    out.update({f"muscle:{k}": float(v) for k, v in state.muscles.items()})
    out["jaw"] = float(state.jaw)
    return out


def set_channel(state: FaceState, name: str, value: float) -> None:
    """Write one channel's value into a FaceState."""
    if name == "jaw":
        state.jaw = value
    elif name.startswith("emotion:"):
        state.emotions[name[8:]] = value
    elif name.startswith("muscle:"):
        state.muscles[name[7:]] = value
    else:
        state.aus[name[2:] if name.startswith("AU") else name] = value


@dataclass
class Track:
    """Frames on a timeline: `times_ns` (int64, from the take's frame 0), frame indices `ks`, and
    per channel a float64 array of values; `fps` the frame rate; `sources` where each channel came from."""

    fps: float
    times_ns: np.ndarray
    channels: dict[str, np.ndarray]
    ks: np.ndarray | None = None
    sources: dict = field(default_factory=dict)
    header: dict = field(default_factory=dict)  # the take's header (face, face files...) when read from one

    def __post_init__(self):
        self.times_ns = np.asarray(self.times_ns, dtype=np.int64)
        if self.ks is None:
            self.ks = np.arange(len(self.times_ns), dtype=np.int64)
        for name, values in self.channels.items():
            values = self.channels[name] = np.asarray(values, dtype=np.float64)
            if values.shape != self.times_ns.shape:
                raise FasError(f"channel {name}: {values.size} values for {self.times_ns.size} frames")

    @property
    def duration_s(self) -> float:
        return float(self.times_ns[-1]) / 1e9 if len(self.times_ns) else 0.0

    def index_at(self, t_ns: int) -> int:
        """The frame shown at time t_ns (the last at or before it; the first before the start)."""
        return max(0, int(np.searchsorted(self.times_ns, t_ns, side="right")) - 1)

    def value(self, name: str, t_ns: int, default: float = 0.0) -> float:
        values = self.channels.get(name)
        if values is None or not len(values):
            return default
        return float(values[self.index_at(t_ns)])

    def values_at(self, t_ns: int) -> dict[str, float]:
        i = self.index_at(t_ns)
        return {name: float(v[i]) for name, v in self.channels.items() if len(v)}

    def copy(self, **changes) -> "Track":
        fields = {"fps": self.fps, "times_ns": self.times_ns.copy(), "ks": self.ks.copy(),
                  "channels": {n: v.copy() for n, v in self.channels.items()},
                  "sources": dict(self.sources), "header": dict(self.header)}
        fields.update(changes)
        return Track(**fields)


def open_pipeline(path, mapping=None, face=None):
    """(take, pipeline) for any replay source (a take log, an OpenFace CSV, a MIDI file)."""
    from fas_control.logs import read_source
    from fas_control.logs.replay import build_pipeline

    path = Path(path)
    if not path.exists():
        raise FasError(f"{path}: no such take")
    take = read_source(path)
    pipeline, _ = build_pipeline(take, mapping_path=mapping, face_spec=face)
    return take, pipeline


def track_from_take(path, fps: float | None = None, mapping=None, face=None) -> Track:
    """The take's channels per frame: its own live frames when it has them (the values the live
    loop showed), else the fps grid (default 60). Nothing is deformed."""
    from fas_control.logs.replay import frame_origin, state_frames, uses_frame_marks
    from fas_control.pipeline import states_from_marks

    take, pipeline = open_pipeline(path, mapping, face)
    fps = float(fps or take.header.get("fps") or 60.0)
    times, ks, rows = [], [], []
    if uses_frame_marks(take, fps):
        origin = frame_origin(take, fps)
        for mark in states_from_marks(take.marked_items(), pipeline):
            times.append(mark.t_ns - origin)
            ks.append(mark.k)
            rows.append(state_channels(pipeline.state))
    else:
        origin = frame_origin(take, fps)
        for k, t, state in state_frames(take, pipeline, fps):
            times.append(t - origin)
            ks.append(k)
            rows.append(state_channels(state))
    names = sorted({n for row in rows for n in row})
    channels = {n: np.array([row.get(n, 0.0) for row in rows]) for n in names}
    header = {**take.header, "start_ns": origin}
    sources = header.get("channels") if isinstance(header.get("channels"), dict) else {}
    sources = {n: sources.get(n, {"from": "take", "take": str(path)}) for n in names}
    return Track(fps, np.array(times, dtype=np.int64), channels, np.array(ks, dtype=np.int64), sources, header)


def direct_mapping_text(names) -> str:
    """A mapping binding tracks.CHANNEL to CHANNEL one to one (a value passes through exactly)."""
    lines = ['name = "channel take (tracks bound to their targets)"', "",
             "[devices]", f'{TRACKS_DEVICE} = {{ spec = "{TRACKS_SPEC}" }}', ""]
    for name in names:
        lo, hi = RANGES[channel_kind(name)]
        lines += ["[[binding]]", f'control = "{TRACKS_DEVICE}.{name}"', f'target = "{name}"',
                  f"input = [{lo}, {hi}]", f"output = [{lo}, {hi}]", ""]
    return "\n".join(lines)


def write_track_take(path, track: Track, header: dict | None = None, origin_ns: int | None = None) -> Path:
    """Write a Track as a channel take: a start record, then per frame the channels that changed
    (events at the frame's time) and the frame record; the header says where each channel came from."""
    from fas_control.logs.writer import TakeWriter

    path = Path(path)
    base = dict(track.header)
    base.update(header or {})
    origin = int(origin_ns if origin_ns is not None else base.get("start_ns") or 0)
    names = sorted(track.channels)
    keep = {k: base[k] for k in ("face", "resolution", "rig", "face_files", "audio") if k in base}
    full = {**keep, "devices": {TRACKS_DEVICE: TRACKS_SPEC}, "mapping": f"<channels of {path.name}>",
            "mapping_text": direct_mapping_text(names), "fps": track.fps, "start_ns": origin,
            "channels": {n: track.sources.get(n, {"from": "edit"}) for n in names},
            **{k: v for k, v in (header or {}).items() if k not in ("channels",)}}
    full["start_ns"] = origin
    if header and "channels" in header:
        full["channels"] = header["channels"]
    writer = TakeWriter(path, full)
    writer.write_record("start", t_ns=origin, fps=track.fps)
    last: dict[str, float] = {}
    for i, (t, k) in enumerate(zip(track.times_ns.tolist(), track.ks.tolist())):
        t_abs = origin + int(t)
        events = []
        for name in names:
            v = float(track.channels[name][i])
            if last.get(name) != v:
                last[name] = v
                events.append(ControlEvent(t_abs, TRACKS_DEVICE, name, v, v, ABS))
        if events:
            writer.write_many(events)
        writer.write_record("frame", k=int(k), t_ns=t_abs)
    end = origin + int(track.times_ns[-1]) if len(track.times_ns) else origin
    writer.write_record("end", t_ns=end)
    writer.close()
    return path
