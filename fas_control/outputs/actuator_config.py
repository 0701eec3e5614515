"""Actuator files (configs/actuators/*.toml, docs/actuators.md): named actuators bound to controller
channels, each with a source on the face and hard limits. Problems are `file:line: field: message`."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from fas_control.configfile import parse_toml
from fas_control.errors import ConfigError, ConfigErrors

# output scheme -> (unit name, lowest, highest) of what its channels take
SERVO_SCHEMES = ("maestro", "pca9685")
DMX_SCHEMES = ("dmx", "sacn", "artnet")
SOURCE_KINDS = ("au", "muscle", "jaw", "emotion", "landmark", "control")
AXES = {"x": 0, "y": 1, "z": 2}
TOP_KEYS = {"name", "rate_hz", "lost_device_s", "outputs", "actuator"}
ACTUATOR_KEYS = {"name", "output", "channel", "source", "in_min", "in_max", "invert", "curve", "gamma",
                 "min_us", "max_us", "default_us", "min", "max", "default", "max_speed", "max_accel"}
SERVO_US = (400, 2600)  # hard range of a hobby servo pulse, whatever the file says


@dataclass(frozen=True)
class Source:
    """What moves an actuator: an AU's intensity, a muscle's activation, the jaw, an emotion's intensity,
    or the displacement of a face landmark along an axis (mesh units, on the deformed mesh); or, for
    what the face model has no part for (eyes), an input control's value (`control:DEVICE.CONTROL`)."""

    kind: str
    name: str = ""
    axis: int = 1

    def __str__(self) -> str:
        if self.kind == "jaw":
            return "jaw"
        if self.kind == "landmark":
            return f"landmark:{self.name}.{'xyz'[self.axis]}"
        return f"{'AU' if self.kind == 'au' else self.kind + ':'}{self.name}"


@dataclass(frozen=True)
class Actuator:
    """One actuator: output alias + channel, source, input range, curve, hard limits (output units:
    µs for servos, 0-255 / 0-65535 for DMX), the default it rests at, and speed (units/s) and acceleration
    (units/s²) limits."""

    name: str
    output: str
    channel: int
    source: Source
    lo: float
    hi: float
    default: float
    max_speed: float
    max_accel: float
    in_min: float = 0.0
    in_max: float = 1.0
    invert: bool = False
    curve: object = "linear"
    gamma: float | None = None
    line: int = 0


@dataclass
class ActuatorFile:
    """A parsed actuator file: outputs (alias -> spec), actuators, servo frame rate, lost-device timeout."""

    path: Path
    name: str
    outputs: dict[str, str]
    actuators: list[Actuator]
    rate_hz: float = 50.0
    lost_device_s: float | None = 2.0
    lines: dict = field(default_factory=dict)


def parse_source(text) -> Source:
    """"AU12", "muscle:NAME", "jaw", "emotion:NAME" or "landmark:NAME.AXIS" -> Source (ValueError if not)."""
    if not isinstance(text, str) or not text:
        raise ValueError("must be AU<n>, muscle:NAME, jaw, emotion:NAME or landmark:NAME.x|y|z")
    if text == "jaw":
        return Source("jaw")
    if text[:2].upper() == "AU" and ":" not in text:
        return Source("au", text[2:])
    kind, sep, rest = text.partition(":")
    if not sep or kind not in SOURCE_KINDS or not rest:
        raise ValueError(f"{text!r}: must be AU<n>, muscle:NAME, jaw, emotion:NAME, landmark:NAME.x|y|z "
                         "or control:DEVICE.CONTROL")
    if kind == "control" and "." not in rest:
        raise ValueError(f"{text!r}: a control source is control:DEVICE.CONTROL, e.g. control:pots.pot5")
    if kind == "landmark":
        name, dot, axis = rest.rpartition(".")
        if not dot or axis not in AXES or not name:
            raise ValueError(f"{text!r}: a landmark source names an axis, e.g. landmark:mouth_corner_left.y")
        return Source("landmark", name, AXES[axis])
    return Source(kind, rest)


