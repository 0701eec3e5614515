"""`osc:HOST:PORT`: each frame's AUs, muscles and jaw as one OSC bundle (python-osc), for game engines,
TouchDesigner or Blender: /fas/au/<n> f, /fas/muscle/<name> f, /fas/jaw f, /fas/emotion/<name> f,
/fas/frame i (frame number)."""
from __future__ import annotations

from fas_control.errors import FasError

from .base import ACTIVATIONS, Output, register


def parse_address(rest: str) -> tuple[str, int]:
    host, sep, port = rest.rpartition(":")
    if not sep:
        host, port = "127.0.0.1", rest
    try:
        number = int(port)
    except ValueError:
        raise FasError(f"osc:{rest}: expected HOST:PORT, e.g. osc:127.0.0.1:9000") from None
    if not 1 <= number <= 65535:
        raise FasError(f"osc:{rest}: port must be 1..65535")
    return host or "127.0.0.1", number


@register("osc")
class OscOutput(Output):
    """A frame sink (no image): one bundle per frame, sent from the frame loop thread."""

    needs = frozenset({ACTIVATIONS})

    def __init__(self, rest: str, prefix: str = "/fas", **_context):
        from pythonosc.udp_client import SimpleUDPClient

        self.host, self.port = parse_address(rest)
        self.prefix = prefix
        try:
            self.client = SimpleUDPClient(self.host, self.port)
        except OSError as exc:
            raise FasError(f"osc:{rest}: {exc}") from None
        self.sent = 0

    def bundle(self, frame):
        from pythonosc.osc_bundle_builder import IMMEDIATELY, OscBundleBuilder
        from pythonosc.osc_message_builder import OscMessageBuilder

        builder = OscBundleBuilder(IMMEDIATELY)

        def add(address, value, kind="f"):
            msg = OscMessageBuilder(address=f"{self.prefix}{address}")
            msg.add_arg(value, kind)
            builder.add_content(msg.build())

        add("/frame", int(frame.k), "i")
        state = frame.state
        for name, value in sorted((state.aus if state is not None else {}).items()):
            add(f"/au/{name}", float(value))
        for name, value in sorted((state.emotions if state is not None else {}).items()):
            add(f"/emotion/{name}", float(value))
        for name, value in sorted((frame.activations or {}).items()):
            add(f"/muscle/{name}", float(value))
        add("/jaw", float(frame.jaw))
        return builder.build()

    def write_frame(self, frame) -> None:
        self.client.send(self.bundle(frame))
        self.sent += 1
