"""A Pololu Maestro twin on a real pty: decodes the compact and Pololu protocols, answers Get Position
and Get Errors, and simulates each servo moving toward its target under its speed and acceleration
(the Maestro's units: 0.25 µs per 10 ms, and per 10 ms per 80 ms), updating every 10 ms."""
from __future__ import annotations

import threading
from dataclasses import dataclass

from .pty_device import PtyDevice

LENGTHS = {0x84: 3, 0x87: 3, 0x89: 3, 0x90: 1, 0xA1: 0, 0xA2: 0, 0x93: 0}  # data bytes after the command
NAMES = {0x84: "target", 0x87: "speed", 0x89: "accel", 0x90: "get_position", 0xA1: "get_errors",
         0xA2: "go_home", 0x93: "get_moving", 0x9F: "multi"}
UPDATE_NS = 10_000_000
QUERIES = ("get_position", "get_errors", "get_moving")


@dataclass
class Servo:
    target: int = 0  # quarter-µs; 0 = off (no pulses), as on a real Maestro after power-up
    position: float = 0.0
    speed: int = 0  # 0 = unlimited
    accel: int = 0
    velocity: float = 0.0  # quarter-µs per 10 ms

    def update(self) -> None:
        """One 10 ms update."""
        if self.target == 0:
            return
        if self.position == 0.0:  # first pulse: the Maestro starts at the target
            self.position = float(self.target)
            return
        gap = self.target - self.position
        limit = float(self.speed) if self.speed else abs(gap)
        if self.accel:
            dv = self.accel / 8.0  # per 10 ms: accel units are per 10 ms per 80 ms
            brake = (2.0 * dv * abs(gap)) ** 0.5
            want = min(limit, brake, abs(gap))
            v = abs(self.velocity)
            v = min(want, v + dv) if want > v else max(want, v - dv)
        else:
            v = min(limit, abs(gap))
        step = min(v, abs(gap))
        self.position += step if gap > 0 else -step
        self.velocity = (v if gap > 0 else -v) if step else 0.0
        if self.position == self.target:
            self.velocity = 0.0


@dataclass
class Command:
    t_ns: int
    name: str
    channel: int | None
    value: int | None
    raw: bytes
    first: bool = True  # False for the 2nd.. targets decoded from one Set Multiple Targets


class MaestroDecoder:
    """Bytes -> Commands, for both protocols (Pololu: 0xAA, device, command & 0x7F); `device` filters."""

    def __init__(self, device: int = 12):
        self.device = device
        self._buf = bytearray()
        self.errors = 0  # bytes that were not a command

    def feed(self, data: bytes, t_ns: int = 0) -> list[Command]:
        self._buf += data
        out = []
        while self._buf:
            b = self._buf[0]
            if b == 0xAA:
                if len(self._buf) < 3:
                    break
                device, cmd = self._buf[1], self._buf[2] | 0x80
                body_at, ours = 3, device == self.device
            elif b & 0x80:
                cmd, body_at, ours = b, 1, True
            else:
                self.errors += 1
                del self._buf[0]
                continue
            if cmd == 0x9F:
                if len(self._buf) < body_at + 2:
                    break
                n = body_at + 2 + 2 * self._buf[body_at]
            elif cmd in LENGTHS:
                n = body_at + LENGTHS[cmd]
            else:
                self.errors += 1
                del self._buf[0]
                continue
            if len(self._buf) < n:
                break
            raw, body = bytes(self._buf[:n]), bytes(self._buf[body_at:n])
            del self._buf[:n]
            if not ours:
                continue
            if cmd == 0x9F:
                count, first = body[0], body[1]
                for i in range(count):
                    lo, hi = body[2 + 2 * i], body[3 + 2 * i]
                    out.append(Command(t_ns, "target", first + i, lo | hi << 7, raw, i == 0))
            elif cmd in (0x84, 0x87, 0x89):
                out.append(Command(t_ns, NAMES[cmd], body[0], body[1] | body[2] << 7, raw))
            elif cmd == 0x90:
                out.append(Command(t_ns, NAMES[cmd], body[0], None, raw))
            else:
                out.append(Command(t_ns, NAMES[cmd], None, None, raw))
        return out


class MaestroBox(PtyDevice):
    """The twin: `commands` (every decoded command), `history` [(t_ns, channel, target, position)]
    every 10 ms while a servo has a target, `servos` the simulated state."""

    def __init__(self, channels: int = 12, device: int = 12):
        self.decoder = MaestroDecoder(device)
        self.servos = [Servo() for _ in range(channels)]
        self.commands: list[Command] = []
        self.history: list[tuple[int, int, int, float]] = []
        self.error_bits = 0  # what the next Get Errors reports (a test sets it)
        self.lock = threading.Lock()
        self._next_update: int | None = None
        super().__init__("ttyMaestro")

    def on_bytes(self, data: bytes, t_ns: int) -> None:
        with self.lock:
            for c in self.decoder.feed(data, t_ns):
                self.commands.append(c)
                if c.channel is not None and c.channel >= len(self.servos):
                    continue
                if c.name == "target":
                    self.servos[c.channel].target = c.value
                elif c.name == "speed":
                    self.servos[c.channel].speed = c.value
                elif c.name == "accel":
                    self.servos[c.channel].accel = c.value
                elif c.name == "get_position":
                    p = int(round(self.servos[c.channel].position))
                    self.reply(bytes((p & 0xFF, p >> 8)))
                elif c.name == "get_errors":  # the bits are cleared by reading them, as on a Maestro
                    bits, self.error_bits = self.error_bits, 0
                    self.reply(bytes((bits & 0xFF, bits >> 8 & 0xFF)))

    def idle(self, t_ns: int) -> None:
        with self.lock:
            if self._next_update is None:
                self._next_update = t_ns
            while t_ns >= self._next_update:
                for ch, s in enumerate(self.servos):
                    s.update()
                    if s.target:
                        self.history.append((self._next_update, ch, s.target, s.position))
                self._next_update += UPDATE_NS

    def targets(self) -> list[Command]:
        with self.lock:
            return [c for c in self.commands if c.name == "target"]

    def wire(self) -> bytes:
        """Every command's bytes as received (to compare command streams), less the queries (Get
        Position, Get Errors: the host polls those on the wall clock)."""
        with self.lock:
            return b"".join(c.raw for c in self.commands if c.first and c.name not in QUERIES)
