"""The actuator bank: a servo sink that turns the face into controller commands under hard limits.

It starts disarmed (every actuator eases to its default at limited speed); `arm` makes it follow its
sources; `disarm` and `estop` send everything to its default at limited speed. Each evaluation
(`actuate(frame, op)`) steps the limiter and sends one command per channel, so a logged sequence of
evaluations replays to the same command stream. A controller that fails is reopened once a second."""
from __future__ import annotations

import importlib
import logging
import time

import numpy as np

from fas_control.errors import FasError

from .actuator_config import DMX_SCHEMES, ActuatorFile, load_actuators, output_scheme
from .base import ACTIVATIONS, VERTICES, ControllerMissing, Output
from .limiter import Limits, source_to_output, step

log = logging.getLogger("fas_control.actuators")
RETRY_S = 1.0
ERROR_POLL_S = 1.0  # a controller that reports errors (Get Errors) is asked this often
OPS = ("step", "arm", "disarm", "estop")


def open_transport(spec: str, actuators):
    """An open controller connection for an output spec (`maestro:PATH`, `dmx:PATH`, `sacn:...`, ...)."""
    from . import ACTUATOR_SCHEMES

    scheme, _, rest = spec.partition(":")
    module = importlib.import_module(f"{__package__}.{ACTUATOR_SCHEMES[scheme.lower()]}")
    return module.Transport(rest, actuators)


class Controller:
    """One output's connection with its actuators; a failure closes it and it is reopened every RETRY_S."""

    def __init__(self, alias: str, spec: str, actuators, indices, opener=open_transport):
        self.alias, self.spec, self.actuators, self.indices = alias, spec, list(actuators), np.asarray(indices)
        self.channels = np.array([a.channel for a in self.actuators])
        self._opener = opener
        self.transport = None
        self.state, self.detail, self.failures = "closed", "", 0
        self.error_bits = 0  # the controller's last Get Errors reply (Maestro)
        self._next_try = self._next_poll = 0.0

    def ensure_open(self, strict: bool = False, retry_missing: bool = False) -> bool:
        """Connect if due (a retry once every RETRY_S). strict: a failure raises FasError, except,
        with retry_missing, a controller that is not there yet (ControllerMissing): it is retried."""
        if self.transport is not None:
            return True
        now = time.monotonic()
        if now < self._next_try and not strict:
            return False
        self._next_try = now + RETRY_S
        try:
            self.transport = self._opener(self.spec, self.actuators)
            self.state, self.detail = "connected", ""
            self._next_poll = now + ERROR_POLL_S
            return True
        except Exception as exc:
            if strict and not (retry_missing and isinstance(exc, ControllerMissing)):
                raise FasError(f"actuator output {self.alias} ({self.spec}): {exc}") from exc
            self._lost(exc)
            return False

    def send(self, values: np.ndarray) -> None:
        if not self.ensure_open():
            return
        try:
            self.transport.send(self.channels, values[self.indices])
            if hasattr(self.transport, "poll_errors") and time.monotonic() >= self._next_poll:
                self._next_poll = time.monotonic() + ERROR_POLL_S
                self._errors(self.transport.poll_errors())
        except Exception as exc:  # unplugged: the show goes on, the controller is retried
            self._lost(exc)

    def _errors(self, bits: int | None) -> None:
        """The controller's own error report (Get Errors): named once per new set of bits, kept in detail."""
        if bits is None or bits == self.error_bits:
            return
        self.error_bits = bits
        if bits:
            names = getattr(self.transport, "error_names", lambda b: [f"0x{b:04x}"])(bits)
            self.detail = f"controller reports: {', '.join(names)}"
            log.warning("actuator output %s (%s): the controller reports %s", self.alias, self.spec, ", ".join(names))
        elif self.detail.startswith("controller reports"):
            self.detail = ""

    def _lost(self, exc) -> None:
        state = "retrying" if self.state in ("closed", "retrying") else "lost"  # never connected: retrying
        if self.state != state:
            log.warning("actuator output %s (%s) %s: %s; retrying every %.0f s", self.alias, self.spec,
                        "not connected" if state == "retrying" else "lost", exc, RETRY_S)
        self.state, self.detail = state, str(exc)
        self.error_bits = 0
        self.failures += 1
        if self.transport is not None:
            try:
                self.transport.close()
            except Exception:
                pass
            self.transport = None

    def close(self) -> None:
        if self.transport is not None:
            self.transport.close()
            self.transport = None
        self.state = "closed"


