"""The device interface and the scheme registry (`midi:`, `hid:`, `serial:`, `sim:`, ...).

A spec is `scheme:rest?key=value&...`, the way pyserial names ports by URL. A scheme registers itself:
its module calls `register_scheme` when imported. Modules are found, on the first lookup of a scheme not
yet registered, by importing the modules of the `devices` and `sim` packages in turn and then the
`fas_control.device_schemes` entry points (so a new input is one new file, with no table to edit).
"""
from __future__ import annotations

import importlib
import importlib.metadata
import logging
import pkgutil
import threading
from dataclasses import dataclass, field
from typing import Callable
from urllib.parse import parse_qsl

from fas_control.errors import FasError
from fas_control.events import ControlEvent

Emit = Callable[[ControlEvent], None]

SCHEME_PACKAGES = (__package__, "fas_control.sim")  # searched for modules that call register_scheme
ENTRY_POINT_GROUP = "fas_control.device_schemes"
_FACTORIES: dict[str, Callable[..., "DeviceReader"]] = {}
_searched: set[str] = set()  # modules and entry points already imported by the search
_searched_all: list[bool] = []  # non-empty once every candidate was imported
log = logging.getLogger("fas_control.devices")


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
        self._starters: list[Callable[[], None]] = []
        self._closers: list[Callable[[], None]] = []

    # --- hooks (a `sim:` spec starts and stops its simulated box with them) ---------------------
    def add_starter(self, fn: Callable[[], None]) -> None:
        """Call fn() each time the reader thread has started."""
        self._starters.append(fn)

    def add_closer(self, fn: Callable[[], None]) -> None:
        """Call fn() once, after the reader has stopped."""
        self._closers.append(fn)

    # --- the interface -------------------------------------------------------------------
    def start(self, emit: Emit) -> None:
        """Start the reader thread; events go to `emit` (which must not block)."""
        self._emit = emit
        self._stop.clear()
        self._thread = threading.Thread(target=self._run_safely, name=f"reader:{self.alias}", daemon=True)
        self._thread.start()
        for fn in self._starters:
            fn()

    def stop(self, timeout: float = 2.0) -> None:
        """Stop the thread and release the device, then run the closers."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout)
        self._set_state("closed")
        while self._closers:
            try:
                self._closers.pop()()
            except Exception as exc:  # a twin that fails to stop must not stop the others
                log.warning("%s: closing: %s", self.alias, exc)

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


class StatusReporter:
    """Says why a device is missing: one line per reader when its state or reason changes
    (`nano: retrying: no ALSA MIDI port matching 'nanoKONTROL2' (ports: none); retrying`), so a
    missing box is explained once, and again when something about it changes. Counters are not news."""

    def __init__(self, say: Callable[[str], None]):
        self.say = say
        self._last: dict[str, tuple[str, str]] = {}

    def check(self, readers) -> list[str]:
        """Look at each reader's status(); say and return the lines that changed."""
        lines = []
        for reader in readers:
            status = reader.status()
            now = (status.state, status.detail)
            if status.alias not in self._last and now == ("closed", ""):
                continue  # not started yet: nothing to say
            if self._last.get(status.alias) != now:
                self._last[status.alias] = now
                lines.append(f"{status.alias}: {status.state}" + (f": {status.detail}" if status.detail else ""))
        for line in lines:
            self.say(line)
        return lines


def parse_spec(spec: str) -> tuple[str, str, dict[str, str]]:
    """`serial:/dev/ttyACM0?baud=115200` -> ("serial", "/dev/ttyACM0", {"baud": "115200"})."""
    scheme, sep, rest = spec.partition(":")
    if not sep or not scheme:
        raise FasError(f"device spec {spec!r}: expected scheme:... (one of {', '.join(known_schemes())})")
    target, _, query = rest.partition("?")
    return scheme.lower(), target, dict(parse_qsl(query, keep_blank_values=True))


def register_scheme(scheme: str, factory: Callable[..., DeviceReader]) -> None:
    """factory(target, options, spec=..., alias=...) -> DeviceReader."""
    _FACTORIES[scheme] = factory


def _candidates():
    """(key, importer) for every module of SCHEME_PACKAGES, then every entry point of the group."""
    for package in SCHEME_PACKAGES:
        try:
            module = importlib.import_module(package)
        except ImportError:
            continue
        for info in pkgutil.iter_modules(module.__path__, package + "."):
            if not info.name.rpartition(".")[2].startswith("_"):
                yield info.name, lambda name=info.name: importlib.import_module(name)
    for entry in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP):
        yield f"entry point {entry.name}", entry.load


def _search(scheme: str | None = None) -> None:
    """Import candidate modules until `scheme` is registered (all of them when None)."""
    for key, load in _candidates():
        if scheme is not None and scheme in _FACTORIES:
            return
        if key in _searched:
            continue
        _searched.add(key)
        try:
            load()
        except Exception as exc:  # a module whose library is missing only loses its own scheme
            log.debug("device scheme search: %s: %s", key, exc)


def known_schemes() -> list[str]:
    """Every registered scheme, after importing all candidate modules (searched once)."""
    if not _searched_all:
        _search()
        _searched_all.append(True)
    return sorted(_FACTORIES)


def open_device(spec: str, alias: str | None = None) -> DeviceReader:
    """The reader for a spec; `sim:` specs create the simulated box and return the real reader on it."""
    scheme, target, options = parse_spec(spec)
    if scheme not in _FACTORIES:
        _search(scheme)
        if scheme not in _FACTORIES:
            raise FasError(f"device spec {spec!r}: unknown scheme {scheme!r} (one of {', '.join(known_schemes())})")
    return _FACTORIES[scheme](target, options, spec=spec, alias=alias)
