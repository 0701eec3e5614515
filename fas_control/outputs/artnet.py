"""`artnet:HOST[:PORT]?universe=0`: Art-Net (ArtDmx) over UDP through the `stupidArtnet` package."""
from __future__ import annotations

from fas_control.errors import FasError

from .dmx import Universe, options


class Transport:
    def __init__(self, rest: str, actuators):
        from stupidArtnet import StupidArtnet

        target, opts = options(rest, {"universe": 0}, "artnet")
        host, _, port = target.partition(":")
        if not host:
            raise FasError("artnet: needs the node's address, e.g. artnet:192.168.1.60?universe=0")
        try:
            port = int(port or 6454)
        except ValueError:
            raise FasError(f"artnet:{rest}: the port must be a number") from None
        if not 0 <= opts["universe"] <= 32767:
            raise FasError(f"artnet:{rest}: universe must be 0..32767")
        self.universe = Universe(actuators)
        self.node = StupidArtnet(host, opts["universe"], 512, 50, True, False, None, False, port)

    def send(self, channels, values) -> None:
        self.node.set(bytearray(self.universe.update(channels, values)))
        self.node.show()

    def close(self) -> None:
        self.node.close()
