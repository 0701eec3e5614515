"""The per-frame computation shared by live input and replay: events -> mapping -> AUs -> muscles -> mesh."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Iterator

import numpy as np

from .errors import FasError
from .events import ControlEvent
from .logs.take import BatchMark, FrameMark
from .paths import config_path
from .state import FaceState

NS_PER_S = 1_000_000_000


def face_kind(face_spec: str) -> str:
    """`default`, `waters` or `mesh`: which shipped AU library belongs to a face spec."""
    return face_spec.split(":", 1)[0].lower()


def default_library_path(face_spec: str) -> Path | None:
    path = config_path("au", f"{face_kind(face_spec)}.toml")
    return path if path.exists() else None


@dataclass
class Pipeline:
    """One face, its rig and deformer, the AU resolver and (optionally) a mapping engine."""

    face: object
    rig: object
    deformer: object
    resolver: object | None = None
    engine: object | None = None
    library_path: Path | None = None
    emotions: dict | None = None
    mapping: object | None = None
    manual_state: FaceState = field(default_factory=FaceState)
    emotions_path: Path | None = None
    bad_states: int = 0  # frames whose state gave no finite mesh (the last good one was shown)
    last_problem: str = ""
    _last_good: np.ndarray | None = field(default=None, repr=False)

    @classmethod
    def build(cls, face_spec: str = "default", mapping_path=None, resolution: int | None = None,
              library_path=None, emotions_path=None, combine: str = "sum", variant: str = "smooth",
              rig_path=None, mapping=None) -> "Pipeline":
        """Load the face, rig, AU library, emotions and mapping named by the options."""
        from .model import Deformer, load_face

        face, rig = load_face(face_spec, resolution=resolution, rig_path=rig_path)
        deformer = Deformer(face, rig, combine=combine, variant=variant)
        library_path = Path(library_path) if library_path else default_library_path(face_spec)
        resolver = None
        library = None
        emotions = None
        if library_path is not None:
            from .facs import Resolver, load_library

            library = load_library(library_path)
            emotions_path = Path(emotions_path) if emotions_path else config_path("emotions.toml")
            emotions = load_emotions_quietly(emotions_path, library) if emotions_path.exists() else None
            if emotions is None:
                emotions_path = None
            resolver = Resolver(library, deformer.muscle_names, deformer.sides, emotions)
        engine = None
        if mapping is None and mapping_path is not None:
            from .mapping import load_mapping

            aus = set(library.aus) if library is not None else None
            emotion_names = set(emotions) if emotions else None
            mapping = load_mapping(mapping_path, muscles=set(deformer.muscle_names), aus=aus,
                                   emotions=emotion_names)
        if mapping is not None:
            from .mapping import MappingEngine

            engine = MappingEngine(mapping)
        return cls(face, rig, deformer, resolver, engine, library_path, emotions, mapping,
                   emotions_path=emotions_path if library_path is not None else None)

    def reload_library(self) -> None:
        """Read the AU library again (after the editor stored an AU)."""
        from .facs import Resolver, load_library

        if self.library_path is not None:
            library = load_library(self.library_path)
            self.resolver = Resolver(library, self.deformer.muscle_names, self.deformer.sides, self.emotions)

    # --- per event / per frame ----------------------------------------------------------------
    def feed(self, event: ControlEvent) -> list:
        """Apply one control event; returns the actions the outside world must carry out."""
        if self.engine is None:
            return []
        return list(self.engine.handle(event) or [])

    def feed_frame(self, events: list[ControlEvent]) -> list:
        """Apply one frame's events coalesced (feed_frame below); returns the actions."""
        return feed_frame(self, events)

    def continuous(self, device: str, control: str) -> bool:
        """Whether a frame may fold the control's events to the latest (MappingEngine.continuous)."""
        return self.engine is None or self.engine.continuous(device, control)

    def tick(self, t_ns: int) -> None:
        """Advance time-based filters (One Euro smoothing) to a frame's time."""
        if self.engine is not None:
            self.engine.tick(t_ns)

    @property
    def state(self) -> FaceState:
        return self.engine.state if self.engine is not None else self.manual_state

    def activations(self) -> tuple[dict[str, float], float]:
        """The muscle activations and jaw value for the current state."""
        state = self.state
        if self.resolver is not None:
            return self.resolver.resolve(state)
        return dict(state.muscles), float(state.jaw)

    def vertices(self, resolved: tuple[dict[str, float], float] | None = None) -> np.ndarray:
        """The deformed mesh (of `resolved`, activations and jaw taken earlier, else of the current
        state); a state that gives no finite mesh (a value the model refuses) is dropped and counted
        in bad_states, and the face keeps its last good shape."""
        activations, jaw = self.activations() if resolved is None else resolved
        numbers = [float(jaw), *map(float, activations.values())]
        if not all(map(math.isfinite, numbers)):
            return self._keep_last("a muscle activation or the jaw is not a finite number")
        try:
            vertices = self.deformer.deform(activations, jaw)
        except (FasError, ValueError) as exc:  # the model refuses a value (outside its range)
            return self._keep_last(str(exc))
        if not np.isfinite(vertices).all():
            return self._keep_last("the deformed mesh is not finite")
        self._last_good = vertices
        return vertices

    def _keep_last(self, why: str) -> np.ndarray:
        self.bad_states += 1
        self.last_problem = why
        return self._last_good if self._last_good is not None else self.face.vertices


