"""Frame sinks: MP4 through imageio + imageio-ffmpeg, or a folder of numbered PNGs."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import FasError
from ..outfiles import make_folder, make_parent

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
            make_folder(self.path)
        else:
            if self.path.suffix.lower() not in VIDEO_SUFFIXES:
                raise FasError(f"{self.path}: unknown video type {self.path.suffix!r}; "
                               f"use one of {', '.join(sorted(VIDEO_SUFFIXES))} or a folder for PNGs")
            make_parent(self.path)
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
        """Finish the file (safe to call twice); FasError naming it when it could not be finished
        (ffmpeg does not fail its caller on a full disk: the file is checked)."""
        if self._writer is not None:
            writer, self._writer = self._writer, None
            try:
                writer.close()
            except Exception as exc:  # noqa: BLE001 - ffmpeg's own failure to finish
                raise FasError(f"{self.path}: the video could not be finished ({exc})") from None
            if self.path.suffix.lower() in (".mp4", ".mov") and not mp4_is_complete(self.path):
                raise FasError(f"{self.path}: the video could not be finished (no space left on the disk, "
                               f"or the file was cut off); it will not play")

    def __enter__(self) -> "VideoWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def mp4_is_complete(path) -> bool:
    """True when the MP4/MOV file's top-level boxes run to its end and include `moov` (the index
    ffmpeg writes last): a file cut off by a full disk fails. Reads only the box headers."""
    try:
        size = Path(path).stat().st_size
        with open(path, "rb") as fh:
            at, boxes = 0, set()
            while at < size:
                fh.seek(at)
                head = fh.read(16)
                if len(head) < 8:
                    return False
                length, kind = int.from_bytes(head[:4], "big"), head[4:8]
                if length == 1 and len(head) == 16:
                    length = int.from_bytes(head[8:16], "big")
                elif length == 0:
                    length = size - at
                if length < 8:
                    return False
                boxes.add(kind)
                at += length
            return at == size and b"moov" in boxes
    except OSError:
        return False
