"""Where a soundtrack sits on a take's timeline: the take's frame 0 plays audio time `offset_s`
(header `audio.offset_s`, 0 when the take was recorded with it from the start)."""
from __future__ import annotations

from pathlib import Path

from fas_control.errors import FasError


def audio_offset_s(take) -> float:
    """The soundtrack time at the take's frame 0 (the header's audio.offset_s, else 0)."""
    entry = take.header.get("audio") if isinstance(getattr(take, "header", None), dict) else None
    offset = entry.get("offset_s") if isinstance(entry, dict) else 0.0
    return float(offset) if isinstance(offset, (int, float)) and not isinstance(offset, bool) else 0.0


def add_soundtrack(take, out, audio, fps: float, frames: int, from_s=None, speed=1.0) -> None:
    """Mux `audio` into the rendered MP4 `out` so the sample heard with each frame is the one the
    take's timeline had there (the first video frame is take time from_s, or 0)."""
    from .mux import mux_audio

    out = Path(out)
    if out.suffix.lower() not in (".mp4", ".mov", ".mkv"):
        raise FasError(f"--audio: {out} is a PNG folder; a soundtrack needs a video file (.mp4)")
    if float(speed) != 1.0:
        raise FasError("--audio plays at speed 1 only (drop --speed)")
    mux_audio(out, audio, audio_offset_s(take) + float(from_s or 0.0), frames / fps)
