"""Named scripts for the simulated boxes (`sim:...?script=NAME`), built from sim/gestures.py.

A named script is built for the box's own control names: `get_script(name).build(axes, buttons)`
-> gestures.Script. Faults are the gestures module's (Unplug, Garbage, Drop, Flood) plus
`BadReport` (an HID report of the wrong length or with an unknown id; a bad line/frame on serial).
`ScriptedBox` plays a script on a thread, sending the whole box state every tick as hardware does.
"""
from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from fas_control.errors import FasError

from .gestures import Drop, Fault, Flood, Garbage, Hold, Jitter, Ramp, Script, Sine, Step, Unplug


@dataclass(frozen=True)
class BadReport(Fault):
    """One malformed message: `what` = "length" (wrong size) or "id" (unknown report id)."""

    what: str = "length"


@dataclass(frozen=True)
class NamedScript:
    name: str
    build: Callable[[list[str], list[str]], Script]  # (axis names, button names) -> script
    loop: bool = True
    description: str = ""


def _presses(buttons: list[str], period: float, duration: float) -> list:
    """Button i pressed for 0.3 s every `period` seconds, staggered by 0.25 s."""
    items = []
    for i, b in enumerate(buttons):
        for t in np.arange(0.25 * i, duration - 0.3, period):
            items += [Step(b, 1.0, float(t)), Step(b, 0.0, float(t) + 0.3)]
    return items


def _demo(axes, buttons, duration=10.0):
    """Every axis a slow sine (phases spread) with a little jitter; buttons blink."""
    items = [Jitter(Sine(a, 0.5, 0.45, freq=0.2 + 0.05 * k, t0=0.0, duration=duration, phase=k * np.pi / 3),
                    amplitude=0.002, seed=k) for k, a in enumerate(axes)]
    return Script(items + _presses(buttons, 2.0, duration))


def _sweep(axes, buttons):
    """Each axis ramps 0 -> 1 -> 0 in turn, one second each way."""
    total, items = 2.0 * len(axes), []
    for k, a in enumerate(axes):  # at rest before and after its own ramps, never on the same tick
        before, after = [Hold(a, 0.0, 0.0, 2.0 * k)] if k else [], [Hold(a, 0.0, 2.0 * k + 2.0, total - 2.0 * k - 2.0)]
        items += before + [Ramp(a, 0.0, 1.0, 2.0 * k, 1.0), Ramp(a, 1.0, 0.0, 2.0 * k + 1.0, 1.0)]
        items += after if k < len(axes) - 1 else []
    return Script(items + _presses(buttons, 2.0 * max(1, len(axes)), 2.0 * max(1, len(axes))))


def _idle(axes, buttons):
    """Everything holds still: axes at the middle, buttons up."""
    return Script([Hold(a, 0.5, 0.0, 1.0) for a in axes] + [Hold(b, 0.0, 0.0, 1.0) for b in buttons])


def _steps(axes, buttons):
    """All axes jump 0.25 <-> 0.75 twice a second (latency checks)."""
    return Script([s for a in axes for s in (Step(a, 0.25, 0.0), Hold(a, 0.25, 0.0, 0.5),
                                               Step(a, 0.75, 0.5), Hold(a, 0.75, 0.5, 0.5))])


def _faults(axes, buttons):
    """Demo motion with garbage, a dropped stretch, bad messages, a flood and an unplug/replug."""
    script = _demo(axes, buttons, duration=3.0)
    return Script(script.items + [
        Garbage(0.3, nbytes=48, seed=1), Drop(0.5, duration=0.05), BadReport(0.7, "length"), BadReport(0.8, "id"),
        Flood(0.9, control=axes[0] if axes else "", count=200), Unplug(1.2, duration=0.4),
        Garbage(1.8, nbytes=48, seed=2)])


def _keyframed(tracks: list[list[tuple[float, float]]]):
    """A builder: axis i follows keyframes [(t, value), ...], linear in between (a ramp per segment)."""
    def build(axes, buttons):
        items = []
        for name, keys in zip(axes, tracks):
            items += [Ramp(name, v0, v1, t0, t1 - t0) for (t0, v0), (t1, v1) in zip(keys, keys[1:])]
        return Script(items + [Hold(b, 0.0, 0.0, 12.5) for b in buttons])
    return build


