"""Serial microcontrollers through pyserial: `serial:PATH|VID:PID[:SERIAL]?baud=..&protocol=text|cobs`.

Options: `baud` (115200), `protocol` (text | cobs), `min`/`max` (raw range, 0..1023),
`fields` (CSV column names when the board's header line may be missed), `profile`.
Bytes are timestamped when read() returns; a lost port is retried (same path, else the same
USB serial number, else the same VID:PID) and reading resumes within a second of its return.
"""
from __future__ import annotations

import os
import threading
import time

from fas_control.errors import FasError

from .base import DeviceReader, register_scheme
from .protocols import Backoff, CobsFrameParser, ReaderSupport, TextLineParser

PROTOCOLS = ("text", "cobs")


def backend_problem() -> str | None:
    """Why serial input is unavailable, or None."""
    try:
        import serial.tools.list_ports  # noqa: F401
    except ImportError as exc:
        return f"pyserial not installed ({exc})"
    return None


def list_devices() -> list[str]:
    """One line per serial port: path, description, USB ids and whether we may open it."""
    from serial.tools import list_ports

    lines = []
    for p in sorted(list_ports.comports(), key=lambda p: p.device):
        usb = f" USB {p.vid:04x}:{p.pid:04x}" + (f" serial={p.serial_number}" if p.serial_number else "") \
            if p.vid is not None else ""
        access = "" if os.access(p.device, os.R_OK | os.W_OK) else " (no permission: join the dialout group)"
        lines.append(f"{p.device}  {p.description}{usb}{access}")
    return lines


def load_profile_or_fail(name: str, transport: str | None = None):
    """The named device profile (devices.profiles); FasError when the loader is missing."""
    try:
        from fas_control.devices import profiles
    except ImportError as exc:
        raise FasError(f"profile {name!r}: device profiles are not available ({exc})") from None
    profile = profiles.load_profile(name)
    if transport and profile.transport != transport:
        raise FasError(f"profile {name!r} is for {profile.transport} devices, not {transport}")
    return profile


def bipolar_controls(profile) -> frozenset:
    """Control ids a profile marks `range = "bipolar"`."""
    if profile is None:
        return frozenset()
    return frozenset(c.id for c in profile.controls.values() if getattr(c, "range", None) == "bipolar")


def _usb_ids_of(path: str):
    """(vid, pid, serial_number) of the USB port behind path, or None (a pty, a built-in UART)."""
    from serial.tools import list_ports

    real = os.path.realpath(path)
    for p in list_ports.comports():
        if p.vid is not None and os.path.realpath(p.device) == real:
            return p.vid, p.pid, p.serial_number
    return None


def _find_by_usb(vid: int, pid: int, serial_number: str | None) -> str | None:
    from serial.tools import list_ports

    ports = [p for p in list_ports.comports() if p.vid == vid and p.pid == pid]
    if serial_number:
        ports = [p for p in ports if p.serial_number == serial_number]
    return ports[0].device if ports else None


def parse_usb_target(target: str):
    """`2341:0043[:SERIAL]` -> (vid, pid, serial or None); None when target is a path."""
    parts = target.split(":")
    if target.startswith("/") or len(parts) not in (2, 3):
        return None
    try:
        return int(parts[0], 16), int(parts[1], 16), (parts[2] if len(parts) == 3 and parts[2] else None)
    except ValueError:
        return None


class SerialReader(ReaderSupport, DeviceReader):
    """Reads a serial port with the text or COBS protocol parser; survives unplugging."""

    def __init__(self, spec: str, alias: str | None, target: str, baud: int = 115200, protocol: str = "text",
                 lo: float = 0, hi: float = 1023, fields=None, profile=None, read_timeout: float = 0.05):
        super().__init__(spec, alias)
        self._init_support()
        if protocol not in PROTOCOLS:
            raise FasError(f"device spec {spec!r}: protocol {protocol!r}: expected one of {', '.join(PROTOCOLS)}")
        self.target, self.baud, self.protocol, self.read_timeout = target, baud, protocol, read_timeout
        self.usb_ids = parse_usb_target(target)
        self.path_target = target if target and self.usb_ids is None else None
        if not target and profile is not None and profile.match:
            self.usb_ids = parse_usb_target(profile.match)
        if not target and self.usb_ids is None:
            raise FasError(f"device spec {spec!r}: no port (give a path, VID:PID, or a profile with match)")
        bipolar = bipolar_controls(profile)
        try:
            if protocol == "text":
                self.parser = TextLineParser(self.alias, lo, hi, fields=fields, bipolar=bipolar, on_bad=self._on_bad)
            else:
                self.parser = CobsFrameParser(self.alias, lo, hi, bipolar=bipolar, on_bad=self._on_bad)
        except ValueError as exc:
            raise FasError(f"device spec {spec!r}: {exc}") from None
        self.port_path: str | None = None
        self.connects = 0

    def _resolve(self) -> str | None:
        """The port to open now: the path if it exists, else one with the remembered USB ids."""
        if self.path_target and os.path.exists(self.path_target):
            return self.path_target
        if self.usb_ids is not None:
            return _find_by_usb(*self.usb_ids)
        return None

    def _run(self, stop: threading.Event) -> None:
        import serial

        backoff = Backoff()
        while not stop.is_set():
            path = self._resolve()
            if path is None:
                self._set_state("lost" if self.connects else "retrying", f"{self.target or self.usb_ids}: not present")
                stop.wait(backoff.next())
                continue
            try:
                port = serial.Serial(path, self.baud, timeout=self.read_timeout)
            except (serial.SerialException, OSError, ValueError) as exc:
                self._set_state("lost" if self.connects else "retrying", f"{path}: {exc}")
                stop.wait(backoff.next())
                continue
            if self.usb_ids is None and self.path_target:
                self.usb_ids = _safe(_usb_ids_of, path)
            self.port_path = path
            self.connects += 1
            self.parser.reset()
            backoff.reset()
            self._set_state("connected", path)
            try:
                self._read_loop(port, stop)
            except (serial.SerialException, OSError, TypeError) as exc:
                # TypeError: pyserial's read on a port closed under it
                self._set_state("lost", f"{path}: {exc}")
            finally:
                _safe(port.close)

    def _read_loop(self, port, stop: threading.Event) -> None:
        feed, deliver = self.parser.feed, self._deliver
        while not stop.is_set():
            data = port.read(port.in_waiting or 1)
            t_ns = time.monotonic_ns()
            if data:
                for event in feed(data, t_ns):
                    deliver(event)


def _safe(fn, *args):
    try:
        return fn(*args)
    except Exception:
        return None


def _number(spec: str, options: dict, key: str, default):
    try:
        return type(default)(options.get(key, default))
    except ValueError:
        raise FasError(f"device spec {spec!r}: {key}={options[key]!r}: expected a number") from None


def open_serial(target: str, options: dict, spec: str = "", alias: str | None = None) -> SerialReader:
    """The `serial:` scheme factory."""
    profile = load_profile_or_fail(options["profile"], "serial") if options.get("profile") else None
    fields = [f for f in options.get("fields", "").split(",") if f] or None
    return SerialReader(spec, alias, target, baud=_number(spec, options, "baud", 115200),
                        protocol=options.get("protocol", "text"), lo=_number(spec, options, "min", 0.0),
                        hi=_number(spec, options, "max", 1023.0), fields=fields, profile=profile)


register_scheme("serial", open_serial)
