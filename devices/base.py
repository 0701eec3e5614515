"""The device interface and the scheme registry (`midi:`, `hid:`, `serial:`, `sim:`).

A spec is `scheme:rest?key=value&...`, the way pyserial names ports by URL. Each scheme has a
handler module that is imported on first use and calls `register_scheme`.
"""
from __future__ import annotations

import importlib
import threading
from dataclasses import dataclass, field
from typing import Callable
from urllib.parse import parse_qsl

from fas_control.errors import FasError
from fas_control.events import ControlEvent

Emit = Callable[[ControlEvent], None]

# scheme -> module that registers it when imported
SCHEME_MODULES = {
    "midi": "devices.midi",
    "hid": "devices.hid",
    "serial": "devices.serial",
    "sim": "sim.specs",
    "web": "devices.web",  # the stage's on-screen sliders (issue 13)
    "osc": "devices.osc",  # OSC in: TouchOSC, Open Stage Control (issue 13)
}
_FACTORIES: dict[str, Callable[..., "DeviceReader"]] = {}


@dataclass
class DeviceStatus:
    """What the live status line shows for one device."""

    alias: str
    spec: str
    state: str = "closed"  # closed | connected | lost | retrying
    events: int = 0
    counters: dict[str, int] = field(default_factory=dict)  # bad-input kind -> count
    detail: str = ""


class DeviceReader:
    """A device input: a reader thread that calls `emit(event)` for every control change.

    Subclasses implement `_run(stop_event)`; the base class owns the thread and the counters.
    """

    def __init__(self, spec: str, alias: str | None = None):
        self.spec = spec
        self.alias = alias or spec
        self._status = DeviceStatus(self.alias, spec)
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._emit: Emit | None = None

    # --- the interface -------------------------------------------------------------------
    def start(self, emit: Emit) -> None:
        """Start the reader thread; events go to `emit` (which must not block)."""
        self._emit = emit
        self._stop.clear()
        self._thread = threading.Thread(target=self._run_safely, name=f"reader:{self.alias}", daemon=True)
        self._thread.start()

    def stop(self, timeout: float = 2.0) -> None:
        """Stop the thread and release the device."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout)
        self._set_state("closed")

    def status(self) -> DeviceStatus:
        with self._lock:
            s = self._status
            return DeviceStatus(s.alias, s.spec, s.state, s.events, dict(s.counters), s.detail)

    # --- for subclasses ------------------------------------------------------------------
    def _run(self, stop: threading.Event) -> None:
        raise NotImplementedError

    def _run_safely(self) -> None:
        try:
            self._run(self._stop)
        except Exception as exc:  # a reader never takes the program down
            self._set_state("lost", f"reader stopped: {exc}")

    def _deliver(self, event: ControlEvent) -> None:
        with self._lock:
            self._status.events += 1
        if self._emit is not None:
            self._emit(event)

    def _count(self, kind: str, n: int = 1) -> None:
        with self._lock:
            self._status.counters[kind] = self._status.counters.get(kind, 0) + n

    def _set_state(self, state: str, detail: str = "") -> None:
        with self._lock:
            self._status.state, self._status.detail = state, detail


def parse_spec(spec: str) -> tuple[str, str, dict[str, str]]:
    """`serial:/dev/ttyACM0?baud=115200` -> ("serial", "/dev/ttyACM0", {"baud": "115200"})."""
    scheme, sep, rest = spec.partition(":")
    if not sep or not scheme:
        raise FasError(f"device spec {spec!r}: expected scheme:... (one of {', '.join(SCHEME_MODULES)})")
    target, _, query = rest.partition("?")
    return scheme.lower(), target, dict(parse_qsl(query, keep_blank_values=True))


def register_scheme(scheme: str, factory: Callable[..., DeviceReader]) -> None:
    """factory(target, options, spec=..., alias=...) -> DeviceReader."""
    _FACTORIES[scheme] = factory


def open_device(spec: str, alias: str | None = None) -> DeviceReader:
    """The reader for a spec; `sim:` specs create the simulated box and return the real reader on it."""
    scheme, target, options = parse_spec(spec)
    if scheme not in _FACTORIES:
        if scheme not in SCHEME_MODULES:
            raise FasError(f"device spec {spec!r}: unknown scheme {scheme!r} (one of {', '.join(SCHEME_MODULES)})")
        importlib.import_module(SCHEME_MODULES[scheme])
    return _FACTORIES[scheme](target, options, spec=spec, alias=alias)