class ActuatorBank(Output):
    """All actuators of one file. `quantum` of each: 0.25 µs for servos (the Maestro's unit), 1 for DMX."""

    def __init__(self, config: ActuatorFile, face=None, opener=open_transport):
        self.config = config
        acts = config.actuators
        self.names = [a.name for a in acts]
        self.limits = Limits(*(np.array([getattr(a, k) for a in acts], dtype=float)
                               for k in ("lo", "hi", "default", "max_speed", "max_accel")))
        self.in_min = np.array([a.in_min for a in acts])
        self.in_max = np.array([a.in_max for a in acts])
        self.invert = np.array([a.invert for a in acts])
        from fas_control.mapping.curves import make_curve

        curves = [make_curve(a.curve, a.gamma) for a in acts]
        self.curves = None if all(a.curve == "linear" for a in acts) else curves
        dmx = np.array([output_scheme(config.outputs[a.output]) in DMX_SCHEMES for a in acts])
        self.quantum = np.where(dmx, 1.0, 0.25)
        self.rate_hz = config.rate_hz
        self.landmarks = [(i, a.source) for i, a in enumerate(acts) if a.source.kind == "landmark"]
        resolved = any(a.source.kind in ("muscle", "jaw") for a in acts)  # AUs, emotions, controls: the state
        self.needs = frozenset({ACTIVATIONS, VERTICES} if self.landmarks else {ACTIVATIONS} if resolved else ())
        self._landmark_index = {}
        self._rest = None
        if self.landmarks:
            if face is None:
                raise FasError(f"{config.path}: landmark sources need the face")
            missing = sorted({s.name for _, s in self.landmarks} - set(face.landmarks))
            if missing:
                raise FasError(f"{config.path}: this face has no landmark {', '.join(missing)}")
            self._landmark_index = {name: int(face.landmarks[name]) for name in {s.name for _, s in self.landmarks}}
            self._rest = np.asarray(face.vertices, dtype=float)
        self.position = self.limits.default.copy()
        self.velocity = np.zeros(len(acts))
        self.armed = False
        self.estopped = False
        self.last_t: int | None = None
        self.steps = 0
        self.controllers = []
        for alias, spec in config.outputs.items():
            idx = [i for i, a in enumerate(acts) if a.output == alias]
            if idx:
                self.controllers.append(Controller(alias, spec, [acts[i] for i in idx], idx, opener))

    @classmethod
    def from_file(cls, path, pipeline=None, **options) -> "ActuatorBank":
        from .actuator_config import face_names

        known = face_names(pipeline) if pipeline is not None else None
        return cls(load_actuators(path, known), face=getattr(pipeline, "face", None), **options)

    def open(self, retry_missing: bool = False) -> "ActuatorBank":
        """Connect every controller now. A bad spec is one clear error; so is a controller that is not
        there, unless retry_missing (live, replay, demo): then it is retried once a second, like an
        input device, and the show starts without it."""
        for c in self.controllers:
            c.ensure_open(strict=True, retry_missing=retry_missing)
        return self

    # --- the pure part: sources -> targets ---------------------------------------------------
    def targets(self, frame) -> np.ndarray:
        """Where each actuator should be for this frame (output units), before the motion limits."""
        values = np.empty(len(self.names))
        state = frame.state
        acts = self.config.actuators
        for i, a in enumerate(acts):
            src = a.source
            if src.kind == "au":
                v = state.aus.get(src.name, 0.0) if state is not None else 0.0
            elif src.kind == "muscle":
                v = (frame.activations or {}).get(src.name, 0.0)
            elif src.kind == "jaw":
                v = frame.jaw
            elif src.kind == "control":
                device, _, control = src.name.partition(".")
                value = frame.inputs(device, control) if frame.inputs is not None else None
                v = 0.0 if value is None else value
            elif src.kind == "emotion":
                v = state.emotions.get(src.name, 0.0) if state is not None else 0.0
            else:
                idx = self._landmark_index[src.name]
                v = frame.vertices[idx, src.axis] - self._rest[idx, src.axis]
            values[i] = v
        finite = np.isfinite(values)
        out = source_to_output(np.where(finite, values, 0.0), self.in_min, self.in_max, self.limits.lo,
                               self.limits.hi, self.invert, self.curves)
        return np.where(finite, out, np.nan)  # a bad value holds the actuator where it is

    # --- the servo sink ----------------------------------------------------------------------
    def actuate(self, frame, op: str = "step") -> np.ndarray:
        """One evaluation at frame.t_ns: apply op, step the limiter, send; returns the commands (quanta)."""
        if op == "arm":
            self.armed, self.estopped = True, False
        elif op == "estop":
            if self.armed:
                log.warning("e-stop: every actuator goes to its default and the bank is disarmed")
            self.armed, self.estopped = False, True
        elif op == "disarm":
            self.armed = False
        return self.move_to(frame.t_ns, self.targets(frame) if self.armed else self.limits.default)

    def move_to(self, t_ns: int, target: np.ndarray) -> np.ndarray:
        """Step toward explicit targets (output units) under the limits and send; returns the commands."""
        dt = 0.0 if self.last_t is None else (t_ns - self.last_t) / 1e9
        self.last_t = t_ns if self.last_t is None else max(self.last_t, t_ns)
        self.position, self.velocity = step(self.position, self.velocity, np.asarray(target, dtype=float), dt,
                                            self.limits)
        commands = self.commands()
        for c in self.controllers:
            c.send(commands)
        self.steps += 1
        return commands

    def commands(self) -> np.ndarray:
        """The current positions in whole quanta (what goes on the wire), inside the limits."""
        q = np.rint(self.position / self.quantum)
        lo, hi = np.ceil(self.limits.lo / self.quantum), np.floor(self.limits.hi / self.quantum)
        return np.clip(q, lo, hi).astype(np.int64)

    @property
    def at_rest(self) -> bool:
        """Disarmed and every actuator stopped on its default."""
        return not self.armed and bool(np.all(self.position == self.limits.default) and not self.velocity.any())

    def status(self) -> dict:
        return {"armed": self.armed, "estopped": self.estopped,
                "positions": dict(zip(self.names, map(float, self.position))),
                "controllers": {c.alias: {"state": c.state, "detail": c.detail} for c in self.controllers}}

    def close(self) -> None:
        for c in self.controllers:
            try:
                c.close()
            except Exception as exc:
                log.warning("closing %s: %s", c.alias, exc)


