"""`maestro:PATH?device=12&protocol=compact|pololu&baud=115200&multi=1`: Pololu Maestro USB servo controllers.

Set Target in quarter-microseconds, Set Speed and Set Acceleration from each actuator's limits at
connect time, Set Multiple Targets for runs of neighbouring channels (Mini Maestro 12/18/24; `multi=0`
for a Micro Maestro 6), Get Position and Get Errors (polled once a second while the show runs). Protocol: Pololu's Maestro user's guide."""
from __future__ import annotations

from urllib.parse import parse_qs

import numpy as np

from fas_control.errors import FasError

from .base import ControllerMissing
from .serial_write import write_now

SET_TARGET, SET_SPEED, SET_ACCEL, SET_MULTI, GET_POSITION, GET_ERRORS = 0x84, 0x87, 0x89, 0x9F, 0x90, 0xA1
ERROR_NAMES = ("serial signal error", "serial overrun error", "serial buffer full", "serial CRC error",
               "serial protocol error", "serial timeout", "script stack error", "script call stack error",
               "script program counter error")
SPEED_UNIT_US_S = 25.0  # 0.25 µs per 10 ms
ACCEL_UNIT_US_S2 = 312.5  # 0.25 µs per 10 ms per 80 ms


def parse_spec(rest: str) -> tuple[str, dict]:
    path, _, query = rest.partition("?")
    if not path:
        raise FasError("maestro: needs a serial port, e.g. maestro:/dev/ttyACM0")
    opts = {k: v[-1] for k, v in parse_qs(query).items()}
    unknown = set(opts) - {"device", "protocol", "baud", "multi"}
    if unknown:
        raise FasError(f"maestro:{rest}: unknown option {', '.join(sorted(unknown))} (device, protocol, baud, multi)")
    protocol = opts.get("protocol", "compact")
    if protocol not in ("compact", "pololu"):
        raise FasError(f"maestro:{rest}: protocol must be compact or pololu")
    try:
        device, baud, multi = int(opts.get("device", 12)), int(opts.get("baud", 115200)), int(opts.get("multi", 1))
    except ValueError as exc:
        raise FasError(f"maestro:{rest}: {exc}") from None
    if not 0 <= device <= 127:
        raise FasError(f"maestro:{rest}: device must be 0..127")
    return path, {"device": device, "protocol": protocol, "baud": baud, "multi": bool(multi)}


def low_high(value: int) -> bytes:
    """A 14-bit value as the two 7-bit data bytes the Maestro takes."""
    value = int(value)
    return bytes((value & 0x7F, (value >> 7) & 0x7F))


def command(cmd: int, data: bytes, protocol: str = "compact", device: int = 12) -> bytes:
    """One command in the compact protocol (command byte with its top bit) or the Pololu protocol
    (0xAA, device number, command without its top bit)."""
    if protocol == "pololu":
        return bytes((0xAA, device, cmd & 0x7F)) + data
    return bytes((cmd,)) + data


def encode_targets(channels, quarter_us, protocol="compact", device=12, multi=True) -> bytes:
    """Set Target for each channel, or Set Multiple Targets for each run of consecutive channels."""
    channels, quarter_us = np.asarray(channels), np.asarray(quarter_us)
    order = np.argsort(channels, kind="stable")
    channels, quarter_us = channels[order], quarter_us[order]
    out = bytearray()
    i = 0
    while i < len(channels):
        j = i + 1
        while multi and j < len(channels) and channels[j] == channels[j - 1] + 1:
            j += 1
        if j - i > 1:
            data = bytes((j - i, int(channels[i]))) + b"".join(low_high(q) for q in quarter_us[i:j])
            out += command(SET_MULTI, data, protocol, device)
        else:
            out += command(SET_TARGET, bytes((int(channels[i]),)) + low_high(quarter_us[i]), protocol, device)
        i = j
    return bytes(out)


def speed_units(us_per_s: float) -> int:
    """Set Speed value (1..16383; 0 would mean unlimited, which we never send)."""
    return int(np.clip(np.floor(us_per_s / SPEED_UNIT_US_S), 1, 16383))


def accel_units(us_per_s2: float) -> int:
    """Set Acceleration value (1..255; 0 would mean unlimited)."""
    return int(np.clip(np.floor(us_per_s2 / ACCEL_UNIT_US_S2), 1, 255))


class Transport:
    """A Maestro on a serial port; `send(channels, quarter_us)` writes one servo frame."""

    def __init__(self, rest: str, actuators, port=None):
        import serial

        path, self.options = parse_spec(rest)
        self.path = path
        try:
            self.port = port or serial.Serial(path, self.options["baud"], timeout=0.2, write_timeout=0.5)
        except (serial.SerialException, OSError) as exc:
            raise ControllerMissing(f"maestro:{path}: cannot open: {exc}") from None
        setup = bytearray()
        for a in actuators:  # the controller's own limits too: the servo eases even if we stall
            setup += self._cmd(SET_SPEED, bytes((a.channel,)) + low_high(speed_units(a.max_speed)))
            setup += self._cmd(SET_ACCEL, bytes((a.channel,)) + low_high(accel_units(a.max_accel)))
        self.port.write(bytes(setup))
        self._polled = False  # True once poll_errors has asked (a reply may be on its way)

    def _cmd(self, cmd: int, data: bytes) -> bytes:
        return command(cmd, data, self.options["protocol"], self.options["device"])

    def send(self, channels, quarter_us) -> None:
        write_now(self.port, encode_targets(channels, quarter_us, self.options["protocol"], self.options["device"],
                                            self.options["multi"]))

    def get_position(self, channel: int) -> int:
        """The servo's current position (quarter-µs) as the controller reports it."""
        self.port.reset_input_buffer()
        self._polled = False
        self.port.write(self._cmd(GET_POSITION, bytes((channel,))))
        reply = self.port.read(2)
        if len(reply) != 2:
            raise FasError(f"maestro:{self.path}: no reply to Get Position")
        return reply[0] | reply[1] << 8

    def poll_errors(self) -> int | None:
        """Never waits: the reply to the last poll's Get Errors if it has come (else None), then asks again."""
        bits = None
        if self._polled and self.port.in_waiting >= 2:
            reply = self.port.read(self.port.in_waiting)
            bits = reply[-2] | reply[-1] << 8
        self.port.write(self._cmd(GET_ERRORS, b""))
        self._polled = True
        return bits

    @staticmethod
    def error_names(bits: int) -> list[str]:
        """The Maestro's error bits by name (its user's guide, Get Errors)."""
        return [name for i, name in enumerate(ERROR_NAMES) if bits >> i & 1] or [f"0x{bits:04x}"]

    def get_errors(self) -> int:
        """The controller's error bits (0: none), cleared by reading."""
        self.port.reset_input_buffer()
        self._polled = False
        self.port.write(self._cmd(GET_ERRORS, b""))
        reply = self.port.read(2)
        if len(reply) != 2:
            raise FasError(f"maestro:{self.path}: no reply to Get Errors")
        return reply[0] | reply[1] << 8

    def close(self) -> None:
        self.port.close()
