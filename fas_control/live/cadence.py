"""The input's cadence: while controls stream events faster than frames, when the next one is due.

The frame loop uses it to place a frame inside its slot (at most one frame a slot, so the rate never
exceeds fps): rather than start at once and leave the stream's next event, due a few ms later in the
same slot, waiting up to a whole frame period, it waits for that one event (once a frame) and shows
both in one frame. With a fader sending every 10 ms at 60 fps, a sample then waits at most about one
input interval for its frame, not a frame period."""
from __future__ import annotations

import threading
from collections import deque
from statistics import median

BURST_NS = 1_000_000  # events closer than this are one arrival (one packet's several controls)
HISTORY = 8  # arrivals the interval is the median of
SLACK = 1.25  # an expected event later than this many intervals is not coming (the control stopped)


class InputCadence:
    """`arrived(t_ns)` from any thread as events come; `next_due(now_ns)`: when the stream's next
    arrival is expected, or None when there is no steady stream faster than `period_ns`."""

    def __init__(self, period_ns: float):
        self.period_ns = float(period_ns)
        self._times: deque[int] = deque(maxlen=HISTORY + 1)
        self._lock = threading.Lock()
        self.arrivals = 0  # arrivals (bursts) so far: a frame held for the next one sees this grow

    def arrived(self, t_ns: int) -> None:
        with self._lock:
            if not self._times or t_ns - self._times[-1] > BURST_NS:
                self._times.append(int(t_ns))
                self.arrivals += 1

    def next_due(self, now_ns: int) -> int | None:
        """last arrival + SLACK x the median interval of the last HISTORY arrivals; None with fewer
        than 4 arrivals, when the last is older than two frame periods, or when the interval is not
        between a quarter of a frame period and one."""
        with self._lock:
            times = list(self._times)
        if len(times) < 4 or now_ns - times[-1] > 2 * self.period_ns:
            return None
        interval = median(b - a for a, b in zip(times, times[1:]))  # pure Python: 8 numbers, a few microseconds
        if not self.period_ns / 4 <= interval < self.period_ns:
            return None  # slower: every event gets a frame of its own; much faster: waiting gains nothing
        return int(times[-1] + SLACK * interval)
