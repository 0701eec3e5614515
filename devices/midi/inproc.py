"""The in-process MIDI bus: named output ports the simulated box (sim/midi_box.py) sends on and
readers with `api=inproc` subscribe to, the way a MIDI stack lists its ports."""
from __future__ import annotations

import threading
import time
from typing import Callable, Iterable

import mido
import mido.ports

class InprocOutput(mido.ports.BaseOutput):
    """An in-process MIDI output port; readers with api=inproc find it by name on `INPROC`."""

    def _open(self, hub: "InprocHub | None" = None, **kwargs):
        self._hub = hub or INPROC
        self._subscribers: list[Callable[[list[int], int], None]] = []
        self._sub_lock = threading.Lock()
        self._hub._add(self)

    def _send(self, msg: mido.Message) -> None:
        self.send_bytes(msg.bytes())

    def send_bytes(self, data: Iterable[int]) -> None:
        """Deliver raw bytes (which may be garbage) to every reader; the arrival time is taken here."""
        data = list(data)
        with self._sub_lock:
            subscribers = list(self._subscribers)
        for callback in subscribers:
            callback(data, time.monotonic_ns())

    def _close(self):
        self._hub._remove(self)
        with self._sub_lock:
            self._subscribers.clear()


class InprocHub:
    """Named in-process ports, the way a MIDI stack lists its ports."""

    def __init__(self):
        self._lock = threading.Lock()
        self._ports: dict[str, InprocOutput] = {}

    def _add(self, port: InprocOutput) -> None:
        with self._lock:
            if port.name in self._ports:
                raise OSError(f"in-process MIDI port {port.name!r} already exists")
            self._ports[port.name] = port

    def _remove(self, port: InprocOutput) -> None:
        with self._lock:
            if self._ports.get(port.name) is port:
                del self._ports[port.name]

    def port_names(self) -> list[str]:
        with self._lock:
            return list(self._ports)

    def subscribe(self, name: str, callback: Callable[[list[int], int], None]):
        with self._lock:
            port = self._ports.get(name)
        if port is None:
            raise OSError(f"in-process MIDI port {name!r} is gone")
        with port._sub_lock:
            port._subscribers.append(callback)
        return port, callback

    @staticmethod
    def unsubscribe(handle) -> None:
        port, callback = handle
        with port._sub_lock:
            if callback in port._subscribers:
                port._subscribers.remove(callback)


INPROC = InprocHub()

