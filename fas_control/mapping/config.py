"""Mapping files (`configs/mappings/*.toml`): format, validation and line-accurate errors.

Every problem in a file is collected and raised together as ConfigErrors, each one
`file:line: field: message`. The format is documented in docs/mapping.md.
"""
from __future__ import annotations

import difflib
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fas_control.devices.midi.ids import parse_midi_id
from fas_control.errors import ConfigError, ConfigErrors, FasError

from .curves import CURVE_NAMES
from .takeover import TAKEOVER_MODES
from ..configfile import key_lines, parse_toml, read_config_text

TARGET_RANGES = {"au": (0.0, 1.0), "muscle": (0.0, 2.0), "jaw": (0.0, 4.0), "emotion": (0.0, 1.0)}
ACTIONS = ("record_au", "select_slot", "record_selected", "reset", "snapshot", "recall",
           "record_start", "record_stop", "record_toggle", "layer",
           "estop", "arm", "disarm",  # these three: the actuators (docs/actuators.md)
           "arm_track", "disarm_track", "toggle_track")  # slot = a channel (docs/takes.md)
BUTTON_MODES = ("momentary", "toggle", "trigger")
COMBINE_RULES = ("sum", "max")
TOP_KEYS = ("name", "description", "face", "combine", "devices", "binding")
DEVICE_KEYS = ("spec", "profile")
BINDING_KEYS = ("control", "target", "in_layer", "input", "raw", "output", "curve", "gamma", "invert",
                "deadband", "hysteresis", "smoothing", "takeover", "tolerance", "step", "mode", "slot", "layer")
VALUE_KEYS = ("input", "raw", "output", "curve", "gamma", "deadband", "hysteresis", "smoothing", "takeover",
              "tolerance", "step")
SMOOTHING_KEYS = ("min_cutoff", "beta", "d_cutoff", "rate")


@dataclass(frozen=True)
class Target:
    """What a binding drives: kind au | muscle | jaw | emotion | action; name "12"/"L12", a muscle,
    an emotion or an action name."""

    kind: str
    name: str

    @property
    def range(self) -> tuple[float, float]:
        return TARGET_RANGES.get(self.kind, (0.0, 1.0))

    @property
    def is_action(self) -> bool:
        return self.kind == "action"

    def __str__(self) -> str:
        return {"au": f"AU{self.name}" if self.name[0].isdigit() else self.name, "jaw": "jaw"}.get(
            self.kind, f"{self.kind}:{self.name}")


@dataclass(frozen=True)
class Smoothing:
    """One Euro parameters (Casiez et al. 2012) and the hold rate in Hz between events."""

    min_cutoff: float = 1.0
    beta: float = 0.0
    d_cutoff: float = 1.0
    rate: float = 100.0


@dataclass(frozen=True)
class DeviceEntry:
    """A device alias: its spec and optional profile name."""

    spec: str
    profile: str | None = None

    @property
    def open_spec(self) -> str:
        """The spec with `profile=` added (when the mapping names a profile the spec does not)."""
        if not self.profile or "profile=" in self.spec:
            return self.spec
        return f"{self.spec}{'&' if '?' in self.spec else '?'}profile={self.profile}"


@dataclass(frozen=True)
class Binding:
    """One control on one target, with its input chain options (see docs/mapping.md)."""

    device: str
    control: str                      # the device layer's control id
    name: str                         # as written in the file: "alias.fader1"
    target: Target
    line: int = 0
    in_layer: str | None = None
    input: tuple[float, float] | None = None   # calibration on event.value
    raw: tuple[float, float] | None = None     # calibration on event.raw
    output: tuple[float, float] = (0.0, 1.0)
    curve: Any = "linear"                      # name or [[x, y], ...]
    gamma: float | None = None
    invert: bool = False
    deadband: tuple[float, float] = (0.0, 0.0)
    hysteresis: float = 0.0
    smoothing: Smoothing | None = None
    takeover: str = "jump"
    tolerance: float = 0.01                    # pickup tolerance, fraction of the output span
    step: float = 0.01                         # relative encoder: fraction of the output span per step
    mode: str | None = None                    # button mode
    kind: str | None = None                    # the profile's kind for the control (abs/button/rel)
    slot: int | str | None = None
    layer: str | None = None                   # for action:layer
    index: int = -1                            # position among the file's [[binding]] tables


