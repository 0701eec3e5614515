"""Layering a live pass over a played-back take (issue 12): armed channels come from the live
mapping, the rest from the take; a punch window and arm/disarm changes fade over `fade_s` so no
channel jumps; with soft takeover an armed channel starts from the played-back value.

`LayeredEngine` stands in for the pipeline's MappingEngine (same interface); `bake` replays a
recorded pass through it to the complete new take (a channel take, fas_control.takes.tracks)."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fas_control.errors import FasError
from fas_control.state import FaceState

from .tracks import Track, canonical, set_channel, state_channels

NS_PER_S = 1_000_000_000
DEFAULT_FADE_S = 0.1
TRACK_ACTIONS = ("arm_track", "disarm_track", "toggle_track")  # mapping actions, slot = the channel


def parse_window(text: str, option: str = "--punch") -> tuple[float, float]:
    """`A:B` in seconds, 0 <= A < B; FasError naming the option otherwise."""
    a, sep, b = str(text).partition(":")
    try:
        start, end = float(a), float(b)
    except ValueError:
        raise FasError(f"{option} {text}: expected START:END in seconds, e.g. 12.0:14.5") from None
    if not sep or not (math.isfinite(start) and math.isfinite(end)) or start < 0 or end <= start:
        raise FasError(f"{option} {text}: expected START:END in seconds with 0 <= START < END")
    return start, end


def ramp(t_ns: int, on_ns: float, off_ns: float, fade_ns: float) -> float:
    """0..1: rises over [on, on + fade], falls over [off - fade, off] (a window shorter than two
    fades peaks below 1); 0 outside [on, off]."""
    if t_ns <= on_ns or t_ns >= off_ns:
        return 0.0
    if fade_ns <= 0:
        return 1.0
    return min(1.0, (t_ns - on_ns) / fade_ns, (off_ns - t_ns) / fade_ns)


def arm_weight(t_ns: int, on_ns: float, off_ns: float, fade_ns: float) -> float:
    """0..1 for a channel armed at on_ns and disarmed at off_ns (either may be infinite): rises over
    [on, on + fade], falls over [off, off + fade] (a button press never jumps the face)."""
    if fade_ns <= 0:
        return 1.0 if on_ns <= t_ns < off_ns else 0.0
    up = 1.0 if on_ns == -math.inf else (t_ns - on_ns) / fade_ns
    down = 1.0 if off_ns == math.inf else 1.0 - (t_ns - off_ns) / fade_ns
    return min(1.0, max(0.0, min(up, down)))


@dataclass
class Layering:
    """What a pass replaces: `armed` channels, inside `punch` (seconds, None: the whole take), with
    `fade_s` crossfades; `loop` (seconds) repeats a section of the take for rehearsal passes."""

    armed: list[str]
    punch: tuple[float, float] | None = None
    fade_s: float = DEFAULT_FADE_S
    loop: tuple[float, float] | None = None
    lead_s: float = 0.0  # the take's time at the first live frame (live --audio on a card: minus its latency)

    def __post_init__(self):
        self.armed = [canonical(a) for a in self.armed]
        if not math.isfinite(self.fade_s) or self.fade_s < 0:
            raise FasError(f"--crossfade {self.fade_s}: must be 0 or more seconds")

    def as_dict(self) -> dict:
        return {"armed": list(self.armed), "punch": list(self.punch) if self.punch else None,
                "crossfade_s": self.fade_s, "loop": list(self.loop) if self.loop else None,
                **({"lead_s": self.lead_s} if self.lead_s else {})}


class LayeredEngine:
    """A MappingEngine look-alike: the live engine's armed channels over a played-back Track.

    Time is the live frame time, on the soundtrack's clock under `live --audio` (the live loop stamps
    it so, fas_control/audio/timeline.py): frame 0 (the first tick) shows the take at `lead_ns` (the
    sound card's latency before the first sample is heard: negative; 0 without a card), or the loop's
    start plus `lead_ns` with a loop, whose timeline wraps at its end: each wrap is a new pass, in step
    with the soundtrack restarting at A."""

    def __init__(self, live, base: Track, layering: Layering):
        self.live, self.base, self.layering = live, base, layering
        self.fade_ns = layering.fade_s * NS_PER_S
        known = set(state_channels(live.state))
        unknown = [a for a in layering.armed if a not in known]
        if unknown:
            raise FasError(f"--arm {','.join(unknown)}: not a target of the live mapping "
                           f"(its targets: {', '.join(sorted(known))})")
        self.origin: int | None = None
        self.t_ns: int | None = None
        # per channel: [on_ns, off_ns] intervals on the live clock when it is armed
        self.armed: dict[str, list[list[float]]] = {a: [[-math.inf, math.inf]] for a in layering.armed}
        self._picked: set[tuple[str, int]] = set()

    @property
    def lead_ns(self) -> int:
        return int(round(self.layering.lead_s * NS_PER_S))

    # --- the MappingEngine interface ---------------------------------------------------------
    def __getattr__(self, name):  # layers, selected_slot, non_finite, last_value, continuous...
        return getattr(self.live, name)

    def handle(self, event):
        actions = []
        for action in self.live.handle(event) or ():
            if getattr(action, "name", None) in TRACK_ACTIONS:
                self._arm(action.name, str(action.params.get("slot")), event.t_ns)
            else:
                actions.append(action)
        return actions

    def tick(self, t_ns: int) -> None:
        if self.origin is None:
            self.origin = t_ns
        self.t_ns = t_ns
        self._pick_up(t_ns)
        self.live.tick(t_ns)

    @property
    def state(self) -> FaceState:
        t = self.t_ns if self.t_ns is not None else 0
        position = self.position(t)
        state = FaceState()
        values = self.base.values_at(position) if len(self.base.times_ns) else {}
        for name, value in values.items():
            set_channel(state, name, value)
        live = state_channels(self.live.state)
        for name in self.armed:
            w = self.weight(name, t)
            if w > 0:
                played = values.get(name, 0.0)
                set_channel(state, name, live[name] if w >= 1 else played + (live[name] - played) * w)
        return state

    # --- the timeline ------------------------------------------------------------------------
    def position(self, t_ns: int) -> int:
        """The take time (ns from its frame 0) shown at live time t_ns."""
        elapsed = t_ns - (self.origin if self.origin is not None else t_ns) + self.lead_ns
        loop = self.layering.loop
        if loop is None:
            return elapsed
        a, b = int(loop[0] * NS_PER_S), int(loop[1] * NS_PER_S)
        return a + elapsed if elapsed < 0 else a + elapsed % (b - a)  # before the first sample: not wrapped

    def pass_index(self, t_ns: int) -> int:
        """0 without a loop; with one, which repetition of the section t_ns falls in (1, 2, ...; 0 before
        the soundtrack is heard)."""
        loop = self.layering.loop
        if loop is None or self.origin is None:
            return 0
        elapsed = t_ns - self.origin + self.lead_ns
        return 0 if elapsed < 0 else 1 + elapsed // int((loop[1] - loop[0]) * NS_PER_S)

    def window_weight(self, position: int) -> float:
        punch = self.layering.punch or self.layering.loop
        if punch is None:
            return 1.0
        return ramp(position, punch[0] * NS_PER_S, punch[1] * NS_PER_S, self.fade_ns)

    def weight(self, name: str, t_ns: int) -> float:
        """How much of the live value channel `name` shows at live time t_ns (0: the take's)."""
        armed = max((arm_weight(t_ns, on, off, self.fade_ns) for on, off in self.armed.get(name, ())),
                    default=0.0)
        return armed * self.window_weight(self.position(t_ns)) if armed else 0.0

    def _arm(self, action: str, name: str, t_ns: int) -> None:
        try:
            name = canonical(name)
        except FasError:
            return
        intervals = self.armed.setdefault(name, [])
        on = bool(intervals) and intervals[-1][1] == math.inf
        want = {"arm_track": True, "disarm_track": False}.get(action, not on)
        if want and not on:
            if name not in state_channels(self.live.state):
                return  # the live mapping does not drive it
            intervals.append([t_ns, math.inf])
            self._pick_up(t_ns, force=name)
        elif on and not want:
            intervals[-1][1] = t_ns

    def _pick_up(self, t_ns: int, force: str | None = None) -> None:
        """Soft takeover from the played-back value: when an armed channel starts showing the live
        value (the take's start, a punch-in, an arm), its bindings start at the take's value."""
        position = self.position(t_ns)
        window = self.layering.punch or self.layering.loop
        key = 0 if window is None else (self.pass_index(t_ns) if self.layering.loop else 1)
        if window is not None and not window[0] * NS_PER_S <= position < window[1] * NS_PER_S:
            return
        for name in list(self.armed):
            if (name, key) in self._picked and name != force:
                continue
            self._picked.add((name, key))
            hold(self.live, name, self.base.value(name, position))


def hold(engine, channel: str, value: float) -> None:
    """Set the soft-takeover bindings on `channel` to `value` (the first carries it): their faders pick
    up from there (pickup, scale); jump bindings keep the fader's value."""
    from fas_control.mapping.config import parse_target

    target = parse_target(channel)
    items = getattr(engine, "_by_target", {}).get(target)
    if not items:
        return
    items = [item for item in items if item.binding.takeover != "jump"]  # jump: the fader's value, at once
    if not items:
        return
    for i, item in enumerate(items):
        item.value = value if i == 0 else 0.0
        item.disengage()
    engine._combine(target)


def layer_pipeline(pipeline, base: Track, layering: Layering):
    """Put a LayeredEngine in front of the pipeline's engine; returns it."""
    if pipeline.engine is None:
        raise FasError("layering needs a live mapping")
    engine = LayeredEngine(pipeline.engine, base, layering)
    pipeline.engine = engine
    return engine


@dataclass
class Baked:
    """A baked pass: the Track shown live and, per loop pass, its frames."""

    track: Track
    passes: dict[int, np.ndarray] = field(default_factory=dict)  # pass -> frame indices into track


def bake(pass_log, base: Track, layering: Layering, base_path, mapping=None, face=None) -> Baked:
    """Replay a recorded pass (its live frames, exactly, on the times they were stamped with) through a
    LayeredEngine: the channels it showed."""
    from fas_control.logs import read_source
    from fas_control.logs.replay import build_pipeline, frame_origin
    from fas_control.pipeline import states_from_marks

    take = read_source(pass_log)
    pipeline, _ = build_pipeline(take, mapping_path=mapping, face_spec=face)
    engine = layer_pipeline(pipeline, base, layering)
    origin = frame_origin(take, float(take.header.get("fps") or 60.0))
    times, ks, rows, passes, positions = [], [], [], [], []
    for mark in states_from_marks(take.marked_items(), pipeline):
        times.append(mark.t_ns - origin)
        ks.append(mark.k)
        rows.append(state_channels(pipeline.state))
        passes.append(engine.pass_index(mark.t_ns))
        positions.append(engine.position(mark.t_ns))
    if not rows:
        raise FasError(f"{pass_log}: the pass has no frames (it ended before the first)")
    names = sorted({n for row in rows for n in row} | set(base.channels))
    channels = {n: np.array([row.get(n, 0.0) for row in rows]) for n in names}
    sha = _sha256(base_path)
    sources = {}
    for n in names:
        if n in layering.armed or n in engine.armed:
            sources[n] = {"from": "live", "pass": str(Path(pass_log).name), "take": str(base_path), "sha256": sha,
                          "punch": list(layering.punch) if layering.punch else None,
                          "loop": list(layering.loop) if layering.loop else None,
                          "armed": [[_s(on, origin), _s(off, origin)] for on, off in engine.armed.get(n, ())],
                          "crossfade_s": layering.fade_s}
        else:
            sources[n] = {**base.sources.get(n, {}), "from": "take", "take": str(base_path), "sha256": sha}
    header = {**take.header, "start_ns": origin}  # the new take's frame 0 is the pass's
    track = Track(base.fps if not take.header.get("fps") else float(take.header["fps"]), np.array(times),
                  channels, np.array(ks), sources, header)
    track.positions = np.array(positions, dtype=np.int64)
    by_pass: dict[int, list[int]] = {}
    for i, p in enumerate(passes):
        by_pass.setdefault(p, []).append(i)
    return Baked(track, {p: np.array(i) for p, i in by_pass.items()})


def _s(t, origin) -> float | None:
    return None if not math.isfinite(t) else round((t - origin) / NS_PER_S, 6)


def _sha256(path) -> str | None:
    import hashlib

    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError:
        return None


def loop_pass_track(baked: Baked, base: Track, layering: Layering, pass_no: int) -> Track:
    """A complete take from one loop pass: the take's frames before and after the section, the
    pass's frames (on the take's timeline) inside it."""
    idx = baked.passes[pass_no]
    a, b = (int(x * NS_PER_S) for x in layering.loop)
    live = baked.track
    pos = live.positions[idx]
    before = base.times_ns < pos[0]
    after = base.times_ns > pos[-1]
    times = np.concatenate([base.times_ns[before], pos, base.times_ns[after]])
    channels = {}
    for n in live.channels:
        b_vals = base.channels.get(n, np.zeros(len(base.times_ns)))
        channels[n] = np.concatenate([b_vals[before], live.channels[n][idx], b_vals[after]])
    sources = {n: dict(s, pass_number=pass_no) if s.get("from") == "live" else s for n, s in live.sources.items()}
    return Track(live.fps, times, channels, np.arange(len(times)), sources, live.header)
