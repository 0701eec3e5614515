"""Frame sinks: MP4 through imageio + imageio-ffmpeg, or a folder of numbered PNGs."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import FasError

VIDEO_SUFFIXES = {".mp4", ".mov", ".mkv", ".avi", ".webm"}


def _is_folder_target(path: Path) -> bool:
    return path.is_dir() or (not path.exists() and path.suffix.lower() not in VIDEO_SUFFIXES
                             and not path.suffix)


def even_size(frame: np.ndarray) -> np.ndarray:
    """The frame padded by edge pixels to even height and width (what yuv420p needs)."""
    pad_y, pad_x = frame.shape[0] % 2, frame.shape[1] % 2
    if not (pad_y or pad_x):
        return frame
    return np.pad(frame, ((0, pad_y), (0, pad_x), (0, 0)), mode="edge")


class VideoWriter:
    """`VideoWriter(path, fps=30)`: `append(frame)` uint8 RGB frames, then `close()`.

    A path with a video suffix (.mp4, ...) writes H.264 through ffmpeg; an existing folder or
    a path without a suffix gets frame_00000.png, frame_00001.png, ...
    """

    def __init__(self, path, fps: float = 30.0, quality: int = 8):
        self.path, self.fps, self.frames = Path(path), float(fps), 0
        self.to_folder = _is_folder_target(self.path)
        self._writer = None
        self._size = None
        if self.to_folder:
            self.path.mkdir(parents=True, exist_ok=True)
        else:
            if self.path.suffix.lower() not in VIDEO_SUFFIXES:
                raise FasError(f"{self.path}: unknown video type {self.path.suffix!r}; "
                               f"use one of {', '.join(sorted(VIDEO_SUFFIXES))} or a folder for PNGs")
            self.path.parent.mkdir(parents=True, exist_ok=True)
            import imageio.v2 as imageio

            try:
                self._writer = imageio.get_writer(self.path, fps=self.fps, codec="libx264", quality=quality,
                                                  pixelformat="yuv420p", macro_block_size=1)
            except Exception as exc:  # missing ffmpeg backend, unwritable path, ...
                raise FasError(f"{self.path}: cannot open video writer ({exc})") from exc

    def append(self, frame) -> None:
        """Add one RGB (or RGBA, alpha dropped) uint8 frame; all frames must share a size."""
        frame = np.asarray(frame)
        if frame.ndim != 3 or frame.shape[2] not in (3, 4) or frame.dtype != np.uint8:
            raise ValueError(f"frame must be uint8 (H, W, 3), not {frame.dtype} {frame.shape}")
        frame = frame[:, :, :3]
        if self._size is None:
            self._size = frame.shape[:2]
        elif frame.shape[:2] != self._size:
            raise ValueError(f"frame {self.frames} is {frame.shape[:2]}, earlier frames were {self._size}")
        if self.to_folder:
            from PIL import Image

            Image.fromarray(frame).save(self.path / f"frame_{self.frames:05d}.png")
        else:
            self._writer.append_data(np.ascontiguousarray(even_size(frame)))
        self.frames += 1

    def close(self) -> None:
        """Finish the file (safe to call twice)."""
        if self._writer is not None:
            self._writer.close()
            self._writer = None

    def __enter__(self) -> "VideoWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