@dataclass
class Mapping:
    """A loaded mapping file."""

    path: Path
    name: str
    devices: dict[str, DeviceEntry]
    bindings: list[Binding]
    combine: str = "sum"
    face: str | None = None


# ---------------------------------------------------------------------------------------------
class _Problems:
    """Collects ConfigErrors for one file."""

    def __init__(self, path: Path, lines):
        self.path, self.lines, self.errors = path, lines, []

    def line(self, *path) -> int:
        return self.lines.line(*path) or 0

    def add(self, where: tuple, field: str | None, message: str) -> None:
        self.errors.append(ConfigError(self.path, self.line(*where), field, message))

    def unknown_keys(self, where: tuple, table: dict, allowed, field_prefix: str) -> None:
        for key in table:
            if key not in allowed:
                hint = difflib.get_close_matches(key, allowed, 1)
                self.add(where + (key,), f"{field_prefix}{key}",
                         "unknown key" + (f" (did you mean {hint[0]!r}?)" if hint else
                                          f" (known: {', '.join(allowed)})"))


def parse_target(text: str) -> Target:
    """`AU12`, `L12`, `R12`, `muscle:NAME`, `jaw`, `emotion:NAME`, `action:NAME` -> Target (ValueError if not)."""
    if not isinstance(text, str):
        raise ValueError("must be a string such as \"AU12\", \"muscle:NAME\", \"jaw\", \"emotion:NAME\" or \"action:NAME\"")
    if m := re.fullmatch(r"AU(\d{1,2})", text, re.IGNORECASE):
        return Target("au", str(int(m.group(1))))
    if m := re.fullmatch(r"(?:AU)?([LR])(\d{1,2})", text, re.IGNORECASE):
        return Target("au", f"{m.group(1).upper()}{int(m.group(2))}")
    if text == "jaw":
        return Target("jaw", "jaw")
    kind, sep, name = text.partition(":")
    if sep and kind in ("muscle", "emotion", "action") and name:
        if kind == "action" and name not in ACTIONS:
            raise ValueError(f"unknown action {name!r} (one of {', '.join(ACTIONS)})")
        return Target(kind, name)
    raise ValueError(f"unknown target {text!r} (expected AU12, L12, R12, muscle:NAME, jaw, emotion:NAME or action:NAME)")


def au_number(target: Target) -> int:
    return int(target.name.lstrip("LR"))


def _profile_controls(profile: str) -> tuple[str, dict[str, tuple[str, str | None]]]:
    """(transport, friendly name -> (control id, kind)) from devices.profiles (raises on a bad profile)."""
    from fas_control.devices.profiles import load_profile  # written by the MIDI engineer
    loaded = load_profile(profile)
    return loaded.transport, {name: (spec.id, getattr(spec, "kind", None)) for name, spec in loaded.controls.items()}


FILE_SCHEMES = {"openface": "openface", "midifile": "midi", "take": "take"}  # what take headers write for imported files (take: channel takes)


def known_spec_schemes() -> list[str]:
    """The device schemes (registered by the device layer) and the imported-file schemes."""
    from fas_control.devices.base import known_schemes
    return sorted({*known_schemes(), *FILE_SCHEMES})


