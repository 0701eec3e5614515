"""The one frame driver that live and replay share: it samples what the sinks need from the pipeline
(activations, vertices) and hands frames to them; GL starts only when some sink wants an image.

Sinks run on two schedules: frame sinks (`write_frame`) once per frame, on the caller's thread, and
image sinks (`write(k, t_ns, image)`) on the render thread; servo sinks (`actuate(frame, op)`, the
actuators) whenever the caller asks, independent of rendering (at input events and on their own rate)."""
from __future__ import annotations

import dataclasses
import logging

import numpy as np

from .base import ACTIVATIONS, IMAGE, VERTICES, Frame

log = logging.getLogger("fas_control.outputs")
RENDER_NICE = 15  # with actuators, the render thread runs this much below the show (nice 5): pixels give way to servo commands and to the kernel workers that carry them


def output_failed(out, exc: BaseException, errors: dict) -> None:
    """Report an output's first failure at once, naming its file; later ones only count."""
    name = str(getattr(out, "path", None) or type(out).__name__)
    if name not in errors:
        errors[name] = f"{name}: {getattr(exc, 'strerror', None) or exc}"
        log.error("%s: writing failed: %s; the take goes on without it", name, getattr(exc, "strerror", None) or exc)


def _needs(sink) -> frozenset:
    return frozenset(getattr(sink, "needs", {IMAGE}))


class FrameDriver:
    """`sample(pipeline)` -> Frame (what the sinks need), `push(frame, k, t_ns, arrivals)` -> the sinks.

    every_frame: offline, every frame is rendered in order and a failing sink raises; else live,
    latest wins (a frame the renderer had no time for is superseded) and a failing sink is logged."""

    def __init__(self, face, sinks=(), size=(512, 512), platform: str | None = None, stats=None,
                 every_frame: bool = False, want_vertices: bool = False, errors: dict | None = None,
                 renderer_options: dict | None = None, show_priority: bool = False):
        self.face, self.sinks, self.stats, self.every_frame = face, list(sinks), stats, every_frame
        self.errors = {} if errors is None else errors  # output name -> its first failure (reported once)
        self.image_sinks = [s for s in self.sinks if IMAGE in _needs(s)]
        self.frame_sinks = [s for s in self.sinks if IMAGE not in _needs(s) and not hasattr(s, "actuate")]
        self.servo_sinks = [s for s in self.sinks if hasattr(s, "actuate")]
        needs = frozenset().union(*(_needs(s) for s in self.sinks)) if self.sinks else frozenset()
        self.wants_image = bool(self.image_sinks)
        self.wants_vertices = want_vertices or bool(needs & {VERTICES, IMAGE})
        self.wants_activations = ACTIVATIONS in needs
        servo_needs = frozenset().union(*(_needs(s) for s in self.servo_sinks)) if self.servo_sinks else frozenset()
        self.servo_wants_vertices = VERTICES in servo_needs
        self.servo_wants_activations = bool(servo_needs & {ACTIVATIONS, VERTICES})
        self._last_vertices = None
        self._worker = None
        if self.wants_image:
            from .render_worker import RenderWorker

            self._worker = RenderWorker(face, size[0], size[1], self._rendered, platform=platform,
                                        merge=self._merge, nice=RENDER_NICE if self.servo_sinks else 0,
                                        show_priority=show_priority,
                                        on_superseded=stats.frame_superseded if stats is not None else None,
                                        **(renderer_options or {}))
        self.rendered = 0

    # --- sampling -----------------------------------------------------------------------------
    def sample(self, pipeline, k: int = 0, t_ns: int = 0, vertices: bool | None = None) -> Frame:
        """The pipeline's current face as a Frame holding only what was asked for."""
        frame = Frame(k, t_ns, pipeline.state)
        if vertices is None:
            vertices = self.wants_vertices
        if self.wants_activations:
            frame.activations, frame.jaw = pipeline.activations()
        if vertices:
            frame.vertices = pipeline.vertices()
        return frame

    # --- frames -------------------------------------------------------------------------------
    def push(self, frame: Frame, k: int | None = None, t_ns: int | None = None, arrivals=()) -> Frame:
        """Send a frame to the frame sinks now and to the renderer (unchanged faces are not rendered again)."""
        if k is not None and (k != frame.k or t_ns != frame.t_ns):
            frame = dataclasses.replace(frame, k=k, t_ns=t_ns)
        for sink in self.frame_sinks:
            self._guard(sink, sink.write_frame, frame)
        if self._worker is None:
            if self.stats is not None:  # no picture wanted: the frame is out once the sinks have it
                self.stats.frame_rendered(arrivals)
        else:
            same = self._last_vertices is not None and np.array_equal(frame.vertices, self._last_vertices)
            self._last_vertices = frame.vertices
            if self.every_frame:
                self._worker.submit((frame, list(arrivals)), frame.vertices, block=True)
            else:
                try:
                    self._worker.submit((frame, list(arrivals)), None if same else frame.vertices)
                except Exception as exc:  # the GL thread died: the show goes on without pictures
                    log.error("rendering stopped: %s", exc)
                    self._worker = None
        return frame

    def actuate(self, pipeline, t_ns: int, op: str = "step") -> None:
        """Evaluate the servo sinks (actuators) at t_ns, sampling only what they need."""
        if not self.servo_sinks:
            return
        frame = Frame(-1, t_ns, pipeline.state)
        engine = getattr(pipeline, "engine", None)
        frame.inputs = engine.last_value if engine is not None else None
        if self.servo_wants_activations:
            frame.activations, frame.jaw = pipeline.activations()
        if self.servo_wants_vertices:  # a landmark source: the deformed mesh
            frame.vertices = pipeline.deformer.deform(frame.activations, frame.jaw)
        for sink in self.servo_sinks:
            self._guard(sink, sink.actuate, frame, op)

    @staticmethod
    def _merge(old, new):
        (_, old_arrivals), (frame, arrivals) = old, new
        return frame, old_arrivals + arrivals

    def _rendered(self, tag, image) -> None:  # on the render thread
        frame, arrivals = tag
        self.rendered += 1
        if self.stats is not None:
            self.stats.frame_rendered(arrivals)
        for sink in self.image_sinks:
            self._guard(sink, sink.write, frame.k, frame.t_ns, image)

    def _guard(self, sink, method, *args) -> None:
        if self.every_frame:
            method(*args)
            return
        try:
            method(*args)
        except Exception as exc:  # an output failing never stops the face
            output_failed(sink, exc, self.errors)

    # --- state --------------------------------------------------------------------------------
    def on_idle(self, callback) -> None:
        """Call callback() (on the render thread) whenever the renderer finishes with nothing queued."""
        if self._worker is not None:
            self._worker.on_idle = callback

    @property
    def idle(self) -> bool:
        """The renderer has nothing queued and nothing in progress (True without one)."""
        return self._worker is None or self._worker.idle

    @property
    def superseded(self) -> int:
        return self._worker.superseded if self._worker is not None else 0

    @property
    def closed(self) -> bool:
        """A sink asked to end the take (a window was closed)."""
        return any(getattr(s, "closed", False) for s in self.sinks)

    def close(self) -> None:
        """Finish the pending frame, stop the renderer, close every sink (the first failure is raised)."""
        failure = None
        if self._worker is not None:
            try:
                self._worker.close()
            except BaseException as exc:
                failure = exc
        for sink in self.sinks:
            try:
                sink.close()
            except Exception as exc:
                failure = failure or exc
                if not self.every_frame:
                    output_failed(sink, exc, self.errors)
        if failure is not None and self.every_frame:
            raise failure
