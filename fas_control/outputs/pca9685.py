"""`pca9685:PATH?baud=115200`: our Arduino sketch (devices/firmware/pca9685_servo/) driving a PCA9685
board, fed by the same COBS + CRC-16 frames as the input protocol, values in quarter-microseconds."""
from __future__ import annotations

from fas_control.errors import FasError

from .base import ControllerMissing

from .dmx import options
from .serial_write import write_now

MAX_CHANNELS = 16


def servo_frame(seq: int, channels, quarter_us) -> bytes:
    """One frame for the sketch (devices.protocols.encode_cobs_frame: the input protocol's framing)."""
    from fas_control.devices.protocols import encode_cobs_frame

    return encode_cobs_frame(seq, [(int(c), int(v)) for c, v in zip(channels, quarter_us)])


class Transport:
    def __init__(self, rest: str, actuators, port=None):
        import serial

        path, opts = options(rest, {"baud": 115200}, "pca9685")
        if not path:
            raise FasError("pca9685: needs the Arduino's serial port, e.g. pca9685:/dev/ttyACM0")
        for a in actuators:
            if a.channel >= MAX_CHANNELS:
                raise FasError(f"actuator {a.name}: a PCA9685 has channels 0..15, not {a.channel}")
        self.seq = 0
        try:
            self.port = port or serial.Serial(path, opts["baud"], timeout=0.2, write_timeout=0.5)
        except (serial.SerialException, OSError) as exc:
            raise ControllerMissing(f"pca9685:{path}: cannot open: {exc}") from None
        self.port.write(b"\x00")  # a delimiter first: the sketch resynchronises on it

    def send(self, channels, quarter_us) -> None:
        write_now(self.port, servo_frame(self.seq, channels, quarter_us))
        self.seq = (self.seq + 1) & 0xFF

    def close(self) -> None:
        self.port.close()
