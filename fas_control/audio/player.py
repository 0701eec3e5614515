"""Playing a soundtrack with a clock: through the sound card (sounddevice, PortAudio) when there is
one, else a clock-only sink that keeps the same time on the monotonic clock, so everything still runs.

`position_ns()` is the soundtrack time being heard now: the timeline a live take or show follows."""
from __future__ import annotations

import logging
import os
import threading
import time

import numpy as np

from .soundtrack import Soundtrack

log = logging.getLogger("fas_control.audio")


AUDIO_ENV = "FAS_CONTROL_AUDIO"  # "clock": never open a sound card (PortAudio is not even loaded)


def sound_card_problem() -> str | None:
    """Why audio cannot go to a sound card here (None: it can)."""
    if os.environ.get(AUDIO_ENV, "").lower() == "clock":
        return f"{AUDIO_ENV}=clock"
    try:
        import sounddevice
    except OSError as exc:  # PortAudio missing
        return str(exc)
    try:
        sounddevice.query_devices(kind="output")
    except Exception as exc:  # noqa: BLE001 - no output device
        return f"no audio output device ({exc})"
    return None


class ClockOnlySink:
    """No sound card: nothing is heard, the position runs on the monotonic clock from start()."""

    name = "clock-only"

    def __init__(self, soundtrack: Soundtrack | None):
        self.soundtrack = soundtrack
        self._start_ns: int | None = None
        self._offset_ns = 0

    def start(self, at_s: float = 0.0, start_ns: int | None = None) -> None:
        self._offset_ns = int(at_s * 1e9)
        self._start_ns = time.monotonic_ns() if start_ns is None else start_ns

    def position_ns(self) -> int:
        if self._start_ns is None:
            return self._offset_ns
        return self._offset_ns + time.monotonic_ns() - self._start_ns

    def position_at(self, t_ns: int) -> int:
        """The soundtrack time at monotonic time t_ns (a frame's deadline)."""
        if self._start_ns is None:
            return self._offset_ns
        return self._offset_ns + t_ns - self._start_ns

    def close(self) -> None:
        self._start_ns = None


class SoundCardSink(ClockOnlySink):
    """The soundtrack through sounddevice; the position counts the frames the card has taken."""

    name = "sound card"

    def __init__(self, soundtrack: Soundtrack):
        super().__init__(soundtrack)
        self._stream = None
        self._frame = 0
        self._lock = threading.Lock()

    def start(self, at_s: float = 0.0, start_ns: int | None = None) -> None:
        import sounddevice

        track = self.soundtrack
        self._frame = max(0, int(at_s * track.rate))
        super().start(at_s, start_ns)

        def callback(out, frames, _time, _status):
            with self._lock:
                chunk = track.samples[self._frame:self._frame + frames]
                out[:len(chunk)] = chunk
                out[len(chunk):] = 0
                self._frame += frames

        self._stream = sounddevice.OutputStream(samplerate=track.rate, channels=track.samples.shape[1],
                                                dtype="float32", callback=callback)
        self._stream.start()

    def position_ns(self) -> int:
        with self._lock:
            frame = self._frame
        latency = self._stream.latency if self._stream is not None else 0.0
        return int((frame / self.soundtrack.rate - latency) * 1e9)

    def position_at(self, t_ns: int) -> int:
        """The card's position now, moved to t_ns on the monotonic clock (the card's clock leads)."""
        return self.position_ns() + t_ns - time.monotonic_ns()

    def close(self) -> None:
        if self._stream is not None:
            self._stream.stop()
            self._stream.close()
            self._stream = None


def open_player(soundtrack: Soundtrack | None, want_card: bool = True):
    """A sound-card sink when one is there (and wanted), else the clock-only sink (one note says why)."""
    problem = sound_card_problem() if (want_card and soundtrack is not None) else "not asked"
    if problem is None:
        return SoundCardSink(soundtrack)
    if soundtrack is not None and want_card:
        log.info("audio: %s; playing on a clock only (nothing is heard)", problem)
    return ClockOnlySink(soundtrack)


def envelope_is_silent(samples: np.ndarray) -> bool:
    return not np.any(np.abs(samples) > 0)