def _spec_transport(spec: str) -> str | None:
    """midi / hid / serial / openface for a spec (`sim:midi` and `midifile:` count as midi); None for an
    unknown scheme."""
    scheme, _, rest = spec.partition(":")
    scheme = scheme.lower()
    if scheme in FILE_SCHEMES:
        return FILE_SCHEMES[scheme]
    if scheme not in known_spec_schemes():
        return None
    return rest.partition("?")[0].lower() if scheme == "sim" else scheme


def _spec_profile(spec: str) -> str | None:
    """The `profile=` option of a device spec, if any."""
    from urllib.parse import parse_qsl
    return dict(parse_qsl(spec.partition("?")[2])).get("profile") or None


def _plain_name(name: str) -> bool:
    """A name that stays inside its folder: letters, digits, _ - . and spaces, no path, no `..`."""
    return bool(re.fullmatch(r"[\w][\w .-]*", name)) and ".." not in name


def _non_finite_option(spec: str) -> str | None:
    """`key=value` of the first spec option that reads as nan or inf (min=-inf, max=inf), else None."""
    from urllib.parse import parse_qsl
    for key, value in parse_qsl(spec.partition("?")[2]):
        try:
            number = float(value)
        except ValueError:
            continue
        if not math.isfinite(number):
            return f"{key}={value}"
    return None


def _pair(value, where, field, problems: _Problems, lo=None, hi=None) -> tuple[float, float] | None:
    if (not isinstance(value, list) or len(value) != 2
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)):
        problems.add(where, field, "must be [min, max] (two numbers)")
        return None
    a, b = float(value[0]), float(value[1])
    if a >= b:
        problems.add(where, field, f"ranges inverted: min {a:g} must be below max {b:g}"
                     + (" (use invert = true to reverse a control)" if field.endswith("input") or field.endswith("raw") else ""))
        return None
    if lo is not None and (a < lo or b > hi):
        problems.add(where, field, f"must lie within the target's range {lo:g}..{hi:g}")
        return None
    return a, b


def _number(value, where, field, problems: _Problems, lo: float, hi: float, default: float) -> float:
    if not isinstance(value, (int, float)) or isinstance(value, bool) or not lo <= value <= hi:
        problems.add(where, field, f"must be a number between {lo:g} and {hi:g}")
        return default
    return float(value)


def _choice(value, where, field, problems: _Problems, choices, default):
    if value not in choices:
        problems.add(where, field, f"unknown value {value!r} (one of {', '.join(choices)})")
        return default
    return value


def load_mapping(path, muscles: set[str] | None = None, aus: set[int] | None = None,
                 emotions: set[str] | None = None) -> Mapping:
    """Load and validate a mapping file; every problem is collected into one ConfigErrors.

    muscles / aus / emotions: the names the face offers (unchecked where None).
    """
    path = Path(path)
    try:
        text = read_config_text(path)
    except OSError as exc:
        raise ConfigError(path, 0, None, f"cannot read: {exc.strerror or exc}") from None
    return parse_mapping(text, path, muscles, aus, emotions)


def parse_mapping(text: str, path, muscles=None, aus=None, emotions=None) -> Mapping:
    """Validate a mapping given as text (see load_mapping)."""
    path = Path(path)
    try:
        data = parse_toml(text, path)
    except ConfigError as exc:
        raise ConfigErrors([exc]) from None
    problems = _Problems(path, key_lines(text))
    problems.unknown_keys((), data, TOP_KEYS, "")

    combine = _choice(data.get("combine", "sum"), ("combine",), "combine", problems, COMBINE_RULES, "sum")
    face = data.get("face")
    if face is not None and not isinstance(face, str):
        problems.add(("face",), "face", "must be a face name such as \"default\"")
        face = None
    elif face is not None and not _plain_name(face):
        problems.add(("face",), "face", f"{face!r} must be a face name such as \"default\" (no path)")
        face = None

    devices, profile_controls = _load_devices(data.get("devices", {}), problems)
    bindings = _load_bindings(data.get("binding", []), devices, profile_controls, problems, muscles, aus, emotions)

    used_layers = {b.in_layer for b in bindings if b.in_layer}
    for b in bindings:
        if b.target.name == "layer" and b.target.is_action and b.layer and b.layer not in used_layers:
            problems.add(("binding", b.index, "layer"), f"binding {b.name!r}: layer",
                         f"layer {b.layer!r} has no bindings (none says in_layer = {b.layer!r})")
    switched = {b.layer for b in bindings if b.target.name == "layer" and b.target.is_action and b.layer}
    for b in bindings:
        if b.in_layer and b.in_layer not in switched:
            problems.add(("binding", b.index, "in_layer"), f"binding {b.name!r}: in_layer",
                         f"no binding turns layer {b.in_layer!r} on (action:layer with layer = {b.in_layer!r})")
    if problems.errors:
        raise ConfigErrors(sorted(problems.errors, key=lambda e: e.line or 0))
    name = data.get("name") if isinstance(data.get("name"), str) else path.stem
    return Mapping(path, name, devices, bindings, combine, face)


