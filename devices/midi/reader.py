"""The MIDI reader and the `midi:` scheme: `midi:PORT_SUBSTRING[?profile=..&channel=..&api=jack|alsa|inproc&cc14=..&nrpn=..&pb=..]`."""
from __future__ import annotations

import logging
import threading
import time

from fas_control.errors import FasError

from ..base import DeviceReader, register_scheme
from ..profiles import load_profile
from .decoder import MidiDecoder
from .rtmidi_backend import API_LABELS, _InprocBackend, _RtmidiBackend, default_api, normalize_api

log = logging.getLogger("fas_control.devices")

OPTIONS = ("profile", "channel", "api", "cc14", "nrpn", "pb", "client")
RETRY_FIRST_S, RETRY_MAX_S, PRESENCE_POLL_S = 0.05, 0.5, 0.1
STACK_RETRY_S = 2.0  # when the MIDI stack itself (e.g. the JACK server) is down


class MidiReader(DeviceReader):
    """Reads the first MIDI input whose name contains `port`; survives unplugging and replugging."""

    def __init__(self, port: str, options: dict[str, str] | None = None, spec: str | None = None,
                 alias: str | None = None):
        options = dict(options or {})
        spec = spec or f"midi:{port}"
        super().__init__(spec, alias)
        unknown = sorted(set(options) - set(OPTIONS))
        if unknown:
            raise FasError(f"device spec {spec!r}: unknown option {unknown[0]!r} (one of {', '.join(OPTIONS)})")
        self.profile = load_profile(options["profile"]) if options.get("profile") else None
        if self.profile is not None and self.profile.transport != "midi":
            raise FasError(f"device spec {spec!r}: profile {self.profile.name!r} is for {self.profile.transport}, not midi")
        self.port = port or (self.profile.match if self.profile else "")
        if not self.port:
            raise FasError(f"device spec {spec!r}: name a port (midi:NAME) or a profile with a match")
        channel = None
        if options.get("channel"):
            try:
                channel = int(options["channel"])
            except ValueError:
                channel = 0
            if not 1 <= channel <= 16:
                raise FasError(f"device spec {spec!r}: channel {options['channel']!r}: expected 1-16")
        self.decoder = MidiDecoder(self.alias, self.profile, channel, _parse_cc14(options.get("cc14", "auto"), spec),
                                   _choice(options, "nrpn", ("auto", "off"), spec),
                                   _choice(options, "pb", ("bipolar", "unipolar"), spec))
        self.api = normalize_api(options["api"]) if options.get("api") else default_api()
        self._backend = (_InprocBackend() if self.api == "inproc"
                         else _RtmidiBackend(self.api, options.get("client", "fas-control")))
        self._port_name: str | None = None
        self._last_log: dict[str, float] = {}
        self._unlogged: dict[str, int] = {}

    def _find(self, names: list[str]) -> str | None:
        """The port named exactly (or whose JACK/ALSA port part is), else the first containing the text."""
        wanted = self.port.casefold()
        for exact in (lambda n: n.casefold() == wanted, lambda n: n.casefold().rpartition(":")[2] == wanted,
                      lambda n: wanted in n.casefold()):
            found = next((name for name in names if exact(name)), None)
            if found is not None:
                return found
        return None

    def _run(self, stop: threading.Event) -> None:
        delay, ever_connected = RETRY_FIRST_S, False
        try:
            while not stop.is_set():
                stack_down = False
                try:
                    names = self._backend.port_names()
                    name = self._find(names)
                    problem = None if name else (f"no {API_LABELS[self.api]} MIDI port matching {self.port!r} "
                                                 f"(ports: {', '.join(names) or 'none'})")
                except Exception as exc:
                    name, stack_down = None, True
                    problem = f"{API_LABELS[self.api]} unavailable ({_exc_line(exc)})"
                if name is not None:
                    try:
                        handle = self._backend.open(name, self._on_bytes)
                    except Exception as exc:
                        name, problem = None, f"cannot open {name!r}: {_exc_line(exc)}"
                if name is None:
                    self._set_state("lost" if ever_connected else "retrying", problem)
                    stop.wait(STACK_RETRY_S if stack_down else delay)
                    delay = min(delay * 2, RETRY_MAX_S)
                    continue
                ever_connected, delay, self._port_name = True, RETRY_FIRST_S, name
                self._set_state("connected", name)
                log.info("%s: connected to %s (%s)", self.alias, name, API_LABELS[self.api])
                while not stop.wait(PRESENCE_POLL_S):
                    try:
                        present = name in self._backend.port_names()
                    except Exception:
                        present = False
                    if not present:
                        break
                self._backend.close(handle)
                self.decoder.reset_stream()
                if not stop.is_set():
                    log.warning("%s: lost MIDI port %s; retrying", self.alias, name)
                    self._set_state("lost", f"{name} disappeared; retrying")
        finally:
            self._backend.discard()

    def _on_bytes(self, data, t_ns: int) -> None:
        """Called on the MIDI stack's thread with the arrival time; never raises."""
        try:
            events = self.decoder.feed_bytes(data, t_ns)
        except Exception as exc:  # a decoder bug must not kill the MIDI thread
            self.decoder.problems["garbage"] = self.decoder.problems.get("garbage", 0) + 1
            log.debug("%s: decoder error %s", self.alias, exc)
            events = []
        if self.decoder.problems:
            self._report(self.decoder.take_problems())
        for event in events:
            try:
                self._deliver(event)
            except Exception as exc:
                log.debug("%s: emit failed: %s", self.alias, exc)

    def _report(self, problems: dict[str, int]) -> None:
        now = time.monotonic()
        for kind, n in problems.items():
            self._count(kind, n)
            self._unlogged[kind] = self._unlogged.get(kind, 0) + n
            if now - self._last_log.get(kind, -1e9) >= 1.0:
                log.warning("%s: %d bad MIDI input (%s) from %s", self.alias, self._unlogged.pop(kind), kind,
                            self._port_name or self.port)
                self._last_log[kind] = now


def _exc_line(exc: Exception) -> str:
    return (str(exc).strip().splitlines() or [type(exc).__name__])[0]


def _choice(options: dict, key: str, choices: tuple[str, ...], spec: str) -> str:
    value = options.get(key) or choices[0]
    if value not in choices:
        raise FasError(f"device spec {spec!r}: {key}={value!r}: expected one of {', '.join(choices)}")
    return value


def _parse_cc14(value: str, spec: str):
    """`auto` | `off` | comma-separated MSB CC numbers 0-31 (ranges like 0-7 allowed)."""
    if value in ("auto", "off"):
        return value
    numbers = []
    try:
        for part in value.split(","):
            lo, _, hi = part.partition("-")
            numbers += range(int(lo), int(hi or lo) + 1)
    except ValueError:
        numbers = [-1]
    if not numbers or not all(0 <= n <= 31 for n in numbers):
        raise FasError(f"device spec {spec!r}: cc14={value!r}: expected auto, off or MSB CC numbers 0-31")
    return numbers


def _open(target: str, options: dict[str, str], spec: str | None = None, alias: str | None = None) -> MidiReader:
    return MidiReader(target, options, spec=spec, alias=alias)


register_scheme("midi", _open)
