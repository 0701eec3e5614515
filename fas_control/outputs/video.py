"""`video:PATH`: rendered frames to an MP4 (imageio-ffmpeg) or, for a folder or a path without suffix, PNGs.

Encoding runs on its own thread behind a small bounded queue, so the render thread only copies."""
from __future__ import annotations

import queue
import threading
from pathlib import Path

from fas_control.errors import FasError

from .base import Output, register


@register("video")
class VideoOutput(Output):
    """Frames in order to `path`; a write failure is raised by `close()` (and stops further writes)."""

    def __init__(self, path, fps: float = 30.0, **_context):
        from fas_control.render import VideoWriter

        self.path = Path(path)
        self._writer = VideoWriter(self.path, fps)
        self.frames = 0
        self.failure: BaseException | None = None
        self._images: queue.Queue = queue.Queue(maxsize=8)
        self._thread = threading.Thread(target=self._encode, name="video-encoder", daemon=True)
        self._thread.start()

    def _encode(self):
        while (image := self._images.get()) is not None:
            if self.failure is None:
                try:
                    self._writer.append(image)
                    self.frames += 1
                except BaseException as exc:  # reported by close()
                    self.failure = exc

    def write(self, k, t_ns, image):
        if self.failure is None:
            self._images.put(image.copy())

    def close(self):
        if self._thread.is_alive():
            self._images.put(None)
            self._thread.join()
        self._writer.close()
        if self.failure is not None:
            failure, self.failure = self.failure, None
            raise FasError(f"{self.path}: writing the video failed: {failure}") from failure
