"""Offscreen face renderer (EGL or OSMesa) with in-place per-frame vertex updates.

The default path draws with our own GL code (fast.FaceDraw: per-vertex lighting, one draw call a
frame); `lean_shader=False` renders the same scene through pyrender's shaders, as a reference.

Threading: a `Renderer` owns a GL context. Create it, render with it and close it on one thread;
other threads hand vertex arrays to a `RenderThread`, which owns a Renderer on its own thread.
"""
from __future__ import annotations

import collections

import os
import threading
import time
from functools import lru_cache
from pathlib import Path

import numpy as np

from ..errors import FasError
from ..outfiles import make_parent
from .fast import FaceDraw, mouth_light
from .gl import PACKAGES, choose_platform
from .normals import VertexNormals
from .wrinkles import Wrinkles, add_wrinkles
from .scene import build_scene

SOFTWARE_RENDERERS = ("llvmpipe", "softpipe", "swrast", "software")


@lru_cache(maxsize=1)
def _gl_renderer_class():
    """pyrender.Renderer subclass (the lean_shader=False reference path): stable program cache,
    optional MSAA, colour-only readback."""
    import pyrender
    from OpenGL import GL
    from pyrender.shader_program import ShaderProgram, ShaderProgramCache

    class StableProgramCache(ShaderProgramCache):
        """Program cache keyed by shaders and defines only (pyrender's key embeds a context
        object that is new on every call under OSMesa, which compiles a program per frame)."""

        def get_program(self, vertex_shader, fragment_shader, geometry_shader=None, defines=None):
            defines = dict(defines or {})
            files = (vertex_shader, fragment_shader, geometry_shader)
            key = tuple(sorted([(os.path.basename(f), 1) for f in files if f] + list(defines.items())))
            program = self._program_cache.get(key)
            if program is None:
                paths = [os.path.join(self.shader_dir, f) if f else None for f in files]
                program = ShaderProgram(paths[0], paths[1], geometry_shader=paths[2], defines=defines)
                self._program_cache[key] = program
            return program

    class FaceGLRenderer(pyrender.Renderer):
        """pyrender's renderer with the leaks and the per-frame waste taken out."""

        def __init__(self, width, height, samples):
            super().__init__(width, height)
            self._program_cache = StableProgramCache()
            self.samples = int(samples)
            self._max_lights = None
            self.color = np.empty((height, width, 4), dtype=np.uint8)  # RGBA reads skip a format conversion

        draw_order = None  # mesh nodes front to back (skin first), so early-z skips hidden parts
        behind = frozenset()  # ids of primitives drawn in the back half of the depth range

        def _bind_and_draw_primitive(self, primitive, pose, program, flags):
            # Static parts (eyes, mouth bag) live in depth [0.5, 1] and the skin in [0, 0.5]:
            # a part never covers skin, even where a deformation pulls the skin behind it;
            # it only shows through the openings.
            GL.glDepthRange(*((0.5, 1.0) if id(primitive) in self.behind else (0.0, 0.5)))
            super()._bind_and_draw_primitive(primitive, pose, program, flags)
            GL.glDepthRange(0.0, 1.0)

        def _sorted_mesh_nodes(self, scene):
            return self.draw_order if self.draw_order is not None else super()._sorted_mesh_nodes(scene)

        def __del__(self):
            pass  # pyrender's __del__ would delete GL names in whatever context is current

        def _compute_max_n_lights(self, flags):
            if self._max_lights is None:  # our flags never change; skip a glGet per draw
                self._max_lights = tuple(super()._compute_max_n_lights(flags))
            return list(self._max_lights)

        def _configure_main_framebuffer(self):
            if self.samples:
                return super()._configure_main_framebuffer()
            if self._main_fb is not None:
                return
            self._main_cb, self._main_db = GL.glGenRenderbuffers(2)
            GL.glBindRenderbuffer(GL.GL_RENDERBUFFER, self._main_cb)
            GL.glRenderbufferStorage(GL.GL_RENDERBUFFER, GL.GL_RGBA8, self.viewport_width, self.viewport_height)
            GL.glBindRenderbuffer(GL.GL_RENDERBUFFER, self._main_db)
            GL.glRenderbufferStorage(GL.GL_RENDERBUFFER, GL.GL_DEPTH_COMPONENT24,
                                     self.viewport_width, self.viewport_height)
            self._main_fb = GL.glGenFramebuffers(1)
            GL.glBindFramebuffer(GL.GL_DRAW_FRAMEBUFFER, self._main_fb)
            GL.glFramebufferRenderbuffer(GL.GL_DRAW_FRAMEBUFFER, GL.GL_COLOR_ATTACHMENT0,
                                         GL.GL_RENDERBUFFER, self._main_cb)
            GL.glFramebufferRenderbuffer(GL.GL_DRAW_FRAMEBUFFER, GL.GL_DEPTH_ATTACHMENT,
                                         GL.GL_RENDERBUFFER, self._main_db)
            self._main_fb_ms = self._main_fb  # draw straight into the single-sample buffer
            self._main_fb_dims = (self.viewport_width, self.viewport_height)

        def _delete_main_framebuffer(self):
            if self.samples:
                return super()._delete_main_framebuffer()
            if self._main_fb is not None:
                GL.glDeleteFramebuffers(1, [self._main_fb])
                GL.glDeleteRenderbuffers(2, [self._main_cb, self._main_db])
            self._main_fb = self._main_cb = self._main_db = None
            self._main_fb_ms = self._main_cb_ms = self._main_db_ms = None
            self._main_fb_dims = (None, None)

        def _read_main_framebuffer(self, scene, flags):
            width, height = self._main_fb_dims
            if self._main_fb_ms != self._main_fb:
                GL.glBindFramebuffer(GL.GL_READ_FRAMEBUFFER, self._main_fb_ms)
                GL.glBindFramebuffer(GL.GL_DRAW_FRAMEBUFFER, self._main_fb)
                GL.glBlitFramebuffer(0, 0, width, height, 0, 0, width, height,
                                     GL.GL_COLOR_BUFFER_BIT, GL.GL_LINEAR)
            GL.glBindFramebuffer(GL.GL_READ_FRAMEBUFFER, self._main_fb)
            GL.glReadPixels(0, 0, width, height, GL.GL_RGBA, GL.GL_UNSIGNED_BYTE, self.color)
            return self.color

    return FaceGLRenderer