def _load_devices(table, problems: _Problems):
    devices: dict[str, DeviceEntry] = {}
    profile_controls: dict[str, dict] = {}
    if not isinstance(table, dict):
        problems.add(("devices",), "devices", "must be a table of alias = { spec = \"...\" }")
        return devices, profile_controls
    for alias, entry in table.items():
        where = ("devices", alias)
        field = f"devices.{alias}"
        if "." in alias:
            problems.add(where, field, "an alias cannot contain '.'")
            continue
        if isinstance(entry, str):
            entry = {"spec": entry}
        if not isinstance(entry, dict):
            problems.add(where, field, "must be a spec string or { spec = \"...\", profile = \"...\" }")
            continue
        problems.unknown_keys(where, entry, DEVICE_KEYS, f"{field}.")
        spec, profile = entry.get("spec"), entry.get("profile")
        if not isinstance(spec, str) or ":" not in spec:
            problems.add(where, f"{field}.spec", "must be a device spec such as \"midi:nanoKONTROL2\"")
            continue
        transport = _spec_transport(spec)
        if transport is None:
            problems.add(where + ("spec",), f"{field}.spec",
                         f"unknown scheme {spec.partition(':')[0]!r} (one of {', '.join(known_spec_schemes())})")
            continue
        bad_number = _non_finite_option(spec)
        if bad_number is not None:
            problems.add(where + ("spec",), f"{field}.spec", f"{bad_number}: must be a finite number")
            continue
        if profile is None:
            profile = _spec_profile(spec)
        if profile is not None:
            if not isinstance(profile, str) or not _plain_name(profile):
                problems.add(where, f"{field}.profile", f"{profile!r} must be a profile name (no path): "
                             "a mapping only names the shipped or user profiles")
                profile = None
            else:
                try:
                    profile_transport, profile_controls[alias] = _profile_controls(profile)
                    if profile_transport != transport:
                        problems.add(where, f"{field}.profile", f"profile {profile!r} is for a {profile_transport} "
                                     f"device, the spec opens a {transport} one")
                except ImportError:
                    problems.add(where, f"{field}.profile", "cannot load profiles: devices.profiles is not available")
                except ConfigErrors as exc:
                    problems.errors.extend(exc.errors)
                except (FasError, OSError, ValueError) as exc:  # e.g. no such profile
                    problems.add(where, f"{field}.profile", f"cannot load profile {profile!r}: {exc}")
        devices[alias] = DeviceEntry(spec, profile)
    return devices, profile_controls


