"""One servo frame onto a serial port at once: a single os.write where the port has a file descriptor.

pyserial's write() also waits in select() for the port to be writable after every write (with a
write timeout): one more system call, and one more wait for the interpreter lock, per command on the
input -> actuator path. What the kernel does not take at once goes through pyserial's write (its
timeout, its errors)."""
from __future__ import annotations

import os


def write_now(port, data: bytes) -> None:
    """Write all of data to a pyserial port; a failure raises serial.SerialException, as port.write does."""
    fd = getattr(port, "fd", None)
    if isinstance(fd, int) and fd >= 0 and getattr(port, "is_open", False):
        try:
            n = os.write(fd, data)
        except BlockingIOError:  # the port's buffer is full: pyserial waits for it, up to its write timeout
            n = 0
        except OSError as exc:  # unplugged
            import serial

            raise serial.SerialException(f"write failed: {exc}") from exc
        if n == len(data):
            return
        data = data[n:]
    port.write(data)
