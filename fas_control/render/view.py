"""Camera views of a face (front, three-quarter, profile) and a zoom, and their command-line options.

A view is a yaw of the camera about the head's vertical axis; the camera always frames the head
(scene.head_points), not the whole mesh. Pure numpy and argparse: importing this module is cheap.
"""
from __future__ import annotations

import numpy as np

# camera yaw in degrees about +y; positive moves the camera toward the subject's right (-x), so
# the viewer sees the subject's right cheek, lit by the key light from the viewer's upper left
VIEWS = {"front": 0.0, "three-quarter": 35.0, "profile": 90.0}
DEFAULT_VIEW = "front"


def view_yaw(view: str) -> float:
    """The camera yaw of a named view, in radians; ValueError naming the choices if unknown."""
    if view not in VIEWS:
        raise ValueError(f"view must be one of {', '.join(VIEWS)}, not {view!r}")
    return float(np.radians(VIEWS[view]))


def check_zoom(zoom: float) -> float:
    """A zoom factor (> 0, finite); ValueError otherwise."""
    zoom = float(zoom)
    if not np.isfinite(zoom) or zoom <= 0:
        raise ValueError(f"zoom must be a positive number, not {zoom!r}")
    return zoom


def yaw_rotation(yaw: float) -> np.ndarray:
    """3x3 rotation by `yaw` radians about +y (a camera at +z moves toward -x for positive yaw)."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, 0.0, -s], [0.0, 1.0, 0.0], [s, 0.0, c]])


def _zoom(text: str) -> float:
    import argparse

    try:
        return check_zoom(float(text))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a positive number") from None


def add_view_arguments(parser, zoom: float = 1.0) -> None:
    """Add `--view {front,three-quarter,profile}` and `--zoom X` (default `zoom`) to a rendering command."""
    parser.add_argument("--view", choices=tuple(VIEWS), default=DEFAULT_VIEW,
                        help="camera view of the head (default front)")
    parser.add_argument("--zoom", type=_zoom, default=zoom, metavar="X",
                        help=f"magnify the head X times (default {zoom:g}; 1: the whole head in the picture)")


def view_options(args) -> dict:
    """Renderer keyword options (view, zoom) from parsed `add_view_arguments` options."""
    return {"view": getattr(args, "view", DEFAULT_VIEW), "zoom": getattr(args, "zoom", 1.0)}
