"""`sacn:HOST?universe=1`: E1.31 (streaming ACN) over UDP through the `sacn` package, unicast to HOST
(or multicast when HOST is `multicast`); each servo frame is flushed at once."""
from __future__ import annotations

from fas_control.errors import FasError

from .dmx import Universe, options


class Transport:
    def __init__(self, rest: str, actuators):
        import sacn

        host, opts = options(rest, {"universe": 1, "priority": 100}, "sacn")
        if not host:
            raise FasError("sacn: needs a destination, e.g. sacn:192.168.1.50?universe=1 or sacn:multicast")
        if not 1 <= opts["universe"] <= 63999:
            raise FasError(f"sacn:{rest}: universe must be 1..63999")
        self.universe = Universe(actuators)
        self.number = opts["universe"]
        bind = "127.0.0.1" if host.startswith("127.") else "0.0.0.0"
        try:
            self.sender = sacn.sACNsender(bind_address=bind, bind_port=0, source_name="fas-control",
                                          universeDiscovery=False)
            self.sender.start()
        except OSError as exc:
            raise FasError(f"sacn:{rest}: {exc}") from None
        self.sender.manual_flush = True
        self.sender.activate_output(self.number)
        out = self.sender[self.number]
        out.priority = opts["priority"]
        if host == "multicast":
            out.multicast = True
        else:
            out.multicast, out.destination = False, host

    def send(self, channels, values) -> None:
        self.sender[self.number].dmx_data = self.universe.update(channels, values)
        self.sender.flush()

    def close(self) -> None:
        self.sender.stop()
