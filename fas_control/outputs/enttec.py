"""`dmx:PATH`: an Enttec DMX USB Pro over its serial widget protocol (label 6, Output Only Send DMX)."""
from __future__ import annotations

from fas_control.errors import FasError

from .base import ControllerMissing

from .dmx import Universe, options
from .serial_write import write_now

START, END, SEND_DMX = 0x7E, 0xE7, 6


def widget_message(label: int, data: bytes) -> bytes:
    """0x7E, label, length LSB, MSB, data, 0xE7."""
    return bytes((START, label, len(data) & 0xFF, len(data) >> 8)) + data + bytes((END,))


def dmx_packet(levels: bytes) -> bytes:
    """A Send DMX message: start code 0, then the slots."""
    return widget_message(SEND_DMX, b"\x00" + levels)


class Transport:
    def __init__(self, rest: str, actuators, port=None):
        import serial

        path, opts = options(rest, {"baud": 57600}, "dmx")
        if not path:
            raise FasError("dmx: needs the widget's serial port, e.g. dmx:/dev/ttyUSB0")
        self.universe = Universe(actuators)
        try:
            self.port = port or serial.Serial(path, opts["baud"], timeout=0.2, write_timeout=0.5)
        except (serial.SerialException, OSError) as exc:
            raise ControllerMissing(f"dmx:{path}: cannot open: {exc}") from None

    def send(self, channels, values) -> None:
        write_now(self.port, dmx_packet(self.universe.update(channels, values)))

    def close(self) -> None:
        self.port.close()
