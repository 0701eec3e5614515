"""Replay a take through the same pipeline as live input: frames are a pure function of the events."""
from __future__ import annotations

import hashlib
import re
import tempfile
from fractions import Fraction
from pathlib import Path
from typing import Iterator

import numpy as np

from fas_control.errors import FasError
from fas_control.events import ControlEvent

from .take import FrameMark, Take

NS_PER_S = 1_000_000_000
_AU_CONTROL = re.compile(r"([LR]?)AU(\d+)\Z")
_TEMP_PREFIX = "take-mapping-"


def au_mapping(take: Take, known_aus=None):
    """An in-memory fas_control.mapping.Mapping binding each AU control of the take (`AU12`,
    `LAU12`) straight to its AU, linear 0..1: what an OpenFace stream replays through.
    AUs outside known_aus (AU numbers) are left out."""
    from fas_control.mapping import Binding, DeviceEntry, Mapping, parse_target

    pairs = sorted({(e.device, e.control) for e in take.events if _AU_CONTROL.match(e.control)})
    specs = take.header.get("devices") or {}
    devices = {d: DeviceEntry(str(specs.get(d, f"replay:{d}"))) for d in sorted({d for d, _ in pairs})}
    bindings = []
    for device, control in pairs:
        side, number = _AU_CONTROL.match(control).groups()
        if known_aus is None or int(number) in known_aus:
            bindings.append(Binding(device, control, f"{device}.{control}", parse_target(f"{side}AU{int(number)}")))
    return Mapping(Path(f"<AU stream of {take.path or 'take'}>"), "AU stream (direct)", devices, bindings)


def is_au_stream(take: Take) -> bool:
    """True when every event is an AU control (an OpenFace import), so no mapping is needed."""
    return bool(take.events) and all(_AU_CONTROL.match(e.control) for e in take.events)


def mapping_for_take(take: Take, mapping_path=None) -> tuple[Path | None, list[str]]:
    """The mapping file to replay with: --mapping, else the copy embedded in the header (written to
    a temporary file). A path recorded in a log is never opened: a crafted log could name any file.
    None for an AU stream without one."""
    if mapping_path is not None:
        return Path(mapping_path), []
    entry = take.header.get("mapping")
    if isinstance(entry, str):
        entry = {"path": entry, "text": None, "sha256": None}
    if not entry or not isinstance(entry, dict):
        if is_au_stream(take) or not take.events:
            return None, []
        raise FasError(f"{take.path}: the take records no mapping; give --mapping FILE")
    text = entry.get("text")
    if not isinstance(text, str):
        raise FasError(f"{take.path}: the take names mapping {entry.get('path')!r} but holds no copy of it; "
                       f"give --mapping FILE (a path in a log is not opened on its own)")
    return _temporary(text, ".toml"), []


def _temporary(text: str, suffix: str) -> Path:
    fd, tmp = tempfile.mkstemp(prefix=_TEMP_PREFIX, suffix=suffix)
    with open(fd, "w", encoding="utf-8") as fh:
        fh.write(text)
    return Path(tmp)


def _is_temporary(path) -> bool:
    path = Path(path)
    return path.name.startswith(_TEMP_PREFIX) and path.parent == Path(tempfile.gettempdir())


FACE_FILES = {"library": "library_path", "rig": "rig_path", "emotions": "emotions_path"}


def recorded_face_files(take: Take, options: dict, face_spec: str) -> list[str]:
    """Fill options with temporary copies of the AU library, rig and emotion presets the take
    embeds (issue 14.8: replay with what was recorded), unless the user named a file; notes say
    where the current shipped file differs. A path recorded in the log is never opened."""
    from fas_control.pipeline import default_library_path
    from fas_control.paths import config_path

    notes = []
    embedded = take.header.get("face_files")
    embedded = embedded if isinstance(embedded, dict) else {}
    current = {"library": default_library_path(face_spec), "emotions": config_path("emotions.toml"),
               "rig": config_path("rigs", f"{face_spec.split(':', 1)[0]}.toml")}
    for kind, option in FACE_FILES.items():
        if options.get(option) is not None:
            continue
        entry = embedded.get(kind)
        text = entry.get("text") if isinstance(entry, dict) else None
        if not isinstance(text, str):
            continue
        options[option] = _temporary(text, ".toml")
        shipped = current.get(kind)
        if shipped is not None and shipped.exists():
            digest = hashlib.sha256(shipped.read_bytes()).hexdigest()
            if digest != entry.get("sha256"):
                notes.append(f"{kind} {shipped} changed since the take; replaying with the copy in the log "
                             f"(--{'library' if kind == 'library' else kind} FILE to choose another)"
                             if kind != "emotions" else
                             f"emotion presets {shipped} changed since the take; replaying with the copy in the log")
    return notes


