"""Playing a soundtrack with a clock: through the sound card (sounddevice, PortAudio) when there is
one, else a clock-only sink that keeps the same time on the monotonic clock, so everything still runs.

Every sink is an `AudioSink`: `elapsed_ns(t)` is how much soundtrack it has played by monotonic time
t on its own clock (the card's frames; unwrapped: a loop keeps counting), `position_ns(t)` the
soundtrack time heard then (a loop `A:B` wraps back to A). A live take is stamped on `elapsed_ns`
(fas_control/audio/timeline.py); a show follows `position_ns`."""
from __future__ import annotations

import logging
import os
import threading
import time

import numpy as np

from .soundtrack import Soundtrack

log = logging.getLogger("fas_control.audio")
NS_PER_S = 1_000_000_000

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


def wrap_ns(position_ns: int, loop: tuple[float, float] | None) -> int:
    """A soundtrack time past a loop's end B folded back into [A, B) (no loop: unchanged)."""
    if loop is None:
        return position_ns
    a, b = int(round(loop[0] * NS_PER_S)), int(round(loop[1] * NS_PER_S))
    return position_ns if position_ns < b else a + (position_ns - a) % (b - a)


class AudioSink:
    """A soundtrack played from `at_s` (looping `loop` = (A, B) seconds if given) with its own clock.

    Subclasses give `_begin(start_ns)` and `elapsed_ns(t_ns)`; `latency_s` is how long after the start
    the first sample is heard (the timeline counts from there)."""

    name = "audio sink"
    latency_s = 0.0

    def __init__(self, soundtrack: Soundtrack | None):
        self.soundtrack = soundtrack
        self.at_s = 0.0
        self.loop: tuple[float, float] | None = None
        self.started = threading.Event()

    def start(self, at_s: float = 0.0, start_ns: int | None = None, loop: tuple[float, float] | None = None) -> None:
        """Play from soundtrack time at_s, as of monotonic time start_ns (default now)."""
        self.at_s, self.loop = float(at_s), loop
        self._begin(time.monotonic_ns() if start_ns is None else int(start_ns))
        self.started.set()

    def prepare(self) -> None:
        """Open what plays the sound (its latency is known from then on); start() calls it if needed."""

    def _begin(self, start_ns: int) -> None:
        raise NotImplementedError

    def elapsed_ns(self, t_ns: int) -> int:
        """Soundtrack played (heard) from the start to monotonic time t_ns, on this sink's clock."""
        raise NotImplementedError

    def position_ns(self, t_ns: int | None = None) -> int:
        """The soundtrack time heard at monotonic t_ns (default now), a loop folded back."""
        t = time.monotonic_ns() if t_ns is None else t_ns
        elapsed = self.elapsed_ns(t) if self.started.is_set() else 0
        return wrap_ns(int(round(self.at_s * NS_PER_S)) + elapsed, self.loop)

    def position_at(self, t_ns: int) -> int:
        return self.position_ns(t_ns)

    def close(self) -> None:
        self.started.clear()


class ClockOnlySink(AudioSink):
    """No sound card: nothing is heard; the soundtrack's clock is the monotonic clock from start()."""

    name = "clock-only"

    def __init__(self, soundtrack: Soundtrack | None):
        super().__init__(soundtrack)
        self._start_ns = 0

    def _begin(self, start_ns: int) -> None:
        self._start_ns = start_ns

    def elapsed_ns(self, t_ns: int) -> int:
        return t_ns - self._start_ns


class SoundCardSink(AudioSink):
    """The soundtrack through a sounddevice OutputStream. Its clock is the stream's: each callback
    says which sample (frames counted since the start) reaches the DAC at which stream time, and a
    time in between is that sample plus the stream time since (never a monotonic clock's count)."""

    name = "sound card"

    def __init__(self, soundtrack: Soundtrack, stream_factory=None):
        super().__init__(soundtrack)
        self._stream_factory = stream_factory  # default sounddevice.OutputStream
        self._stream = None
        self._lock = threading.Lock()
        self._handed = 0  # frames handed to the card since the start (unwrapped)
        self._block: tuple[int, float] | None = None  # (first frame of the last block, its DAC time)
        self._stream_start = 0.0

    def prepare(self) -> None:
        if self._stream is not None:
            return
        factory = self._stream_factory
        if factory is None:
            import sounddevice

            factory = sounddevice.OutputStream
        track = self.soundtrack
        self._stream = factory(samplerate=track.rate, channels=track.samples.shape[1], dtype="float32",
                               callback=self._callback)
        self.latency_s = float(self._stream.latency)

    def _callback(self, out, frames, when, _status) -> None:
        track = self.soundtrack
        with self._lock:
            self._block = (self._handed, when.outputBufferDacTime)
            index = int(round(self.at_s * track.rate)) + self._handed + np.arange(frames)
            self._handed += frames
        if self.loop is not None:
            a, b = (int(round(x * track.rate)) for x in self.loop)
            index = np.where(index < b, index, a + (index - a) % (b - a))
        inside = index < len(track.samples)
        out[:] = 0
        out[inside] = track.samples[index[inside]]

    def _begin(self, start_ns: int) -> None:
        self.prepare()
        self._handed, self._block = 0, None
        self._stream_start = self._stream.time
        self._stream.start()

    def elapsed_ns(self, t_ns: int) -> int:
        stream = self._stream
        if stream is None:
            return 0
        with self._lock:
            block = self._block
        stream_t = stream.time + (t_ns - time.monotonic_ns()) / NS_PER_S  # stream time at t_ns
        if block is None:  # nothing reached the card yet: the first sample plays after its latency
            seconds = stream_t - self._stream_start - self.latency_s
        else:
            seconds = block[0] / self.soundtrack.rate + (stream_t - block[1])
        return int(round(seconds * NS_PER_S))

    def close(self) -> None:
        super().close()
        if self._stream is not None:
            self._stream.stop()
            self._stream.close()
            self._stream = None


def open_player(soundtrack: Soundtrack | None, want_card: bool = True) -> AudioSink:
    """A sound-card sink when one is there (and wanted), else the clock-only sink (one note says why)."""
    problem = sound_card_problem() if (want_card and soundtrack is not None) else "not asked"
    if problem is None:
        return SoundCardSink(soundtrack)
    if soundtrack is not None and want_card:
        log.info("audio: %s; playing on a clock only (nothing is heard)", problem)
    return ClockOnlySink(soundtrack)