@lru_cache(maxsize=1)
def _shared_display_egl_class():
    """pyrender's EGLPlatform minus eglTerminate: every Renderer on a device shares one display,
    and terminating it (pyrender does, also from __del__) would kill the other contexts."""
    from OpenGL import EGL
    from pyrender.platforms.egl import EGLPlatform

    class SharedDisplayEGLPlatform(EGLPlatform):
        def delete_context(self):
            if self._egl_display is not None and self._egl_context is not None:
                EGL.eglMakeCurrent(self._egl_display, EGL.EGL_NO_SURFACE, EGL.EGL_NO_SURFACE,
                                   EGL.EGL_NO_CONTEXT)
                EGL.eglDestroyContext(self._egl_display, self._egl_context)
            self._egl_context = None

        def __del__(self):
            pass  # contexts are freed by Renderer.close on their own thread, never by the GC

    return SharedDisplayEGLPlatform


def _open_context(platform: str, width: int, height: int):
    """A current pyrender platform context (EGL or OSMesa); FasError naming the package if not."""
    try:
        if platform == "egl":
            from pyrender.platforms import egl

            device = egl.get_device_by_index(int(os.environ.get("EGL_DEVICE_ID", "0")))
            context = _shared_display_egl_class()(width, height, device=device)
        else:
            from pyrender.platforms.osmesa import OSMesaPlatform

            context = OSMesaPlatform(width, height)
        context.init_context()
        context.make_current()
    except Exception as exc:  # PyOpenGL raises assorted types (AssertionError, GLError, ...)
        raise FasError(f"offscreen OpenGL: cannot create a {platform} context ({type(exc).__name__}: "
                       f"{exc}); install the system package {PACKAGES[platform]}") from exc
    return context


