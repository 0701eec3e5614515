"""The one thread that owns the GL context: renders submitted vertices and hands each image on.

Latest wins (live: a frame not started when a newer one comes is superseded) or, with
`submit(..., block=True)`, every frame in order (offline: the caller computes the next frame while
this one renders). Errors on the render thread are raised again by `submit` and `close`."""
from __future__ import annotations

import os
import threading

import numpy as np

from fas_control.errors import FasError


class RenderWorker:
    """`on_frame(tag, image)` runs on the render thread after each render; `merge(old_tag, new_tag)`
    folds a superseded frame's tag into the one replacing it."""

    def __init__(self, face, width: int, height: int, on_frame, platform: str | None = None, merge=None,
                 on_superseded=None, start_timeout: float = 60.0, nice: int = 0, show_priority: bool = False,
                 **renderer_options):
        self._face, self._size, self._platform, self._options = face, (int(width), int(height)), platform, renderer_options
        self._on_frame, self._merge, self._on_superseded = on_frame, merge, on_superseded
        self._nice = nice  # added to the show's priority (live/priority.py): > 0 gives way to the actuators
        self._show_priority = show_priority  # live: the render thread runs at the show's priority
        self._cond = threading.Condition()
        self._job: tuple | None = None  # (tag, vertices or None)
        self._rendering = False
        self._closing = False
        self._ready = False
        self.error: BaseException | None = None
        self.superseded = 0
        self.on_idle = None  # called on the render thread when it has finished and nothing is queued
        self.gl_renderer: str | None = None
        self._thread = threading.Thread(target=self._run, name="fas-render", daemon=True)
        self._thread.start()
        with self._cond:
            if not self._cond.wait_for(lambda: self._ready or self.error is not None, start_timeout):
                raise FasError(f"render thread: the GL context did not start within {start_timeout:.0f} s")
        self._raise_error()

    def _raise_error(self) -> None:
        if self.error is not None:
            error, self.error = self.error, None
            self._closing = True
            raise error

    def submit(self, tag, vertices: np.ndarray | None, block: bool = False) -> bool:
        """Hand over a frame (vertices None: the face is unchanged, show the last picture again).
        Returns False when it was dropped because the pending frame already shows the same face."""
        with self._cond:
            if block:
                self._cond.wait_for(lambda: self._job is None or self.error is not None or self._closing)
            self._raise_error()
            if self._closing:
                raise RuntimeError("the render thread is closed")
            if self._job is not None:
                if vertices is None:
                    return False
                if self._job[1] is not None:
                    self.superseded += 1
                    if self._on_superseded is not None:
                        self._on_superseded()
                if self._merge is not None:
                    tag = self._merge(self._job[0], tag)
            self._job = (tag, vertices)
            self._cond.notify_all()
        return True

    def _run(self):
        from fas_control.render.renderer import Renderer

        from fas_control.live.priority import SHOW_NICE, enabled, set_thread_nice

        if self._show_priority and enabled():  # before the context: Mesa's raster threads inherit it
            set_thread_nice(SHOW_NICE + self._nice)
        elif self._nice > 0:
            set_thread_nice(os.getpriority(os.PRIO_PROCESS, threading.get_native_id()) + self._nice)
        try:
            renderer = Renderer(self._face, *self._size, platform=self._platform, **self._options)
        except BaseException as exc:  # raised again in the constructor's thread
            with self._cond:
                self.error = exc
                self._cond.notify_all()
            return
        self.gl_renderer = getattr(renderer, "gl_renderer", None)
        with self._cond:
            self._ready = True
            self._cond.notify_all()
        image = None
        try:
            while True:
                with self._cond:
                    self._cond.wait_for(lambda: self._job is not None or self._closing)
                    if self._job is None:
                        return
                    tag, vertices = self._job
                    self._job = None
                    self._rendering = True
                    self._cond.notify_all()
                if vertices is not None or image is None:
                    image = renderer.render(self._face.vertices if vertices is None else vertices)
                self._on_frame(tag, image)
                with self._cond:
                    self._rendering = False
                    self._cond.notify_all()
                    idle = self._job is None
                if idle and self.on_idle is not None:
                    self.on_idle()
        except BaseException as exc:
            with self._cond:
                self.error = exc
                self._rendering = False
                self._cond.notify_all()
        finally:
            renderer.close()

    @property
    def idle(self) -> bool:
        """Nothing queued and nothing being rendered."""
        with self._cond:
            return self._job is None and not self._rendering

    def wait_idle(self, timeout: float | None = None) -> bool:
        with self._cond:
            return self._cond.wait_for(lambda: (self._job is None and not self._rendering) or self.error is not None,
                                       timeout)

    def close(self, drain: bool = True, timeout: float = 30.0) -> None:
        """Stop the thread (after the pending frame when drain) and free the GL context."""
        if drain and self._thread.is_alive():
            self.wait_idle(timeout)
        with self._cond:
            self._closing = True
            if not drain:
                self._job = None
            self._cond.notify_all()
        if self._thread is not threading.current_thread():
            self._thread.join(timeout)
        with self._cond:
            self._raise_error()