# The demo performance (12.5 s): a smile, surprise with the jaw dropping, a blink, anger, sadness,
# a wink with a half smile, disgust. Faders 1-8 = AU1 AU2 AU4 AU6 AU12 AU15 AU26 AU45 and pots
# 1-5 = AU9 AU10 AU23 AU46 L12 in configs/mappings/demo.toml.
_PERFORMANCE_FADERS = [
    [(0, 0), (3.0, 0), (3.6, 0.9), (4.8, 0.9), (5.4, 0), (8.0, 0), (8.6, 0.8), (9.8, 0.8), (10.2, 0), (12.5, 0)],
    [(0, 0), (3.0, 0), (3.6, 0.9), (4.8, 0.9), (5.4, 0), (12.5, 0)],
    [(0, 0), (6.0, 0), (6.5, 0.9), (7.6, 0.9), (8.0, 0), (8.6, 0.5), (9.8, 0.5), (10.2, 0), (12.5, 0)],
    [(0, 0), (0.5, 0), (1.3, 0.8), (2.4, 0.8), (3.0, 0), (12.5, 0)],
    [(0, 0), (0.5, 0), (1.3, 1.0), (2.4, 1.0), (3.0, 0), (12.5, 0)],
    [(0, 0), (8.0, 0), (8.6, 0.9), (9.8, 0.9), (10.2, 0), (11.0, 0), (11.5, 0.5), (12.2, 0), (12.5, 0)],
    [(0, 0), (3.2, 0), (3.8, 0.8), (4.8, 0.8), (5.4, 0), (12.5, 0)],
    [(0, 0), (5.6, 0), (5.75, 1.0), (5.85, 1.0), (6.0, 0), (12.5, 0)],
]
_PERFORMANCE_POTS = [
    [(0, 0), (11.0, 0), (11.4, 0.9), (11.9, 0.9), (12.3, 0), (12.5, 0)],
    [(0, 0), (11.0, 0), (11.4, 0.7), (11.9, 0.7), (12.3, 0), (12.5, 0)],
    [(0, 0), (6.0, 0), (6.5, 0.8), (7.6, 0.8), (8.0, 0), (12.5, 0)],
    [(0, 0), (10.3, 0), (10.5, 1.0), (10.8, 1.0), (11.0, 0), (12.5, 0)],
    [(0, 0), (10.2, 0), (10.5, 0.7), (10.8, 0.7), (11.0, 0), (12.5, 0)],
]


SCRIPTS = {s.name: s for s in (
    NamedScript("demo", _demo, description="every axis a slow sine, buttons blink"),
    NamedScript("sweep", _sweep, description="each axis ramps 0..1..0 in turn, 2 s apiece"),
    NamedScript("idle", _idle, description="all axes hold at the middle"),
    NamedScript("steps", _steps, description="all axes step 0.25 <-> 0.75 twice a second"),
    NamedScript("faults", _faults, description="demo motion with garbage, drops, bad messages, a flood, "
                                               "an unplug/replug (3 s, repeated)"),
    NamedScript("performance-faders", _keyframed(_PERFORMANCE_FADERS), loop=False,
                description="the demo performance, fader box part (12.5 s)"),
    NamedScript("performance-pots", _keyframed(_PERFORMANCE_POTS), loop=False,
                description="the demo performance, microcontroller part (12.5 s)"),
)}


def get_script(name: str) -> NamedScript:
    """The named script; FasError listing the known names otherwise."""
    try:
        return SCRIPTS[name]
    except KeyError:
        raise FasError(f"sim script {name!r}: unknown (one of {', '.join(SCRIPTS)})") from None


