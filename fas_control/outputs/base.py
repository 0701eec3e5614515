"""What flows to the sinks: a `Frame`, the `Output` base class, and the registry of output schemes."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from fas_control.errors import FasError

# What a sink can ask of a frame: the muscle activations and jaw, the deformed mesh, the rendered picture.
ACTIVATIONS, VERTICES, IMAGE = "activations", "vertices", "image"


class ControllerMissing(FasError):
    """A controller that is not there (yet): unplugged, not powered, another port. The live loop retries it."""


@dataclass
class Frame:
    """One frame: time, face state and muscle activations; vertices and image only when a sink asked."""

    k: int
    t_ns: int
    state: object = None
    activations: dict | None = None
    jaw: float = 0.0
    vertices: np.ndarray | None = None
    image: np.ndarray | None = None
    inputs: Callable | None = None  # (device, control) -> latest normalised value or None


class Output:
    """A frame sink. `needs` says what its frames must carry; image sinks implement `write(k, t_ns, image)`
    and are called on the render thread, other sinks `write_frame(frame)` on the frame loop thread."""

    needs: frozenset = frozenset({IMAGE})

    def write(self, k: int, t_ns: int, image: np.ndarray) -> None:
        """Take the rendered picture (the base class drops it: a sink that only makes the frame render)."""

    def write_frame(self, frame: Frame) -> None:
        self.write(frame.k, frame.t_ns, frame.image)

    def close(self) -> None:
        pass


# scheme -> factory(rest_of_spec, **context) -> Output; a new output is one module that registers here
SCHEMES: dict[str, Callable[..., Output]] = {}


def register(scheme: str):
    """Class decorator: `@register("png")` makes `open_output("png:PATH")` build that class."""
    def wrap(factory):
        SCHEMES[scheme] = factory
        return factory
    return wrap