class Renderer:
    """Renders a face's vertex arrays to RGB images; one thread creates, uses and closes it.

    `Renderer(face, width=512, height=512, platform=None, samples=None)`; `platform` is "egl",
    "osmesa" or None (auto, see gl.choose_platform); `samples` is the MSAA count
    (default 0 on a software renderer, 4 on a GPU); `lean_shader=True` draws with our own GL path
    (fast.FaceDraw: the metallic-roughness look of pyrender's shaders, one draw call a frame),
    `lean_shader=False` through pyrender's full PBR shaders (the reference; slower on llvmpipe);
    `lighting` ("vertex", the default, or "pixel") is where the lean path evaluates the BRDF:
    per vertex is ~1.7x faster at 512 px on llvmpipe (~3x at 1024) and looks the same while
    triangles cover a few pixels (the default face, 8k-30k vertices, at up to 1024 px); `normals`
    is the VertexNormals weighting ("area", the fastest, or "angle" as trimesh); `parts=False`
    leaves out eyeballs and mouth bag; `view` ("front", "three-quarter", "profile": view.VIEWS) and
    `zoom` (2 = the head twice as large) place the camera, which frames the head; `shading`
    ("skin", the default: wrapped, subsurface-like diffuse and per-part materials, or "pbr": one
    metallic-roughness material, as pyrender) is the lean path's lighting model; `moving` (lean
    path) is which skin vertices may move: a bool mask or indices (split.movable_vertices of the
    rig's deformer) or a function returning them, None (learn them: the first LEARN_FRAMES frames
    are drawn whole, then the skin is cut for what moved in them) or False (redraw the whole skin
    each frame). A cut costs ~80 ms at 30k vertices, so one-off renders never cut.
    The rest of the skin is drawn once into the backdrop; a frame that moves another vertex is
    drawn whole, and the set grows to include it (split.py). While the changes from frame to frame
    stay inside a small part of that set (one fader moving), the skin is also cut narrow: the
    backdrop then holds the whole face in the current pose but that part, and a frame that changes
    only it redraws only it (`narrow_share`); any other frame uses the rig's cut as before. The
    narrow cut is made by `after_frame()`, which the owner calls once a frame is handed on.
    """

    MAX_SPLITS = 16  # re-cuts of the skin (a new vertex moved) before it is drawn whole for good
    NARROW_FRAMES = 4  # changing frames whose changes together make the set a narrow cut redraws
    NARROW_SHARE = 0.5  # a narrow cut only for a set of at most this share of the rig's moving vertices
    NARROW_EVERY = 60  # frames between two narrow cuts at least (a cut costs ~30 ms at 30k vertices)
    LEARN_FRAMES = 30  # moving=None: frames drawn whole (noting what moves) before the first cut

    def __init__(self, face, width: int = 512, height: int = 512, platform: str | None = None,
                 samples: int | None = None, lean_shader: bool = True, normals: str = "area",
                 parts: bool = True, lighting: str = "vertex", view: str = "front", zoom: float = 1.0,
                 shading: str = "skin", moving=None, wrinkles: bool = True):
        from .fast import SHADINGS
        from .view import check_zoom, view_yaw

        view_yaw(view), check_zoom(zoom)  # ValueError before a context is made
        if shading not in SHADINGS:
            raise ValueError(f"shading must be one of {', '.join(SHADINGS)}, not {shading!r}")
        self.face, self.width, self.height = face, int(width), int(height)
        self.view, self.zoom, self.shading = view, float(zoom), shading
        self.platform = choose_platform(platform)
        self._owner = threading.get_ident()
        self._context = _open_context(self.platform, self.width, self.height)
        try:
            self._setup(face, samples, lean_shader, normals, parts, lighting, wrinkles)
            self._setup_split(moving)
        except BaseException:
            self._context.delete_context()
            raise
        self.frames_rendered = 0
        self._closed = False

    def _setup(self, face, samples, lean_shader, normals, parts, lighting, wrinkles=True) -> None:
        """Build the scene and upload it into the (current) new context."""
        from OpenGL import GL
        from pyrender.constants import RenderFlags

        self._GL = GL
        self.gl_renderer = GL.glGetString(GL.GL_RENDERER).decode(errors="replace")
        software = any(name in self.gl_renderer.lower() for name in SOFTWARE_RENDERERS)
        self.samples = (0 if software else 4) if samples is None else int(samples)
        self._n_vertices = len(face.vertices)
        self._normals = VertexNormals(face.faces, len(face.vertices), weighting=normals)
        self.face_scene = build_scene(face, self.width, self.height, normals=self._normals(face.vertices),
                                      parts=parts, view=self.view, zoom=self.zoom)
        self.lighting = lighting
        self._wrinkles = Wrinkles(face) if lean_shader and self.shading == "skin" and wrinkles else None
        self._wrinkle_rows: dict = {}  # id(cut) or None (whole skin) -> (rows of Wrinkles.index, their rows in the upload)
        if lean_shader:
            self._gl = None
            self._draw = FaceDraw(GL, self.face_scene, self.width, self.height, self.samples, lighting,
                                  self.shading)
            return
        self._draw = None
        self._into_osmesa_buffer = self.platform == "osmesa"
        self._flags = RenderFlags.NONE if self._into_osmesa_buffer else RenderFlags.OFFSCREEN
        self._gl = _gl_renderer_class()(self.width, self.height, 0 if self._into_osmesa_buffer else self.samples)
        nodes = self.face_scene.scene.mesh_nodes
        self._gl.draw_order = sorted(nodes, key=lambda node: node.mesh.name != "skin")
        self._gl.behind = frozenset(id(p) for node in nodes if node.mesh.name != "skin" for p in node.mesh.primitives)
        self._gl._update_context(self.face_scene.scene, self._flags)  # upload every buffer once
        self._vbo = self.face_scene.skin._buffers[0]
        # the skin VBO interleaves position, normal and (if the skin has vertex colours) colour
        colors = self.face_scene.skin.color_0
        self._interleaved = np.empty((len(face.vertices), 6 if colors is None else 10), dtype=np.float32)
        if colors is not None:
            self._interleaved[:, 6:] = colors

    def _setup_split(self, moving) -> None:
        """State of the moving/static cut of the skin (split.py); cut now if `moving` is given."""
        self._split = self._split_normals = None
        self._splits = 0
        self._split_off = self._draw is None or moving is False or self._normals.weighting != "area"
        self._moving = self._seen = None
        self._learned = 0
        self._narrow = None  # (SkinSplit, SplitNormals, base[fixed], mouth light or None) of the narrow cut
        self._last = None  # the last frame's vertices
        self._recent = collections.deque(maxlen=self.NARROW_FRAMES)  # what changed in the last changing frames
        self._recent_light = collections.deque(maxlen=self.NARROW_FRAMES)  # and their mouth light
        self._pending = None  # the narrow cut planned by the last frame: (its vertices, changing, light)
        self._last_slot = None  # the cut the last frame was drawn with
        self._since_narrow = self.NARROW_EVERY
        self.narrow_cuts = 0
        if not self._split_off and moving is not None:
            if callable(moving):
                moving = moving()
            mask = np.zeros(self._n_vertices, dtype=bool)
            mask[np.asarray(moving)] = True
            if mask.any():  # nothing named: learn, as for None
                self._cut(mask)

    def _cut(self, moving: np.ndarray) -> bool:
        """Cut the skin for the `moving` mask (False: too much of it moves, or too many cuts: the
        skin is drawn whole from now on)."""
        from .split import MAX_MOVING_SHARE, SplitNormals, split_skin

        self._moving = moving
        self._splits += 1
        moving = self._with_mouth_lit(moving)
        if moving.mean() > MAX_MOVING_SHARE or self._splits > self.MAX_SPLITS:
            self._split_off, self._split, self._narrow = True, None, None
            self._draw.set_split(None)
            self._draw.set_split(None, slot="narrow")
            return False
        rest = self.face.vertices
        self._split = split_skin(self.face.faces, self._n_vertices, moving)
        self._split_normals = SplitNormals(self._split, self.face.faces, rest)
        self._fixed_rest = np.ascontiguousarray(rest[self._split.fixed])
        self._draw.set_split(self._split, rest, self._normals.area_sums(rest))
        return True

    def _with_mouth_lit(self, moving: np.ndarray) -> np.ndarray:
        """`moving` and the skin lit by the mouth's opening (teeth, tongue: a per-frame uniform)."""
        materials = self.face_scene.materials.get("skin")
        return moving if materials is None else moving | (np.asarray(materials)[:, 3] < 0)

    def _track(self, vertices: np.ndarray, light: float) -> None:
        """Note what changed since the last frame (one the narrow cut does not fit); once
        NARROW_FRAMES changing frames have been seen, plan a narrow cut, in this frame's pose, for
        what changed in the last NARROW_FRAMES of them (`after_frame` makes it)."""
        if self._last is None:
            self._last = vertices.copy()
            return
        changed = np.any(vertices != self._last, axis=1)
        np.copyto(self._last, vertices)
        self._since_narrow += 1
        if not changed.any():
            return
        self._recent.append(changed)
        self._recent_light.append(light)
        if len(self._recent) < self.NARROW_FRAMES or self._since_narrow < self.NARROW_EVERY \
                or self._moving is None:
            return
        steady = all(x == light for x in self._recent_light)
        self._pending = (vertices.copy(), np.logical_or.reduce(self._recent), light if steady else None)

    def after_frame(self) -> bool:
        """Make the narrow cut the last frame planned (the render thread calls this once the frame
        is handed on and nothing waits): its backdrop is the rig's cut's plus that frame's redrawn
        triangles outside the narrow part, so it costs about a frame's draw. True if it did."""
        pending, self._pending = self._pending, None
        if pending is None or self._last_slot != "wide" or self._split is None:
            return False
        self._check_thread()
        self._context.make_current()
        return self._cut_narrow(*pending)

    def _cut_narrow(self, vertices: np.ndarray, changing: np.ndarray, light: float | None) -> bool:
        """Cut the skin for the `changing` vertices over a backdrop of the face in the pose `vertices`
        (the frame just drawn with the rig's cut); with the mouth's light steady at `light`, the skin
        it lights stays in the backdrop too (a frame with another light does not fit the cut), else
        it is redrawn every frame."""
        from .split import SplitNormals, split_skin

        moving = changing if light is not None else self._with_mouth_lit(changing)
        self._since_narrow = 0
        wide = self._split
        if moving.sum() > self.NARROW_SHARE * wide.moving.sum() or (moving & ~wide.moving).any():
            return False
        base = np.ascontiguousarray(vertices)
        split = split_skin(self.face.faces, self._n_vertices, moving)
        kept = wide.drawn_faces[~split.redrawn[np.flatnonzero(wide.redrawn)]]
        self._narrow = (split, SplitNormals(split, self.face.faces, base),
                        np.ascontiguousarray(base[split.fixed]), light)
        self._draw.derive_split("narrow", split, base, "wide", kept)
        self.narrow_cuts += 1
        return True

    def _use_split(self, vertices: np.ndarray, light: float) -> str | None:
        """The cut this frame can be drawn with: "narrow" if only the narrow cut's set changed from
        its pose, "wide" if only vertices of the rig's moving set left their rest position
        (re-cutting with the new ones first if needed), else None (the whole skin)."""
        if self._split_off:
            return None
        fits = self._narrow is not None and self._narrow[3] in (None, light) \
            and np.array_equal(np.take(vertices, self._narrow[0].fixed, axis=0), self._narrow[2])
        if fits:  # (a frame that fits teaches nothing new)
            return "narrow"
        self._track(vertices, light)
        return "wide" if self._use_wide(vertices) else None

    def _use_wide(self, vertices: np.ndarray) -> bool:
        """True if this frame can be drawn with the rig's cut (re-cutting it first if needed)."""
        if self._split is not None and np.array_equal(np.take(vertices, self._split.fixed, axis=0),
                                                      self._fixed_rest):
            return True
        changed = np.any(vertices != self.face.vertices, axis=1)
        if self._moving is None:  # learning: draw whole, note what moves, cut after LEARN_FRAMES
            self._seen = changed if self._seen is None else self._seen | changed
            self._learned += 1
            if self._learned < self.LEARN_FRAMES or not self._seen.any():
                return False
            return self._cut(self._seen)
        return self._cut(changed | self._moving)

    @property
    def narrow_share(self) -> float | None:
        """Share of the skin's triangles a frame of the narrow cut draws, None without one."""
        return None if self._narrow is None else len(self._narrow[0].drawn_faces) / len(self.face.faces)

    @property
    def split_share(self) -> float | None:
        """Share of the skin's triangles drawn per frame when cut (split.py), None when drawn whole."""
        if self._split is None:
            return None
        return len(self._split.drawn_faces) / len(self.face.faces)

    def _wrinkle(self, normals: np.ndarray, vertices: np.ndarray, cut) -> None:
        """Tilt the normals (of the cut's drawn vertices, or of the whole skin) by the wrinkle lines
        of this frame's compressed skin (wrinkles.py; "skin" shading only)."""
        wrinkles = self._wrinkles
        if wrinkles is None or vertices is self.face.vertices:
            return
        key = None if cut is None else id(cut)
        rows = self._wrinkle_rows.get(key)
        if rows is None:
            if cut is None:
                rows = (wrinkles.plan(), wrinkles.index)
            else:
                compact = np.full(self._n_vertices, -1, dtype=np.int64)
                compact[cut.drawn] = np.arange(len(cut.drawn))
                which = np.flatnonzero(compact[wrinkles.index] >= 0)
                rows = (wrinkles.plan(which), compact[wrinkles.index[which]])
            self._wrinkle_rows = {k: v for k, v in self._wrinkle_rows.items() if k is None} | {key: rows}
        plan, at = rows
        add_wrinkles(normals, at, wrinkles.offsets(vertices, plan))

    def _check_thread(self):
        if self._closed:
            raise RuntimeError("Renderer is closed")
        if threading.get_ident() != self._owner:
            raise RuntimeError("Renderer used from a thread that did not create it; "
                               "hand vertices to a RenderThread instead")

    def _upload(self, vertices: np.ndarray) -> None:
        """Overwrite the skin's interleaved position+normal VBO in place (glBufferSubData)."""
        GL = self._GL
        self._interleaved[:, :3] = vertices
        self._interleaved[:, 3:6] = self._normals(vertices)
        GL.glBindBuffer(GL.GL_ARRAY_BUFFER, self._vbo)
        GL.glBufferSubData(GL.GL_ARRAY_BUFFER, 0, self._interleaved.nbytes, self._interleaved)
        GL.glBindBuffer(GL.GL_ARRAY_BUFFER, 0)

    def render(self, vertices=None) -> np.ndarray:
        """RGB image uint8 (height, width, 3) of the face with `vertices` (N, 3); None = rest pose."""
        self._check_thread()
        vertices = self.face.vertices if vertices is None else np.asarray(vertices, dtype=np.float64)
        if vertices.shape != (self._n_vertices, 3):
            raise ValueError(f"vertices must have shape {(self._n_vertices, 3)}, not {vertices.shape}")
        if not np.isfinite(vertices).all():
            raise ValueError("vertices contain NaN or infinity")
        self._context.make_current()
        if self._draw is not None:
            light = mouth_light(self.face, vertices)
            split = self._use_split(vertices, light)
            if split:
                cut, normals = self._narrow[:2] if split == "narrow" else (self._split, self._split_normals)
                drawn = np.take(vertices, cut.drawn, axis=0)
                drawn_normals = normals(drawn)
                self._wrinkle(drawn_normals, vertices, cut)
                self._draw.upload_split(drawn, drawn_normals, slot=split)
            else:
                area = self._normals.weighting == "area"
                skin_normals = self._normals.area_sums(vertices) if area else self._normals(vertices)
                self._wrinkle(skin_normals, vertices, None)
                self._draw.upload_skin(vertices, skin_normals)
            self._draw.set_mouth_light(light)
            image = self._draw.draw(split=split or False)
            self._last_slot = split
            self.frames_rendered += 1
            return image
        self._upload(vertices)
        color = self._gl.render(self.face_scene.scene, self._flags)
        if self._into_osmesa_buffer:
            self._GL.glFinish()
            image = np.asarray(self._context._buffer)[::-1, :, :3].copy()
        else:
            image = color[::-1, :, :3].copy()
        self.frames_rendered += 1
        return image

    def gl_object_counts(self, max_name: int = 512) -> dict[str, int]:
        """Live GL programs, buffers, vertex arrays (names 1..max_name) and cached pyrender programs."""
        self._check_thread()
        self._context.make_current()
        GL = self._GL
        names = range(1, max_name + 1)
        return {
            "programs": sum(bool(GL.glIsProgram(n)) for n in names),
            "buffers": sum(bool(GL.glIsBuffer(n)) for n in names),
            "vertex_arrays": sum(bool(GL.glIsVertexArray(n)) for n in names),
            "cached_programs": len(self._draw.programs if self._draw is not None
                                   else self._gl._program_cache._program_cache),
        }

    def close(self) -> None:
        """Free the GL objects and the context (on the owning thread); safe to call twice."""
        if self._closed:
            return
        self._check_thread()
        self._closed = True
        self._context.make_current()
        if self._draw is not None:
            self._draw.delete()
        else:
            self._gl.delete()
        self._context.delete_context()

    def __enter__(self) -> "Renderer":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class RenderThread:
    """A Renderer on its own thread: `submit(vertices)` (non-blocking, latest wins), `latest()`.

    `on_frame(frame_index, image)`, if given, is called on the render thread after each frame;
    frame_index is the number of the submission that was rendered (0, 1, ...; skipped ones are
    dropped). Errors on the render thread are raised again by submit/latest/wait/close. It is the
    frame driver's render worker (fas_control.outputs.render_worker) with frame numbers.
    """

    def __init__(self, face, width: int = 512, height: int = 512, platform: str | None = None,
                 on_frame=None, start_timeout: float = 60.0, **renderer_options):
        from fas_control.outputs.render_worker import RenderWorker

        self._on_frame = on_frame
        self._condition = threading.Condition()
        self._latest: tuple[int, np.ndarray] | None = None
        self._submitted = 0
        self._worker = RenderWorker(face, width, height, self._done, platform=platform,
                                    start_timeout=start_timeout, **renderer_options)
        self.gl_renderer: str | None = self._worker.gl_renderer

    def _done(self, index: int, image: np.ndarray) -> None:
        with self._condition:
            self._latest = (index, image)
            self._condition.notify_all()
        if self._on_frame is not None:
            self._on_frame(index, image)

    def _raise_error(self) -> None:
        if self._worker.error is not None:
            self._worker._raise_error()

    def submit(self, vertices) -> int:
        """Queue `vertices` (N, 3) for rendering, replacing any not yet started; returns its index."""
        vertices = np.array(vertices, dtype=np.float64)  # a private copy: the caller may reuse its array
        with self._condition:
            index = self._submitted
            self._submitted += 1
        self._worker.submit(index, vertices)
        return index

    def latest(self) -> tuple[int, np.ndarray] | None:
        """(frame_index, image) of the newest finished frame, or None before the first."""
        self._raise_error()
        with self._condition:
            return self._latest

    def wait(self, index: int, timeout: float | None = None) -> tuple[int, np.ndarray] | None:
        """Block until a frame with frame_index >= index is done; None on timeout."""
        end = None if timeout is None else time.monotonic() + timeout
        with self._condition:
            while not (self._latest is not None and self._latest[0] >= index):
                if self._worker.error is not None or (self._worker.idle and self._submitted <= index):
                    break
                left = 0.05 if end is None else min(0.05, end - time.monotonic())
                if left <= 0:
                    break
                self._condition.wait(left)
            latest = self._latest
        self._raise_error()
        return latest if latest is not None and latest[0] >= index else None

    def close(self, timeout: float = 10.0) -> None:
        """Stop the thread (dropping a frame not yet started) and free the GL context."""
        self._worker.close(drain=False, timeout=timeout)

    def __enter__(self) -> "RenderThread":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def save_png(image: np.ndarray, path) -> Path:
    """Write an RGB uint8 image as PNG, creating the folder."""
    from PIL import Image

    path = Path(path)
    make_parent(path)
    Image.fromarray(np.asarray(image, dtype=np.uint8)).save(path)
    return path


STILL_SAMPLES = 4  # MSAA of single pictures (deform --render, expression --render, au sheet)


def render_png(face, vertices, path, width: int = 512, height: int = 512, platform: str | None = None,
               **options) -> Path:
    """Render `vertices` (None = rest pose) of `face` once and save it as a PNG at `path`;
    `options` are Renderer's keywords (view, zoom, ...). A still is multisampled (STILL_SAMPLES),
    so outlines (ears, lids, hair) are smooth: it costs ~30 ms once, not every frame."""
    options.setdefault("samples", STILL_SAMPLES)
    with Renderer(face, width, height, platform=platform, **options) as renderer:
        image = renderer.render(vertices)
    return save_png(image, path)