def _load_bindings(items, devices, profile_controls, problems: _Problems, muscles, aus, emotions):
    bindings: list[Binding] = []
    if not isinstance(items, list):
        problems.add(("binding",), "binding", "must be [[binding]] tables")
        return bindings
    seen: dict[tuple, int] = {}
    for index, item in enumerate(items):
        where = ("binding", index)
        if not isinstance(item, dict):
            problems.add(where, "binding", "must be a table")
            continue
        name = item.get("control")
        label = f"binding {name!r}" if isinstance(name, str) else f"binding #{index + 1}"
        before = len(problems.errors)
        problems.unknown_keys(where, item, BINDING_KEYS, f"{label}: ")
        binding = _load_binding(item, where, label, devices, profile_controls, problems, muscles, aus, emotions)
        if binding is None or ("in_layer" in item and binding.in_layer is None):
            continue  # control or layer unknown: a duplicate check would only add noise
        key = (binding.device, binding.control, binding.in_layer)
        if key in seen:  # checked even when the binding has other problems: every problem at once
            problems.add(where + ("control",), f"{label}: control",
                         f"control bound twice ({binding.device}.{binding.control} is already bound at line {seen[key]}"
                         + (f" in layer {binding.in_layer!r})" if binding.in_layer else ")"))
            continue
        seen[key] = binding.line
        if len(problems.errors) == before:
            bindings.append(binding)
    return bindings


def _load_binding(item, where, label, devices, profile_controls, problems: _Problems, muscles, aus, emotions):
    line = problems.line(*where)
    control_name, target_text = item.get("control"), item.get("target")
    if not isinstance(control_name, str) or "." not in control_name:
        problems.add(where + ("control",), f"{label}: control", "missing or not ALIAS.CONTROL (e.g. \"faders.fader1\")")
        return None
    control_ok = True
    alias, _, control = control_name.partition(".")
    kind = None
    if alias not in devices:
        problems.add(where + ("control",), f"{label}: control",
                     f"unknown device alias {alias!r} (known: {', '.join(devices) or 'none; add a [devices] table'})")
        control_ok = False
    elif alias in profile_controls:
        controls = profile_controls[alias]
        ids = {cid: k for cid, k in controls.values()}
        if control in controls:
            control, kind = controls[control]
        elif control in ids:
            kind = ids[control]
        elif parse_midi_id(control) is None:
            hint = difflib.get_close_matches(control, list(controls), 1)
            problems.add(where + ("control",), f"{label}: control",
                         f"unknown control {control!r} in profile {devices[alias].profile!r}"
                         + (f" (did you mean {hint[0]!r}?)" if hint else ""))
            control_ok = False
    midi_id = parse_midi_id(control)
    if midi_id is not None:
        control = str(midi_id)  # the form the decoder emits (ch01.cc7 -> ch1.cc7)
    if target_text is None:
        problems.add(where, f"{label}: target", "missing")
        return None
    try:
        target = parse_target(target_text)
    except ValueError as exc:
        problems.add(where + ("target",), f"{label}: target", str(exc))
        return None
    if target.kind == "au" and (aus is not None and au_number(target) not in aus or not 1 <= au_number(target) <= 64):
        problems.add(where + ("target",), f"{label}: target", f"unknown AU {au_number(target)} (not in the AU library)")
    if target.kind == "muscle" and muscles is not None and target.name not in muscles:
        hint = difflib.get_close_matches(target.name, sorted(muscles), 1)
        problems.add(where + ("target",), f"{label}: target", f"unknown muscle {target.name!r}"
                     + (f" (did you mean {hint[0]!r}?)" if hint else ""))
    if target.kind == "emotion" and emotions is not None and target.name not in emotions:
        problems.add(where + ("target",), f"{label}: target",
                     f"unknown emotion {target.name!r} (one of {', '.join(sorted(emotions))})")

    options: dict[str, Any] = {}
    f = lambda key: f"{label}: {key}"  # noqa: E731
    at = lambda key: where + (key,)    # noqa: E731
    lo, hi = target.range
    if "in_layer" in item:
        if isinstance(item["in_layer"], str) and item["in_layer"]:
            options["in_layer"] = item["in_layer"]
        else:
            problems.add(at("in_layer"), f("in_layer"), "must be a layer name")
    if "input" in item and "raw" in item:
        problems.add(at("raw"), f("raw"), "give input or raw calibration, not both")
    for key in ("input", "raw"):
        if key in item:
            options[key] = _pair(item[key], at(key), f(key), problems)
    if "output" in item:
        options["output"] = _pair(item["output"], at("output"), f("output"), problems, lo, hi) or (lo, hi)
    else:
        options["output"] = (lo, hi)
    if "curve" in item:
        options["curve"] = _curve(item["curve"], at("curve"), f("curve"), problems)
    if "gamma" in item:
        options["gamma"] = _number(item["gamma"], at("gamma"), f("gamma"), problems, 0.05, 20.0, 1.0)
        if options.get("curve", "linear") not in ("gamma", "s-curve"):
            problems.add(at("gamma"), f("gamma"), "only used with curve = \"gamma\" or \"s-curve\"")
    if "invert" in item:
        if isinstance(item["invert"], bool):
            options["invert"] = item["invert"]
        else:
            problems.add(at("invert"), f("invert"), "must be true or false")
    if "deadband" in item:
        value = item["deadband"]
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            value = [value, value]
        if (isinstance(value, list) and len(value) == 2 and all(isinstance(v, (int, float)) for v in value)
                and all(0.0 <= v < 0.5 for v in value)):
            options["deadband"] = (float(value[0]), float(value[1]))
        else:
            problems.add(at("deadband"), f("deadband"), "must be a number or [low_end, high_end], each from 0 to below 0.5")
    if "hysteresis" in item:
        options["hysteresis"] = _number(item["hysteresis"], at("hysteresis"), f("hysteresis"), problems, 0.0, 0.5, 0.0)
    if "smoothing" in item:
        options["smoothing"] = _smoothing(item["smoothing"], at("smoothing"), f("smoothing"), problems)
    if "takeover" in item:
        options["takeover"] = _choice(item["takeover"], at("takeover"), f("takeover"), problems, TAKEOVER_MODES, "jump")
    if "tolerance" in item:
        options["tolerance"] = _number(item["tolerance"], at("tolerance"), f("tolerance"), problems, 0.0, 0.5, 0.01)
    if "step" in item:
        options["step"] = _number(item["step"], at("step"), f("step"), problems, 1e-6, 1.0, 0.01)
    if "mode" in item:
        options["mode"] = _choice(item["mode"], at("mode"), f("mode"), problems, BUTTON_MODES, None)
    _action_options(item, target, at, f, problems, options, aus)
    if target.is_action:
        for key in VALUE_KEYS:
            if key in item:
                problems.add(at(key), f(key), f"not used by action targets ({target})")
    if not control_ok:
        return None
    return Binding(alias, control, item["control"], target, line, kind=kind, index=where[1], **options)


