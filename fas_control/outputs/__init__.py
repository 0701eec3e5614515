"""Where frames go: one module per sink (video, PNG, preview, window, actuators and their controllers,
network), each registered by URL scheme, all fed by one `FrameDriver`."""
from __future__ import annotations

import importlib

from fas_control.errors import FasError

from .base import ACTIVATIONS, IMAGE, SCHEMES, VERTICES, Frame, Output, register

# scheme -> module that registers it (imported on first use, so GL, serial or network code loads lazily)
MODULES = {"video": "video", "png": "png", "preview": "preview", "window": "window", "osc": "osc"}
# actuator controller scheme -> module whose `Transport(rest, actuators)` drives it (docs/actuators.md)
ACTUATOR_SCHEMES = {"maestro": "maestro", "pca9685": "pca9685", "dmx": "enttec", "sacn": "sacn", "artnet": "artnet"}

__all__ = ["Frame", "Output", "register", "open_output", "SCHEMES", "ACTIVATIONS", "VERTICES", "IMAGE"]


def open_output(spec: str, **context) -> Output:
    """`SCHEME:REST` -> an open sink, e.g. `png:out/frames`, `video:take.mp4`, `preview:8080`, `osc:127.0.0.1:9000`."""
    scheme, sep, rest = spec.partition(":")
    scheme = scheme.lower()
    if not sep or scheme not in MODULES:
        raise FasError(f"output {spec!r}: unknown scheme; one of {', '.join(sorted(MODULES))}")
    importlib.import_module(f"{__name__}.{MODULES[scheme]}")
    return SCHEMES[scheme](rest, **context)
