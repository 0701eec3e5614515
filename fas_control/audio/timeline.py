"""The live take's clock under `live --audio`: the live loop stamps every event and frame through
`AudioTimeline.stamp`, so a take (plain, overdub, punch, loop passes) lies on the soundtrack's
timeline as the sink's own clock counts it (the sound card's frames), not on the monotonic clock.

stamp(t) = t0 + elapsed(t) + latency: frame 0 (monotonic t0) is stamped about t0, and the soundtrack
time heard at take time T is `offset_s + T` (before a loop's end), offset_s = at_s - latency."""
from __future__ import annotations

import threading

from .player import NS_PER_S, AudioSink


class AudioTimeline:
    """A sink started with the live loop's first frame; `stamp` maps monotonic ns to timeline ns."""

    def __init__(self, sink: AudioSink, at_s: float = 0.0, loop: tuple[float, float] | None = None):
        self.sink, self.at_s, self.loop = sink, float(at_s), loop
        self.origin_ns: int | None = None
        self.started = threading.Event()  # set when the soundtrack starts (the take's frame 0)

    def start(self, t0_ns: int) -> None:
        """The live loop's frame 0 is at monotonic t0_ns: the soundtrack starts playing then."""
        self.sink.start(self.at_s, start_ns=t0_ns, loop=self.loop)
        self.origin_ns = t0_ns
        self.started.set()

    def stamp(self, t_ns: int) -> int:
        """Monotonic t_ns on the soundtrack's timeline (before the start: unchanged)."""
        if self.origin_ns is None:
            return t_ns
        return self.origin_ns + self.sink.elapsed_ns(t_ns) + self._latency_ns

    def elapsed_ns(self, t_ns: int) -> int:
        """Take time (ns from frame 0) at monotonic t_ns, on the soundtrack's clock."""
        return self.stamp(t_ns) - (self.origin_ns if self.origin_ns is not None else t_ns)

    @property
    def _latency_ns(self) -> int:
        return int(round(self.sink.latency_s * NS_PER_S))  # known once the sink is prepared

    @property
    def lead_ns(self) -> int:
        """The soundtrack time heard at take time 0, relative to at_s (minus the card's latency)."""
        return -self._latency_ns

    @property
    def offset_s(self) -> float:
        """The soundtrack time heard at the take's frame 0 (the header's audio.offset_s)."""
        return self.at_s - self.sink.latency_s

    def stop(self) -> None:
        self.sink.close()