def _curve(value, where, field, problems: _Problems):
    if isinstance(value, str):
        return _choice(value, where, field, problems, CURVE_NAMES, "linear")
    ok = (isinstance(value, list) and len(value) >= 2
          and all(isinstance(p, list) and len(p) == 2 and all(isinstance(v, (int, float)) for v in p) for p in value))
    if not ok:
        problems.add(where, field, "must be \"linear\", \"gamma\", \"s-curve\" or a list of [x, y] points")
        return "linear"
    xs = [p[0] for p in value]
    if any(b <= a for a, b in zip(xs, xs[1:])):
        problems.add(where, field, "point x values must increase strictly")
        return "linear"
    if not all(0.0 <= v <= 1.0 for p in value for v in p):
        problems.add(where, field, "point coordinates must lie in 0..1")
        return "linear"
    return tuple((float(x), float(y)) for x, y in value)


def _smoothing(value, where, field, problems: _Problems) -> Smoothing | None:
    if value is False:
        return None
    if not isinstance(value, dict):
        problems.add(where, field, "must be { min_cutoff = 1.0, beta = 0.007, d_cutoff = 1.0 } or false")
        return None
    problems.unknown_keys(where, value, SMOOTHING_KEYS, f"{field}.")
    args = {}
    for key, lo, hi in (("min_cutoff", 1e-4, 1e4), ("beta", 0.0, 1e4), ("d_cutoff", 1e-4, 1e4), ("rate", 1.0, 1e4)):
        if key in value:
            args[key] = _number(value[key], where, f"{field}.{key}", problems, lo, hi, getattr(Smoothing, key))
    return Smoothing(**args)