def load_emotions_quietly(path: Path, library):
    """The emotion presets, with one warning line (not one per preset) naming the AUs the library lacks."""
    import warnings

    from .facs import load_emotions

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        emotions = load_emotions(path, library)
    lacking = "; ".join(f"{name} {'+'.join(aus)}" for name, aus in emotions.missing.items() if aus)
    if lacking:
        warnings.warn(f"{path}: presets use AUs library {library.rig!r} cannot produce, using the rest: {lacking}",
                      stacklevel=3)
    return emotions


def feed_frame(pipeline, events: list[ControlEvent]) -> list:
    """Feed one frame's events, coalesced (fas_control.events_buffer.coalesce: each continuous
    control's latest value, relative steps summed), as live input and replay both do; returns the
    actions. `pipeline` needs feed(event) and may offer continuous(device, control)."""
    if not events:
        return []
    from .events_buffer import coalesce

    actions = []
    for event in coalesce(events, getattr(pipeline, "continuous", None)):
        actions.extend(pipeline.feed(event) or ())
    return actions


def frame_time(start_ns: int, k: int, fps: float) -> int:
    """The deadline of frame k, in integer monotonic nanoseconds."""
    if float(fps).is_integer():
        return start_ns + (k * NS_PER_S) // int(fps)
    return start_ns + int(round(k * NS_PER_S / fps))


def frames(events: Iterable[ControlEvent], pipeline: Pipeline, fps: float, start_ns: int,
           end_ns: int | None = None, first_ns: int | None = None,
           sample=None, reorder_ns: int = 1_000_000_000) -> Iterator[tuple[int, int, np.ndarray]]:
    """Yield (k, t_ns, sample(pipeline)), vertices by default: frame k, at frame_time(start_ns, k, fps),
    includes exactly the events with t_ns <= its deadline. Frames run until the first one at or past
    end_ns (default: the last event); frames before first_ns take their events but are not yielded.
    `events` is read as a stream: in time order to within reorder_ns (a log's order); equal times
    keep their order. Memory holds reorder_ns of events, not the take."""
    import heapq

    if end_ns is None:
        events = sorted(events, key=lambda e: e.t_ns)  # stable: equal times keep arrival order
        end_ns = events[-1].t_ns if events else start_ns
    source = iter(events)
    waiting: list = []  # (t_ns, arrival, event)
    arrival = 0
    newest = None
    exhausted = False
    k = 0
    while True:
        t = frame_time(start_ns, k, fps)
        while not exhausted and (newest is None or newest <= t + reorder_ns):
            event = next(source, None)
            if event is None:
                exhausted = True
                break
            heapq.heappush(waiting, (event.t_ns, arrival, event))
            arrival += 1
            newest = event.t_ns if newest is None else max(newest, event.t_ns)
        batch = []
        while waiting and waiting[0][0] <= t:
            batch.append(heapq.heappop(waiting)[2])
        feed_frame(pipeline, batch)
        pipeline.tick(t)
        if first_ns is None or t >= first_ns:
            yield k, t, pipeline.vertices() if sample is None else sample(pipeline)
        if t >= end_ns:
            return
        k += 1


def frames_from_marks(items: Iterable[ControlEvent | FrameMark], pipeline: Pipeline,
                      first_ns: int | None = None) -> Iterator[tuple[int, int, np.ndarray]]:
    """Replay a live take exactly: the events logged before each frame mark are that frame's batch
    (fed as the live loop fed them, pipeline.feed_frame), one frame at each logged frame mark."""
    for mark in states_from_marks(items, pipeline):
        if first_ns is None or mark.t_ns >= first_ns:
            yield mark.k, mark.t_ns, pipeline.vertices()


def states_from_marks(items: Iterable[ControlEvent | FrameMark], pipeline: Pipeline) -> Iterator[FrameMark]:
    """Feed a live take's events in the batches the live loop applied them and tick at each frame mark;
    yields each FrameMark with `pipeline.state` as the live loop had it then (nothing is deformed)."""
    batch: list[ControlEvent] = []
    for item in items:
        if isinstance(item, (FrameMark, BatchMark)):  # BatchMark: with actuators, applied on arrival
            feed_frame(pipeline, batch)
            batch = []
            if isinstance(item, FrameMark):
                pipeline.tick(item.t_ns)
                yield item
        else:
            batch.append(item)
