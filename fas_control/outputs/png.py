"""`png:FOLDER`: every rendered frame as FOLDER/frame_00000.png, ... (the video writer's folder mode)."""
from __future__ import annotations

from pathlib import Path

from .base import register
from .video import VideoOutput


@register("png")
class PngOutput(VideoOutput):
    """A folder of numbered PNG files, whatever the path looks like."""

    def __init__(self, path, fps: float = 30.0, **_context):
        Path(path).mkdir(parents=True, exist_ok=True)  # an existing folder makes VideoWriter write PNGs
        super().__init__(path, fps)