def build_pipeline(take: Take, mapping_path=None, face_spec: str | None = None, **options):
    """A Pipeline for the take: its face (or face_spec), its mapping, AU library, rig and emotion
    presets as the take embeds them (or as given), or direct AU binding for an AU stream.
    Returns (pipeline, notes)."""
    from fas_control.pipeline import Pipeline

    recorded = take.header.get("face") or "default"
    if face_spec is None:
        if not isinstance(recorded, str) or recorded != "default":
            raise FasError(f"{take.path}: the take's face {recorded!r} is read from files; give --face "
                           f"to replay it (a path in a log is not opened on its own)")
        face_spec = recorded
    if options.get("resolution") is None and isinstance(take.header.get("resolution"), int):
        options["resolution"] = take.header["resolution"]  # range-checked by read_take
    # the recorded library and rig belong to the recorded face; another face uses its own
    notes = recorded_face_files(take, options, face_spec) if face_spec == recorded else []
    try:
        path, more = mapping_for_take(take, mapping_path)
        notes += more
        if path is not None:
            try:
                return Pipeline.build(face_spec, mapping_path=path, **options), notes
            finally:
                if _is_temporary(path):
                    path.unlink(missing_ok=True)
        return _au_stream_pipeline(take, face_spec, options, notes)
    finally:
        for option in FACE_FILES.values():
            if options.get(option) is not None and _is_temporary(options[option]):
                Path(options[option]).unlink(missing_ok=True)


def _au_stream_pipeline(take: Take, face_spec: str, options: dict, notes: list[str]):
    from fas_control.mapping import MappingEngine
    from fas_control.pipeline import Pipeline

    pipeline = Pipeline.build(face_spec, **options)
    library = getattr(pipeline.resolver, "library", None)
    known = set(library.aus) if library is not None else None
    if known is not None:
        controls = sorted({e.control for e in take.events if int(_AU_CONTROL.match(e.control).group(2)) not in known})
        notes += [f"{take.path}: {c}: AU{int(_AU_CONTROL.match(c).group(2))} is not in the face's AU library; "
                  f"ignored" for c in controls]
    pipeline.mapping = au_mapping(take, known)
    pipeline.engine = MappingEngine(pipeline.mapping)
    notes.append("AU controls bound straight to AUs (no mapping in the take)")
    return pipeline, notes


def frame_origin(take: Take, fps: float) -> int:
    """Frame 0's time: the live loop's `start` record when the take was recorded at this fps
    (so replayed frames fall on the live frame deadlines), else the header's start_ns."""
    rec = take.start_record()
    if rec is not None and isinstance(rec.get("t_ns"), int):
        if rec.get("fps") in (None, fps) and take.header.get("fps") in (None, fps):
            return rec["t_ns"]
    return take.start_ns


def _scale(t_ns: int, origin: int, speed: Fraction) -> int:
    """A take time moved to replay time at `speed` (exact integer arithmetic)."""
    return origin + ((t_ns - origin) * speed.denominator) // speed.numerator


def speed_fraction(speed) -> Fraction:
    value = Fraction(str(speed))
    if value <= 0:
        raise FasError(f"--speed {speed}: must be greater than 0")
    return value


def replay_window(take: Take, fps: float, from_s=None, to_s=None, speed=1.0):
    """(events, origin, first_ns, end_ns) on replay time: events scaled by speed, the window in ns."""
    speed = speed_fraction(speed)
    origin = frame_origin(take, fps)
    end = take.end_ns
    first_ns = origin + int(Fraction(str(from_s)) * NS_PER_S) if from_s is not None else None
    end_ns = origin + int(Fraction(str(to_s)) * NS_PER_S) if to_s is not None else end
    if first_ns is not None and first_ns > max(end_ns, end):
        raise FasError(f"--from {from_s}: the take is only {(end - origin) / 1e9:.3f} s long")
    if first_ns is not None and end_ns < first_ns:
        raise FasError(f"--to {to_s} is before --from {from_s}")
    events = take.iter_events(end_ns if to_s is not None else None)  # a stream: --to stops reading there
    if speed != 1:
        events = (ControlEvent(_scale(e.t_ns, origin, speed), e.device, e.control, e.raw, e.value, e.kind)
                  for e in events)
        first_ns = None if first_ns is None else _scale(first_ns, origin, speed)
        end_ns = _scale(end_ns, origin, speed)
    if to_s is not None:
        events = (e for e in events if e.t_ns <= end_ns)
    return events, origin, first_ns, end_ns


def uses_frame_marks(take: Take, fps: float, speed=1.0) -> bool:
    """True when a replay can show the live loop's own frames: the take has frame marks, was
    recorded at this fps, and plays at speed 1."""
    return speed_fraction(speed) == 1 and take.header.get("fps") == fps and take.has_frame_marks()


