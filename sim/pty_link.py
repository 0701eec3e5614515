"""The cable of a simulated serial device: a real pseudo-terminal whose slave is reached through a
stable symlink (like udev's /dev/serial/by-id), made on plug and removed on unplug."""
from __future__ import annotations

import os
import tty


def plug_pty(link: str, raw_master: bool = False, blocking: bool = True) -> tuple[int, int]:
    """A new pty (both ends raw when `raw_master`), `link` pointed at its slave; returns (master, slave)."""
    master, slave = os.openpty()
    tty.setraw(slave)
    if raw_master:
        tty.setraw(master)
    os.set_blocking(master, blocking)
    tmp = link + ".new"
    os.symlink(os.ttyname(slave), tmp)
    os.replace(tmp, link)
    return master, slave


def unplug_pty(link: str, *fds: int | None) -> None:
    """Pull the cable: the link disappears and both ends close (the host's port fails)."""
    try:
        os.unlink(link)
    except FileNotFoundError:
        pass
    for fd in fds:
        if fd is not None:
            try:
                os.close(fd)
            except OSError:
                pass