def timeline(script: Script) -> list[tuple[float, object]]:
    """The script's faults as (t, action) in time order; an Unplug becomes "unplug" then "replug"."""
    actions = []
    for fault in script.faults:
        if isinstance(fault, Unplug):
            actions += [(fault.t0, "unplug"), (fault.t0 + fault.duration, "replug")]
        else:
            actions.append((fault.t0, fault))
    return sorted(actions, key=lambda a: a[0])


class ScriptedBox:
    """Base of the simulated boxes: a thread that samples a script at `rate_hz` and sends the state.

    Subclasses set `axis_names`/`button_names` and implement `send_state(axes, buttons)` (positions
    0..1, button states), `skip_sample()` (a sample lost by a Drop) and `fault(action)`.
    """

    axis_names: list[str] = []
    button_names: list[str] = []

    def __init__(self, script: NamedScript | Script | str | None = "idle", rate_hz: float = 100.0):
        self.named = get_script(script) if isinstance(script, str) else script
        self.rate_hz = rate_hz
        self.samples_sent = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._lock = threading.RLock()
        self._drop: tuple[float, float, float, np.random.Generator] | None = None

    def build_script(self) -> tuple[Script, bool]:
        if isinstance(self.named, NamedScript):
            return self.named.build(list(self.axis_names), list(self.button_names)), self.named.loop
        if isinstance(self.named, Script):
            return self.named, False
        return _idle(self.axis_names, self.button_names), True

    def start(self) -> None:
        self._stop.clear()
        self._thread = threading.Thread(target=self._loop, name=f"sim:{type(self).__name__}", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(2.0)
        self.close()

    def close(self) -> None:
        """Release what the box holds (subclasses)."""

    def send_state(self, axes: np.ndarray, buttons: np.ndarray) -> None:
        raise NotImplementedError

    def skip_sample(self) -> None:
        """A sample lost on the wire (a Drop fault)."""

    def fault(self, action) -> None:
        raise NotImplementedError

    def _dropping(self, now: float) -> bool:
        if self._drop is None:
            return False
        start, end, probability, rng = self._drop
        if now > end:
            self._drop = None
            return False
        return now >= start and rng.random() < probability

    def _loop(self) -> None:
        try:
            self._play()
        except Exception as exc:  # a broken twin reports and stops; the reader keeps going
            import logging

            logging.getLogger("fas_control.devices").warning("simulated box %s stopped: %s",
                                                             type(self).__name__, exc)

    def _play(self) -> None:
        script, loop = self.build_script()
        gestures = script.gestures
        index = {name: i for i, name in enumerate(self.axis_names)}
        bindex = {name: i for i, name in enumerate(self.button_names)}
        axes = np.full(len(self.axis_names), 0.5)
        buttons = np.zeros(len(self.button_names), dtype=bool)
        actions = timeline(script)
        length = max(script.duration, 1.0 / self.rate_hz)
        period = 1.0 / self.rate_hz
        t0 = time.monotonic()
        cycle, pending, tick = 0, list(actions), 0
        while not self._stop.is_set():
            now = time.monotonic()
            t = now - t0
            if t >= length * (cycle + 1):
                if not loop:
                    t = length * (cycle + 1)
                else:
                    for _, action in pending:  # finish the cycle's faults before wrapping
                        self._do(action, now)
                    cycle, pending = int(t // length), list(actions)
            local = t - cycle * length
            while pending and pending[0][0] <= local:
                self._do(pending.pop(0)[1], now)
            for g in gestures:
                if g.t0 <= local <= g.t_end:
                    value = float(g.value_at(local))
                    if g.control in index:
                        axes[index[g.control]] = value
                    elif g.control in bindex:
                        buttons[bindex[g.control]] = value >= 0.5
            with self._lock:
                if self._dropping(now):
                    self.skip_sample()
                else:
                    self.send_state(axes.copy(), buttons.copy())
                    self.samples_sent += 1
            tick += 1
            self._stop.wait(max(0.0, t0 + tick * period - time.monotonic()))

    def _do(self, action, now: float) -> None:
        with self._lock:
            if isinstance(action, Drop):
                start = now
                self._drop = (start, start + action.duration, action.probability,
                              np.random.default_rng(action.seed))
            else:
                self.fault(action)