def add_actuator_arguments(p, arm_tracks: bool = False) -> None:
    """`--actuators FILE`, `--actuator-output ALIAS=SPEC` and `--arm` (live, replay, demo). With
    arm_tracks (live), `--arm TARGETS` arms take channels instead (docs/takes.md); `--arm` alone the actuators."""
    p.add_argument("--actuators", metavar="FILE", help="drive the actuators in this file (configs/actuators/*.toml)")
    p.add_argument("--actuator-output", action="append", metavar="ALIAS=SPEC",
                   help="use this controller for an output of the actuator file (repeatable)")
    if arm_tracks:
        p.add_argument("--arm", nargs="?", const=True, default=False, metavar="TARGETS",
                       help="alone: arm the actuators at the start; with TARGETS (AU12,jaw) and --play: the "
                       "channels the devices record over the played take")
        return
    p.add_argument("--arm", action="store_true", help="arm the actuators at the start (else an action:arm "
                   "binding arms them; until then they hold their defaults)")


def open_bank(path, pipeline, overrides=()) -> ActuatorBank:
    """Load, check and connect an actuator file's bank; `overrides` are ALIAS=SPEC strings."""
    from .actuator_config import face_names

    bank_file = load_actuators(path, face_names(pipeline))
    for item in overrides or ():
        alias, sep, spec = item.partition("=")
        if not sep or alias not in bank_file.outputs:
            raise FasError(f"--actuator-output {item!r}: expected ALIAS=SPEC with ALIAS one of "
                           f"{', '.join(bank_file.outputs)}")
        bank_file.outputs[alias] = spec
    return ActuatorBank(bank_file, face=pipeline.face).open(retry_missing=True)
