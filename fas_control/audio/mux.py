"""Put a soundtrack into a finished MP4 with the ffmpeg that imageio-ffmpeg ships: the audio's
time `start_s` plays with the video's first frame (so the video stays in sync with the take)."""
from __future__ import annotations

import os
import subprocess
from pathlib import Path

from fas_control.errors import FasError


def mux_audio(video, audio, start_s: float = 0.0, duration_s: float | None = None) -> Path:
    """Rewrite `video` (an MP4) with `audio` from start_s seconds in (negative: silence first), AAC;
    the video stream is copied; duration_s (the video's length) cuts a longer soundtrack."""
    import imageio_ffmpeg

    video, audio = Path(video), Path(audio)
    tmp = video.with_name(f".{video.stem}.audio.tmp{video.suffix}")
    cmd = [imageio_ffmpeg.get_ffmpeg_exe(), "-y", "-loglevel", "error", "-i", str(video)]
    if start_s >= 0:
        cmd += ["-ss", f"{start_s:.6f}", "-i", str(audio)]
        audio_filter = []
    else:
        cmd += ["-i", str(audio)]
        delay = int(round(-start_s * 1000))
        audio_filter = ["-af", f"adelay={delay}:all=1"]
    cmd += ["-map", "0:v:0", "-map", "1:a:0", "-c:v", "copy", "-c:a", "aac", "-b:a", "192k", *audio_filter,
            *(["-t", f"{duration_s:.6f}"] if duration_s else []), str(tmp)]
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0:
        tmp.unlink(missing_ok=True)
        raise FasError(f"{video}: adding the audio {audio} failed: {done.stderr.strip().splitlines()[-1:]}")
    os.replace(tmp, video)
    return video


def decode_audio(video, rate: int = 48000):
    """The audio of a video as mono float32 samples at `rate` (tests, checks)."""
    import imageio_ffmpeg
    import numpy as np

    cmd = [imageio_ffmpeg.get_ffmpeg_exe(), "-loglevel", "error", "-i", str(video), "-map", "0:a:0",
           "-ac", "1", "-ar", str(rate), "-f", "f32le", "-"]
    done = subprocess.run(cmd, capture_output=True)
    if done.returncode != 0:
        raise FasError(f"{video}: no audio could be decoded: {done.stderr.decode(errors='replace').strip()}")
    return np.frombuffer(done.stdout, dtype=np.float32)
