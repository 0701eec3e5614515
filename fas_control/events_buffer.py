"""The input backlog between device readers and the frame loop: bounded, with counted drops, and
coalesced per frame (an absolute control's latest value wins, relative steps add), so a flood of
events costs a frame the number of controls that moved, not the number of events that arrived."""
from __future__ import annotations

import bisect
import threading
from collections import deque
from dataclasses import replace
from typing import Callable, Iterable

from .events import BUTTON, REL, ControlEvent

DEFAULT_CAPACITY = 1 << 17  # events held at most (about 2.6 s at 50k events/s); more are dropped and counted


def coalesce(events: Iterable[ControlEvent], continuous: Callable[[str, str], bool] | None = None
             ) -> list[ControlEvent]:
    """One frame's events with each continuous control folded to one event: abs -> its latest value,
    rel -> the sum of its steps (at the place of its last event). A button event, or an event of a
    control that `continuous(device, control)` says is not (bound as a button or an action), is kept
    as it is and ends the run, so presses, releases and layer switches keep their order."""
    out: list[ControlEvent | None] = []
    slots: dict[tuple[str, str, str], int] = {}
    for event in events:
        if event.kind == BUTTON or (continuous is not None and not continuous(event.device, event.control)):
            out.append(event)
            slots.clear()
            continue
        key = (event.device, event.control, event.kind)
        at = slots.get(key)
        if at is not None:
            if event.kind == REL:
                event = replace(event, value=out[at].value + event.value)
            out[at] = None
        slots[key] = len(out)
        out.append(event)
    return [e for e in out if e is not None]


class EventBuffer:
    """Readers `put` (their emit callback, any thread, never blocks); the frame loop `take`s the events
    due by a frame's deadline, in time order. Holds at most `capacity` events: beyond that an arriving
    event is dropped and counted per device (`dropped`), so a stalled frame loop cannot eat memory."""

    def __init__(self, capacity: int = DEFAULT_CAPACITY):
        self.capacity = int(capacity)
        self.dropped: dict[str, int] = {}
        self._arrived: deque[ControlEvent] = deque()
        self._held: list[ControlEvent] = []  # taken from _arrived but later than the last deadline
        self._wake = threading.Event()

    def put(self, event: ControlEvent) -> None:
        if len(self._arrived) + len(self._held) >= self.capacity:
            self.dropped[event.device] = self.dropped.get(event.device, 0) + 1
            return
        self._arrived.append(event)
        if not self._wake.is_set():
            self._wake.set()

    def __bool__(self) -> bool:
        return bool(self._arrived) or bool(self._held)

    def __len__(self) -> int:
        return len(self._arrived) + len(self._held)

    def wait(self, timeout: float) -> bool:
        """Wait up to `timeout` seconds for an event to arrive (events already held do not count:
        they wait for their frame); True when one arrived."""
        self._collect()
        self._wake.clear()
        if self._arrived:
            return True
        return self._wake.wait(timeout)

    def _collect(self) -> None:
        arrived = self._arrived
        if arrived:
            self._held.extend([arrived.popleft() for _ in range(len(arrived))])

    def take(self, deadline_ns: int) -> list[ControlEvent]:
        """The events that arrived by `deadline_ns`, in time order (equal times keep arrival order);
        later ones wait for the next frame."""
        self._collect()
        if not self._held:
            return []
        pending = self._held
        pending.sort(key=_t_ns)
        n = bisect.bisect_right(pending, deadline_ns, key=_t_ns)
        due, self._held = pending[:n], pending[n:]
        return due

    @property
    def dropped_total(self) -> int:
        return sum(self.dropped.values())


def _t_ns(event: ControlEvent) -> int:
    return event.t_ns
