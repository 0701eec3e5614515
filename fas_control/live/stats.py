"""Live figures: frames per second, input-to-frame latency percentiles, dropped frames."""
from __future__ import annotations

import threading
import time
from collections import deque

import numpy as np


class LiveStats:
    """Thread-safe counters the frame loop and the render thread update and the status line reads."""

    def __init__(self, window: int = 2000):
        self._lock = threading.Lock()
        self._latencies_ns: deque[int] = deque(maxlen=window)
        self._frame_times: deque[int] = deque(maxlen=240)
        self.frames_computed = 0
        self.frames_rendered = 0
        self.frames_skipped = 0  # deadlines missed by the frame loop
        self.frames_superseded = 0  # computed frames the renderer had no time for
        self.events = 0

    def frame_computed(self) -> None:
        with self._lock:
            self.frames_computed += 1

    def frames_missed(self, n: int) -> None:
        with self._lock:
            self.frames_skipped += n

    def frame_superseded(self) -> None:
        with self._lock:
            self.frames_superseded += 1

    def events_applied(self, n: int) -> None:
        with self._lock:
            self.events += n

    def frame_rendered(self, arrivals_ns=(), now_ns: int | None = None) -> None:
        """A frame is on its way out; each event it is the first to show had latency now - arrival."""
        now_ns = time.monotonic_ns() if now_ns is None else now_ns
        with self._lock:
            self.frames_rendered += 1
            self._frame_times.append(now_ns)
            self._latencies_ns.extend(now_ns - t for t in arrivals_ns)

    def fps(self) -> float:
        with self._lock:
            times = list(self._frame_times)
        if len(times) < 2:
            return 0.0
        return (len(times) - 1) * 1e9 / (times[-1] - times[0])

    def latency_ms(self) -> tuple[float, float]:
        """(p50, p99) input-to-rendered-frame latency over recent events, in ms; NaN before any event."""
        with self._lock:
            lat = np.fromiter(self._latencies_ns, dtype=np.int64)
        if lat.size == 0:
            return float("nan"), float("nan")
        p50, p99 = np.percentile(lat, [50, 99]) / 1e6
        return float(p50), float(p99)

    @property
    def dropped(self) -> int:
        return self.frames_skipped + self.frames_superseded

    def as_dict(self) -> dict:
        p50, p99 = self.latency_ms()
        return {"fps": round(self.fps(), 2), "latency_p50_ms": round(p50, 3), "latency_p99_ms": round(p99, 3),
                "frames_computed": self.frames_computed, "frames_rendered": self.frames_rendered,
                "frames_skipped": self.frames_skipped, "frames_superseded": self.frames_superseded,
                "events": self.events}


def status_line(stats: LiveStats, device_statuses) -> str:
    """One line: fps, latency, dropped frames, then each device's state, events and bad-input counts."""
    p50, p99 = stats.latency_ms()
    parts = [f"{stats.fps():5.1f} fps", f"latency p50 {p50:.1f} ms p99 {p99:.1f} ms", f"dropped {stats.dropped}"]
    for s in device_statuses:
        bad = sum(s.counters.values())
        detail = f" bad {bad} ({', '.join(f'{k} {v}' for k, v in sorted(s.counters.items()))})" if bad else ""
        parts.append(f"{s.alias}: {s.state} {s.events} ev{detail}")
    return " | ".join(parts)
