"""`web:` — the stage's on-screen sliders as an input device like any other.

The stage server (fas_control/stage) calls `move(control, value)` when a browser moves a slider; the
event goes through the mapping, is recorded in the take (`web:` in its header) and replays exactly.
Control ids name their target: `AU12`, `L12`, `jaw`, `muscle:NAME`, `emotion:NAME`, `record`, `reset`,
`layer:NAME` (fas_control.stage.bindings adds a plain binding for each one the mapping leaves unbound).
"""
from __future__ import annotations

import math
import threading
import time

from fas_control.events import ABS, BUTTON, ControlEvent

from .base import DeviceReader, register_scheme

BUTTON_CONTROLS = ("record", "reset")  # pressed and released like a button, not slid


def control_kind(control: str) -> str:
    """`abs` for a slider, `button` for the stage's buttons (record, reset, layer:NAME)."""
    return BUTTON if control in BUTTON_CONTROLS or control.startswith("layer:") else ABS


class WebReader(DeviceReader):
    """Events from the stage page; connected while the device runs, with how many pages are open."""

    def __init__(self, spec: str, alias: str | None = None):
        super().__init__(spec, alias)
        self.pages = 0

    def _run(self, stop: threading.Event) -> None:
        self._show_pages()
        stop.wait()

    def _show_pages(self) -> None:
        self._set_state("connected", f"{self.pages} stage page(s) open" if self.pages else "no stage page open")

    def page_opened(self, delta: int = 1) -> None:
        """The stage tells how many pages are open (shown as the device's detail)."""
        self.pages = max(0, self.pages + delta)
        if not self._stop.is_set() and self._thread is not None:
            self._show_pages()

    def move(self, control: str, value: float) -> bool:
        """A slider or button of the page moved; False (and counted) when the value is not a finite 0..1 number."""
        try:
            value = float(value)
        except (TypeError, ValueError):
            value = math.nan
        if not (math.isfinite(value) and 0.0 <= value <= 1.0) or not isinstance(control, str) or not control:
            self._count("bad_value")
            return False
        self._deliver(ControlEvent(time.monotonic_ns(), self.alias, control, value, value, control_kind(control)))
        return True


def _open(target, options, spec=None, alias=None):
    return WebReader(spec or "web:", alias)


register_scheme("web", _open)