def output_scheme(spec: str) -> str:
    return spec.partition(":")[0].lower()


def load_actuators(path, known=None) -> ActuatorFile:
    """Read and check an actuator file; `known` (kind -> set of names) checks sources against the face.
    Raises ConfigErrors listing every problem."""
    from fas_control.mapping.config import key_lines

    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigErrors([ConfigError(path, None, None, f"cannot read: {exc.strerror or exc}")]) from None
    except UnicodeDecodeError as exc:
        raise ConfigErrors([ConfigError(path, None, None, f"not UTF-8 text: {exc}")]) from None
    try:
        data = parse_toml(text, path)
    except ConfigError as exc:
        raise ConfigErrors([exc]) from None
    lines = key_lines(text)
    problems: list[ConfigError] = []

    def bad(key, fld, message):
        line = lines.get(key) or (lines.get(key[:2]) if len(key) > 2 else None)
        problems.append(ConfigError(path, line, fld, message))

    def number(value, key, fld, lo=-math.inf, hi=math.inf, integer=False):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or (integer and not isinstance(value, int)):
            bad(key, fld, f"must be {'a whole number' if integer else 'a number'}")
            return None
        if not math.isfinite(value) or not lo <= value <= hi:
            bad(key, fld, f"{value} is outside {lo:g}..{hi:g}")
            return None
        return value

    for key in sorted(set(data) - TOP_KEYS):
        bad((key,), key, f"unknown key (expected one of {', '.join(sorted(TOP_KEYS))})")
    name = data.get("name", path.stem)
    rate = number(data.get("rate_hz", 50.0), ("rate_hz",), "rate_hz", 1.0, 500.0) or 50.0
    lost = data.get("lost_device_s", 2.0)
    lost = None if lost is False else number(lost, ("lost_device_s",), "lost_device_s", 0.0, 3600.0)
    outputs = data.get("outputs", {})
    if not isinstance(outputs, dict) or not outputs:
        bad(("outputs",), "outputs", "needs a table of ALIAS = \"SCHEME:...\" controller specs")
        outputs = {}
    from . import ACTUATOR_SCHEMES

    for alias, spec in outputs.items():
        if not isinstance(spec, str) or output_scheme(spec) not in ACTUATOR_SCHEMES:
            bad(("outputs", alias), f"outputs.{alias}",
                f"{spec!r}: must be one of {', '.join(s + ':...' for s in ACTUATOR_SCHEMES)}")
    items = data.get("actuator", [])
    if not isinstance(items, list) or not items:
        bad(("actuator",), "actuator", "needs at least one [[actuator]] table")
        items = []
    actuators, seen, used = [], set(), set()
    for i, item in enumerate(items):
        at = lambda k: ("actuator", i, k)  # noqa: E731
        label = f"actuator[{i}]"
        if not isinstance(item, dict):
            bad(("actuator", i), label, "must be a table")
            continue
        for key in sorted(set(item) - ACTUATOR_KEYS):
            bad(at(key), f"{label}.{key}", "unknown key")
        aname = item.get("name")
        if not isinstance(aname, str) or not aname:
            bad(at("name"), f"{label}.name", "needs a name")
            aname = label
        elif aname in seen:
            bad(at("name"), "name", f"{aname!r} is used twice")
        seen.add(aname)
        f = lambda k: f"{aname}.{k}"  # noqa: E731
        alias = item.get("output")
        if alias not in outputs:
            bad(at("output"), f("output"), f"{alias!r} is not in [outputs] ({', '.join(outputs) or 'none'})")
            continue
        scheme = output_scheme(outputs[alias])
        servo = scheme in SERVO_SCHEMES
        top = {"maestro": 23, "pca9685": 15}.get(scheme, 511)
        channel = number(item.get("channel"), at("channel"), f("channel"), 0, top, integer=True)
        if channel is not None and (alias, channel) in used:
            bad(at("channel"), f("channel"), f"channel {channel} of {alias} is already driven")
        used.add((alias, channel))
        try:
            source = parse_source(item.get("source"))
        except ValueError as exc:
            bad(at("source"), f("source"), str(exc))
            source = None
        if source is not None and known is not None:
            names = known.get(source.kind)
            name = source.name.lstrip("LR") if source.kind == "au" else source.name
            if names is not None and source.kind != "jaw" and name not in names:
                bad(at("source"), f("source"), f"{source} is not known to this face")
        if servo:
            keys, span = ("min_us", "max_us", "default_us"), SERVO_US
            for k in ("min", "max", "default"):
                if k in item:
                    bad(at(k), f(k), f"a servo output ({scheme}) takes {k}_us")
        else:
            keys, span = ("min", "max", "default"), (0, 255 if scheme != "osc" else 1)
            for k in ("min_us", "max_us", "default_us"):
                if k in item:
                    bad(at(k), f(k), f"a DMX output ({scheme}) takes {k[:-3]} (0-255, or 0-65535 for 16-bit)")
            if any(isinstance(item.get(k), int) and item.get(k) > 255 for k in keys):
                span = (0, 65535)
        lo, hi, default = (number(item.get(k), at(k), f(k), *span, integer=True) if k in item else None for k in keys)
        for k, v in zip(keys, (lo, hi, default)):
            if k not in item:
                bad(("actuator", i), f(k), "is required (a hard limit)")
        if None not in (lo, hi) and lo >= hi:
            bad(at(keys[1]), f(keys[1]), f"must be above {keys[0]} ({lo})")
        elif None not in (lo, hi, default) and not lo <= default <= hi:
            bad(at(keys[2]), f(keys[2]), f"{default} is outside {keys[0]}..{keys[1]} ({lo}..{hi})")
        full = (hi - lo) if None not in (lo, hi) and hi > lo else 1.0
        speed = number(item.get("max_speed", full), at("max_speed"), f("max_speed"), 1e-6, 1e7)
        accel = number(item.get("max_accel", 10 * full), at("max_accel"), f("max_accel"), 1e-6, 1e9)
        in_min = number(item.get("in_min", 0.0), at("in_min"), f("in_min"), -1e6, 1e6)
        in_max = number(item.get("in_max", 1.0), at("in_max"), f("in_max"), -1e6, 1e6)
        if None not in (in_min, in_max) and in_min == in_max:
            bad(at("in_max"), f("in_max"), "must differ from in_min")
        invert = item.get("invert", False)
        if not isinstance(invert, bool):
            bad(at("invert"), f("invert"), "must be true or false")
        curve = item.get("curve", "linear")
        gamma = item.get("gamma")
        try:
            from fas_control.mapping.curves import make_curve

            make_curve(curve, gamma)
        except (ValueError, TypeError, IndexError) as exc:
            bad(at("curve"), f("curve"), f"{exc} (linear, gamma, s-curve or [[x, y], ...])")
        if None in (channel, source, lo, hi, default, speed, accel, in_min, in_max) or problems:
            continue
        actuators.append(Actuator(aname, alias, channel, source, float(lo), float(hi), float(default), float(speed),
                                  float(accel), float(in_min), float(in_max), invert, curve, gamma,
                                  lines.get(("actuator", i), 0)))
    if problems:
        raise ConfigErrors(problems)
    return ActuatorFile(path, str(name), dict(outputs), actuators, float(rate), lost, lines)


def face_names(pipeline) -> dict:
    """kind -> names a face knows, for checking sources."""
    aus = set(pipeline.resolver.library.aus) if getattr(pipeline, "resolver", None) is not None else None
    return {"au": {str(a) for a in aus} if aus is not None else None,
            "muscle": set(pipeline.deformer.muscle_names),
            "emotion": set(pipeline.emotions) if pipeline.emotions else None,
            "landmark": set(pipeline.face.landmarks)}