def replay_frames(take: Take, pipeline, fps: float, from_s=None, to_s=None, speed=1.0, exact: bool | None = None
                  ) -> Iterator[tuple[int, int, np.ndarray]]:
    """(k, t_ns, vertices) for each replayed frame.

    exact (default: uses_frame_marks): the live loop's frames, via pipeline.frames_from_marks (events in
    log order, a frame at each frame mark), so the face equals what the live loop computed; frames the
    live loop skipped repeat the one before. Otherwise the fps time grid, via pipeline.frames."""
    from fas_control.pipeline import frames

    events, origin, first_ns, end_ns = replay_window(take, fps, from_s, to_s, speed)
    if exact if exact is not None else uses_frame_marks(take, fps, speed):
        return _marked_frames(take, pipeline, fps, origin, first_ns, end_ns)
    return frames(events, pipeline, fps, origin, end_ns=end_ns, first_ns=first_ns)


def _marked_frames(take: Take, pipeline, fps: float, origin: int, first_ns, end_ns: int):
    """The live loop's own frames laid on the fps grid from `origin`: grid frame j shows the newest
    live frame computed before frame j + 1's time. A frame the live loop skipped repeats the one
    before; when an onset started a frame early (docs/live.md) the grid keeps the take's timing."""
    from fas_control.pipeline import FrameMark, frame_time, frames_from_marks

    items = (it for it in take.marked_items(end_ns) if not (isinstance(it, FrameMark) and it.t_ns > end_ns))
    j, current = None, None
    for _, t, vertices in frames_from_marks(items, pipeline, first_ns):
        if j is None:
            j = _slot(origin, t, fps, frame_time)
        while frame_time(origin, j + 1, fps) <= t:  # slot j is complete: its newest frame is `current`
            yield j, frame_time(origin, j, fps), current
            j += 1
        current = vertices
    if current is not None:
        yield j, frame_time(origin, j, fps), current


def _slot(origin: int, t_ns: int, fps: float, frame_time) -> int:
    """The grid slot [frame j, frame j + 1) that holds time t_ns (0 before the origin)."""
    return max(0, _first_k_at(origin, t_ns + 1, fps, frame_time) - 1)


def frame_count(take: Take, fps: float, from_s=None, to_s=None, speed=1.0, exact: bool | None = None) -> int:
    """How many frames replay_frames yields (for the progress bar)."""
    from fas_control.pipeline import frame_time

    _, origin, first_ns, end_ns = replay_window(take, fps, from_s, to_s, speed)
    if exact if exact is not None else uses_frame_marks(take, fps, speed):
        first = last = None  # the first and last frame mark in the window, streamed
        for m in take.marked_items(end_ns):
            if isinstance(m, FrameMark) and (first_ns is None or m.t_ns >= first_ns) and m.t_ns <= end_ns:
                first = m.t_ns if first is None else first
                last = m.t_ns
        if first is None:
            return 0
        return _slot(origin, last, fps, frame_time) - _slot(origin, first, fps, frame_time) + 1
    k_end = _first_k_at(origin, end_ns, fps, frame_time)
    k_first = 0 if first_ns is None else _first_k_at(origin, first_ns, fps, frame_time)
    return max(0, k_end - k_first + 1)


def _first_k_at(origin: int, t_ns: int, fps: float, frame_time) -> int:
    k = max(0, int((t_ns - origin) * fps // NS_PER_S) - 1)
    while frame_time(origin, k, fps) < t_ns:
        k += 1
    return k


def state_frames(take: Take, pipeline, fps: float, from_s=None, to_s=None, speed=1.0):
    """(k, t_ns, FaceState copy) per frame, the same frame grid as replay_frames without deforming."""
    from fas_control.pipeline import frames

    events, origin, first_ns, end_ns = replay_window(take, fps, from_s, to_s, speed)
    return frames(events, pipeline, fps, origin, end_ns=end_ns, first_ns=first_ns,
                  sample=lambda p: p.state.copy())


def render_to_video(frames, face, out, fps: float, size: int, platform: str | None = None,
                    total: int | None = None, progress: bool = False, sinks=()) -> int:
    """Render (k, t_ns, vertices) frames through the frame driver, every frame in order, to an MP4 or a
    PNG folder (encoded on its own thread) and any other `sinks`. Returns the number of frames written."""
    import sys

    from tqdm import tqdm

    from fas_control.outputs import Frame
    from fas_control.outputs.driver import FrameDriver
    from fas_control.outputs.video import VideoOutput

    video = VideoOutput(out, fps)
    driver = FrameDriver(face, [video, *sinks], (size, size), platform=platform, every_frame=True)
    count = 0
    try:
        with tqdm(total=total, unit="frame", disable=not progress, file=sys.stderr, desc="replay") as bar:
            for k, t_ns, vertices in frames:
                if video.failure is not None:
                    break
                driver.push(Frame(k, t_ns, vertices=vertices))
                count += 1
                bar.update(1)
    finally:
        driver.close()  # raises the video's write failure, naming the file
    return count
