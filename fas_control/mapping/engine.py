"""The mapping engine: control events in, FaceState out (deterministic: only events and their t_ns count).

Per abs event: calibration -> invert -> end deadband -> hysteresis -> One Euro -> curve ->
output range -> soft takeover -> the binding's contribution; contributions on one target combine
by the mapping's rule ("sum": add, then limit to the target's range; "max": the largest).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from fas_control.events import BUTTON, REL, ControlEvent
from fas_control.state import FaceState

from .config import Binding, Mapping, Target
from .curves import calibrate, make_curve, to_output
from .filters import Hysteresis, OneEuro, end_deadband
from .takeover import takeover_step

PRESS_THRESHOLD = 0.5   # an abs control used as a button is pressed at value >= 0.5


@dataclass(frozen=True)
class Action:
    """Something the outside world must do: record_au {"slot": n}, record_start, record_stop."""

    name: str
    params: dict = field(default_factory=dict)


class _Live:
    """The running state of one binding."""

    def __init__(self, binding: Binding):
        self.binding = binding
        self.curve = make_curve(binding.curve, binding.gamma)
        self.hysteresis = Hysteresis(binding.hysteresis) if binding.hysteresis > 0 else None
        s = binding.smoothing
        self.smoother = OneEuro(s.min_cutoff, s.beta, s.d_cutoff, s.rate) if s else None
        self.value = 0.0            # this binding's contribution to its target
        self.engaged = True         # soft takeover: does the fader drive the value?
        self.previous: float | None = None   # last fader reading in output units
        self.pressed = False
        self.on = False             # toggle state
        lo, hi = binding.output
        self.tolerance = binding.tolerance * (hi - lo)

    def normalise(self, event: ControlEvent) -> float:
        """Calibration, invert and end deadband: the static part of the chain, 0..1."""
        b = self.binding
        if b.raw is not None:
            x = calibrate(float(event.raw), *b.raw)
        else:
            x = calibrate(event.value, *(b.input or (0.0, 1.0)))
        if b.invert:
            x = 1.0 - x
        return float(end_deadband(x, *b.deadband))

    def reading(self, x: float) -> float:
        """0..1 position after filters -> output units."""
        return float(to_output(self.curve(x), *self.binding.output))

    def disengage(self) -> None:
        if self.binding.takeover != "jump":
            self.engaged = False


class MappingEngine:
    """Feeds control events through a Mapping; `.state` is the combined FaceState.

    `handle(event)` returns the actions the outside world must carry out. `tick(t_ns)` lets One Euro
    filters settle after the last move (held samples on a fixed grid, so the state after any events
    does not depend on when or how often tick was called); call it once per frame with the frame time.
    """

    def __init__(self, mapping: Mapping):
        self.mapping = mapping
        self.live = [_Live(b) for b in mapping.bindings]
        self._by_control: dict[tuple[str, str], dict[str | None, _Live]] = {}
        self._by_target: dict[Target, list[_Live]] = {}
        for item in self.live:
            b = item.binding
            self._by_control.setdefault((b.device, b.control), {})[b.in_layer] = item
            if not b.target.is_action:
                self._by_target.setdefault(b.target, []).append(item)
        self.layers: list[str] = []          # active layers, most recent last
        self.selected_slot: int | None = None
        self.recording = False
        self.snapshots: dict[int | str, list[tuple[float, bool]]] = {}
        self._last_event: dict[tuple[str, str], ControlEvent] = {}  # bound controls only
        self._continuous: dict[tuple[str, str], bool] = {}
        self.non_finite = 0  # events or results that were not finite numbers, dropped
        self._state = FaceState()
        for target in self._by_target:
            self._combine(target)

    # --- the interface ----------------------------------------------------------------------
    @property
    def state(self) -> FaceState:
        """The current combined state (a copy)."""
        return self._state.copy()

    def handle(self, event: ControlEvent) -> list[Action]:
        """Apply one control event; returns the actions for the outside world. An event whose value
        (or raw, when the binding reads it) is not a finite number is dropped and counted in non_finite."""
        key = (event.device, event.control)
        item = self.active_binding(*key)
        actions: list[Action] = []
        if item is not None and not _finite_input(event, item.binding):
            self.non_finite += 1
            return actions
        if item is not None:
            b = item.binding
            if b.target.is_action:
                actions = self._action(item, event)
            elif event.kind == REL:
                self._relative(item, event)
            elif event.kind == BUTTON or b.mode is not None or b.kind == BUTTON:
                self._button(item, event)
            else:
                self._absolute(item, event)
        if key in self._by_control:
            self._last_event[key] = event
        return actions

    def last_value(self, device: str, control: str) -> float | None:
        """The normalised value of a control's latest event (None before any)."""
        event = self._last_event.get((device, control))
        return None if event is None else float(event.value)

    def continuous(self, device: str, control: str) -> bool:
        """True when every binding of the control (in any layer) takes values (no button mode, no
        action), so a frame may fold its events to the latest (fas_control.events_buffer.coalesce)."""
        key = (device, control)
        known = self._continuous.get(key)
        if known is None:
            bindings = [i.binding for i in (self._by_control.get(key) or {}).values()]
            known = all(not b.target.is_action and b.mode is None and b.kind != BUTTON for b in bindings)
            if bindings:
                self._continuous[key] = known
        return known

    def tick(self, t_ns: int) -> None:
        """Let smoothing filters settle up to t_ns (no effect without smoothing)."""
        for item in self.live:
            if item.smoother is not None and item.smoother.value is not None and self._is_active(item):
                x = item.smoother.advance(t_ns)
                self._take(item, item.reading(x))

    def active_binding(self, device: str, control: str):
        """The binding a control drives now: the most recently enabled layer that binds it, else the base."""
        by_layer = self._by_control.get((device, control))
        if not by_layer:
            return None
        for layer in reversed(self.layers):
            if layer in by_layer:
                return by_layer[layer]
        return by_layer.get(None)

    # --- value targets ------------------------------------------------------------------------
    def _absolute(self, item: _Live, event: ControlEvent) -> None:
        x = item.normalise(event)
        if item.hysteresis is not None:
            x = item.hysteresis(x)
        if item.smoother is not None:
            x = item.smoother(x, event.t_ns)
        self._take(item, item.reading(x))

    def _take(self, item: _Live, reading: float) -> None:
        if not math.isfinite(reading):  # a calibration or curve gave no number: keep the last good value
            self.non_finite += 1
            return
        lo, hi = item.binding.output
        item.value, item.engaged = takeover_step(item.binding.takeover, item.value, item.engaged,
                                                 item.previous, reading, lo, hi, item.tolerance)
        item.previous = reading
        self._combine(item.binding.target)

    def _relative(self, item: _Live, event: ControlEvent) -> None:
        b = item.binding
        lo, hi = b.output
        steps = -event.value if b.invert else event.value
        value = min(max(item.value + steps * b.step * (hi - lo), lo), hi)
        if not math.isfinite(value):
            self.non_finite += 1
            return
        item.value = value
        item.engaged = True
        self._combine(b.target)

    def _button(self, item: _Live, event: ControlEvent) -> None:
        b = item.binding
        pressed = event.value >= PRESS_THRESHOLD
        edge = pressed != item.pressed
        item.pressed = pressed
        if not edge:
            return
        lo, hi = b.output
        mode = b.mode or "momentary"
        if mode == "momentary":
            item.value = hi if pressed else lo
        elif mode == "toggle" and pressed:
            item.on = not item.on
            item.value = hi if item.on else lo
        elif mode == "trigger" and pressed:
            item.value = hi
        self._combine(b.target)

    def _combine(self, target: Target) -> None:
        values = [item.value for item in self._by_target[target]]
        lo, hi = target.range
        total = max(values) if self.mapping.combine == "max" else sum(values)
        total = min(max(total, lo), hi)
        if not math.isfinite(total):  # a non-finite output range: the target keeps its last good value
            self.non_finite += 1
            return
        if target.kind == "au":
            self._state.aus[target.name] = total
        elif target.kind == "muscle":
            self._state.muscles[target.name] = total
        elif target.kind == "emotion":
            self._state.emotions[target.name] = total
        elif target.kind == "jaw":
            self._state.jaw = total

    # --- actions ----------------------------------------------------------------------------
    def _action(self, item: _Live, event: ControlEvent) -> list[Action]:
        b = item.binding
        pressed = event.value >= PRESS_THRESHOLD if event.kind != REL else event.value != 0
        edge = pressed != item.pressed
        item.pressed = pressed if event.kind != REL else False
        if not edge:
            return []
        name = b.target.name
        if name == "layer":
            mode = b.mode or "toggle"
            if mode == "momentary":
                self._set_layer(b.layer, pressed)
            elif pressed:
                self._set_layer(b.layer, b.layer not in self.layers)
            return []
        if name == "record_toggle" and (b.mode == "momentary"):
            return self._record(pressed)
        if not pressed:
            return []
        if name == "record_toggle":
            return self._record(not self.recording)
        if name in ("record_start", "record_stop"):
            return self._record(name == "record_start")
        if name == "record_au":
            return [Action("record_au", {"slot": b.slot})]
        if name in ("estop", "arm", "disarm"):
            return [Action(name)]
        if name in ("arm_track", "disarm_track", "toggle_track"):  # the layered engine (fas_control.takes)
            return [Action(name, {"slot": b.slot})]
        if name == "select_slot":
            self.selected_slot = b.slot
        elif name == "record_selected":
            return [Action("record_au", {"slot": self.selected_slot})] if self.selected_slot else []
        elif name == "reset":
            self.reset()
        elif name == "snapshot":
            self.snapshots[b.slot] = [(i.value, i.on) for i in self.live]
        elif name == "recall" and b.slot in self.snapshots:
            self.recall(b.slot)
        return []

    def _record(self, start: bool) -> list[Action]:
        if start == self.recording:
            return []
        self.recording = start
        return [Action("record_start" if start else "record_stop")]

    def reset(self) -> None:
        """Neutral face: every contribution 0, toggles off; faders pick up again (soft takeover)."""
        for item in self.live:
            item.value, item.on = 0.0, False
            item.disengage()
        for target in self._by_target:
            self._combine(target)

    def recall(self, slot) -> None:
        """Restore a snapshot's contributions; faders pick up again (soft takeover)."""
        for item, (value, on) in zip(self.live, self.snapshots[slot]):
            item.value, item.on = value, on
            item.disengage()
        for target in self._by_target:
            self._combine(target)

    def _set_layer(self, layer: str, enabled: bool) -> None:
        before = {key: self.active_binding(*key) for key in self._by_control}
        if layer in self.layers:
            self.layers.remove(layer)
        if enabled:
            self.layers.append(layer)
        for key, old in before.items():
            new = self.active_binding(*key)
            if new is old or new is None:
                continue
            self._hand_over(new, self._last_event.get(key))

    def _hand_over(self, item: _Live, last: ControlEvent | None) -> None:
        """A control now drives `item`: start its filters where the control is, and take over softly."""
        item.previous = None
        item.pressed = False
        if last is None or item.binding.target.is_action or item.binding.mode is not None:
            return
        x = item.normalise(last)
        if item.hysteresis is not None:
            item.hysteresis.reset(x)
        if item.smoother is not None:
            item.smoother.reset()
            x = item.smoother(x, last.t_ns)
        if last.kind == REL or last.kind == BUTTON:
            return
        item.previous = item.reading(x)
        if not math.isfinite(item.previous):
            item.previous = None
            return
        item.disengage()
        if abs(item.previous - item.value) <= item.tolerance:
            item.engaged = True

    def _is_active(self, item: _Live) -> bool:
        return self.active_binding(item.binding.device, item.binding.control) is item


def _finite_input(event: ControlEvent, binding: Binding) -> bool:
    """The number the binding reads from the event is finite (raw when it calibrates raw values)."""
    try:
        number = float(event.raw) if binding.raw is not None else float(event.value)
    except (TypeError, ValueError):
        return False
    return math.isfinite(number) and math.isfinite(float(event.value))
