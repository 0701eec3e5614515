"""`osc:PORT` (or `osc:HOST:PORT`): OSC messages from TouchOSC, Open Stage Control or any OSC sender.

Each message's address (without the leading slash) is the control id, its first number the value:
`/1/fader1 0.42` -> control `1/fader1`, value 0.42. Values are expected 0..1 (TouchOSC's default;
`min=`/`max=` rescale another range); messages without a number are counted as bad input.
The server listens on 127.0.0.1 unless a host is given (`osc:0.0.0.0:8000` for a phone on the LAN).
"""
from __future__ import annotations

import math
import threading
import time

from fas_control.errors import FasError
from fas_control.events import ABS, ControlEvent

from .base import DeviceReader, register_scheme


def parse_listen(target: str) -> tuple[str, int]:
    """`8000` or `HOST:8000` -> (host, port); host 127.0.0.1 when not given."""
    host, sep, port = target.rpartition(":")
    try:
        number = int(port)
    except ValueError:
        raise FasError(f"osc:{target}: expected PORT or HOST:PORT, e.g. osc:8000") from None
    if not 0 <= number <= 65535:
        raise FasError(f"osc:{target}: port must be 0..65535")
    return (host if sep and host else "127.0.0.1"), number


class OscReader(DeviceReader):
    """A UDP OSC server (python-osc) on its own thread; every numeric message is a control event."""

    def __init__(self, target: str, options: dict, spec: str, alias: str | None = None):
        super().__init__(spec, alias)
        self.host, self.port = parse_listen(target)
        try:
            self.low, self.high = float(options.get("min", 0.0)), float(options.get("max", 1.0))
        except ValueError:
            raise FasError(f"{spec}: min= and max= must be numbers") from None
        if not (math.isfinite(self.low) and math.isfinite(self.high)) or self.low == self.high:
            raise FasError(f"{spec}: min= and max= must be different finite numbers")
        self._server = None

    def _handle(self, address: str, *args) -> None:
        number = next((a for a in args if isinstance(a, (int, float)) and not isinstance(a, bool)), None)
        if number is None and args and isinstance(args[0], bool):
            number = float(args[0])
        if number is None or not math.isfinite(float(number)):
            self._count("no_number")
            return
        value = (float(number) - self.low) / (self.high - self.low)
        self._deliver(ControlEvent(time.monotonic_ns(), self.alias, address.lstrip("/"), number, value, ABS))

    def _run(self, stop: threading.Event) -> None:
        from pythonosc.dispatcher import Dispatcher
        from pythonosc.osc_server import BlockingOSCUDPServer

        dispatcher = Dispatcher()
        dispatcher.set_default_handler(self._handle)
        try:
            server = BlockingOSCUDPServer((self.host, self.port), dispatcher)
        except OSError as exc:
            self._set_state("lost", f"cannot listen on UDP {self.host}:{self.port}: {exc.strerror or exc}")
            return
        self._server = server
        self.port = server.server_address[1]
        self._set_state("connected", f"listening on UDP {self.host}:{self.port}")
        server.timeout = 0.1
        try:
            while not stop.is_set():
                server.handle_request()
        finally:
            server.server_close()


def _open(target, options, spec=None, alias=None):
    return OscReader(target, options, spec or f"osc:{target}", alias)


register_scheme("osc", _open)
