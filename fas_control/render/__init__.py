"""Offscreen rendering of a face: `Renderer(face, width, height).render(vertices) -> uint8 (H, W, 3)`.

GL is chosen lazily (fas_control.render.gl), so importing this package, `contact_sheet` or
`VideoWriter` never imports PyOpenGL; `Renderer`, `RenderThread` and `render_png` load it on use.
"""
from __future__ import annotations

from .gl import add_gl_argument, choose_platform
from .normals import VertexNormals
from .sheet import contact_sheet
from .video import VideoWriter

_RENDERER_NAMES = ("Renderer", "RenderThread", "render_png", "save_png")

__all__ = ["Renderer", "RenderThread", "render_png", "save_png", "contact_sheet", "VideoWriter",
           "VertexNormals", "choose_platform", "add_gl_argument"]


def __getattr__(name):
    if name in _RENDERER_NAMES:
        from . import renderer

        return getattr(renderer, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