def _action_options(item, target: Target, at, f, problems: _Problems, options: dict, aus) -> None:
    action = target.name if target.is_action else None
    wants_slot = action in ("record_au", "select_slot", "snapshot", "recall")
    if action in ("arm_track", "disarm_track", "toggle_track"):  # slot = the channel (docs/takes.md)
        try:
            options["slot"] = str(parse_target(item.get("slot")))
        except ValueError as exc:
            problems.add(at("slot"), f("slot"), f"action:{action} needs slot = a channel such as \"AU12\": {exc}")
        return
    if "slot" in item:
        slot = item["slot"]
        if not wants_slot:
            problems.add(at("slot"), f("slot"), "only used by action:record_au, select_slot, snapshot and recall")
        elif action in ("record_au", "select_slot"):
            if not isinstance(slot, int) or isinstance(slot, bool) or not 1 <= slot <= 64:
                problems.add(at("slot"), f("slot"), "must be an AU number from 1 to 64")
            else:
                options["slot"] = slot
        elif isinstance(slot, (int, str)) and not isinstance(slot, bool):
            options["slot"] = slot
        else:
            problems.add(at("slot"), f("slot"), "must be a number or a name")
    elif action in ("record_au", "select_slot"):
        problems.add(at("target"), f("slot"), f"action:{action} needs slot = AU number")
    elif action in ("snapshot", "recall"):
        options["slot"] = 1
    if "layer" in item:
        if action != "layer":
            problems.add(at("layer"), f("layer"), "only used by action:layer (use in_layer to put a binding on a layer)")
        elif isinstance(item["layer"], str) and item["layer"]:
            options["layer"] = item["layer"]
        else:
            problems.add(at("layer"), f("layer"), "must be a layer name")
    elif action == "layer":
        problems.add(at("target"), f("layer"), "action:layer needs layer = NAME")


def names_for_face(face: str = "default") -> tuple[set[str] | None, set[int] | None, set[str] | None]:
    """(muscles, AU numbers, emotions) the shipped configs give a face, for load_mapping; None where
    the rig (configs/rigs/FACE.toml), library (configs/au/FACE.toml) or configs/emotions.toml is
    missing or does not load."""
    import warnings

    from fas_control.paths import config_path

    def attempt(load, path):
        if not path.exists():
            return None
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                return load(path)
        except (FasError, ImportError, OSError):
            return None


    def library_aus(path):
        from fas_control.facs import load_library
        return set(load_library(path).aus)

    def emotion_names(path):
        from fas_control.facs import load_emotions
        return set(load_emotions(path))

    return (attempt(rig_muscle_names, config_path("rigs", f"{face}.toml")),
            attempt(library_aus, config_path("au", f"{face}.toml")),
            attempt(emotion_names, config_path("emotions.toml")))


def rig_muscle_names(path) -> set[str] | None:
    """The muscle names of a rig file; a rig that reads its linear muscles from geoface data
    (`linear_from`) is expanded from the shared geoface folder, or gives None where that is missing."""
    from fas_control.model.rig import load_rig
    from fas_control.paths import REPO_ROOT
    rig = load_rig(path)
    if rig.linear_from:
        folder = REPO_ROOT.parent / "shared" / "waters-geoface"
        if not (folder / rig.linear_from).exists():
            return None
        rig = rig.expanded(folder)
    return {m.name for m in rig.muscles}
