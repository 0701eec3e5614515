"""Rig files (docs/rig-format.md): loading with located validation errors, and alignment to a face."""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..configfile import key_lines, parse_toml, read_config_text
from ..errors import ConfigError, ConfigErrors, FasError
from .rig_types import DEFAULT_MARGIN, Jaw, Muscle, PointRef

__all__ = ["Jaw", "Muscle", "PointRef", "Rig", "load_rig", "parse_rig", "umeyama"]

MUSCLE_TYPES = ("linear", "sheet", "sphincter_mouth", "sphincter_eye", "eyelid")
SIDES = ("left", "right", "centre")

# Per muscle type: required fields, optional fields with defaults, and which fields are
# points (go through the full transform), vectors (rotation only) and lengths (scaled).
_REQUIRED = {
    "linear": ("head", "tail", "fall_start", "fall_end", "zone"),
    "sheet": ("attachment", "insertion", "length", "width"),
    "sphincter_mouth": ("centre", "major_axis", "semi_major", "semi_minor", "bulge"),
    "sphincter_eye": ("centre", "major_axis", "semi_major", "semi_minor", "bulge"),
    "eyelid": ("corners", "upper", "lower"),
}
_OPTIONAL = {
    "linear": {"edge_blend": None},
    "sheet": {"strength": 1.0, "peak_blend": 0.0},
    "sphincter_mouth": {"normal": (0.0, 0.0, 1.0)},
    "sphincter_eye": {"normal": (0.0, 0.0, 1.0)},
    "eyelid": {"centre": None, "axis": (1.0, 0.0, 0.0), "forward": (0.0, 0.0, 1.0), "direction": "close",
               "degrees": 10.0, "reach": 1.0},
}
POINT_FIELDS = {"head", "tail", "centre", "attachment", "insertion", "pivot", "floor", "back"}
VECTOR_FIELDS = {"major_axis", "normal", "axis", "up", "forward"}
LENGTH_FIELDS = {"fall_start", "fall_end", "length", "width", "semi_major", "semi_minor",
                 "margin_length", "falloff", "reach", "fade"}
_JAW_FIELDS = {"pivot", "axis", "up", "forward", "degrees_per_unit", "region", "weight", "overrides",
               "sphincter_give"}
_TOP_FIELDS = {"name", "scale", "landmarks", "muscle", "jaw", "linear_from", "description"}


@dataclass
class Rig:
    """A loaded rig; `aligned` rigs have every point in mesh coordinates and `unit` = mesh units per Waters unit."""

    name: str
    scale: float
    landmarks: dict[str, np.ndarray]
    muscles: list[Muscle]
    jaw: Jaw | None = None
    path: str = "<rig>"
    linear_from: str | None = None
    linear_from_line: int = 0
    aligned: bool = False
    unit: float = 1.0

    @property
    def muscle_names(self) -> list[str]:
        return [m.name for m in self.muscles]

    def expanded(self, source_dir) -> "Rig":
        """The rig with `linear_from` muscles read from `source_dir` (placed first, in file order)."""
        if not self.linear_from:
            return self
        from .faces.waters import read_muscles
        linear = read_muscles(Path(source_dir) / self.linear_from)
        names = {m.name for m in self.muscles}
        clash = [m.name for m in linear if m.name in names]
        if clash:
            raise ConfigError(self.path, self.linear_from_line, "linear_from",
                              f"muscle '{clash[0]}' is defined both in the rig and in {self.linear_from}")
        return replace(self, muscles=linear + list(self.muscles), linear_from=None)

    def transformed(self, rotation, translation, scale: float = 1.0) -> "Rig":
        """The rig moved by the similarity x -> scale * R x + t (points, axes, lengths, unit)."""
        if self.linear_from:
            raise FasError(f"{self.path}: expand linear_from before transforming the rig")
        rotation = np.asarray(rotation, dtype=np.float64)
        translation = np.asarray(translation, dtype=np.float64)

        def point(p):
            if isinstance(p, PointRef):
                if p.landmark is None:
                    return PointRef(None, scale * rotation @ p.offset + translation)
                return PointRef(p.landmark, scale * rotation @ p.offset)
            return scale * rotation @ p + translation

        return self._mapped(point, lambda v: rotation @ v, scale,
                            {k: scale * rotation @ v + translation for k, v in self.landmarks.items()})

    def _mapped(self, point, vector, scale, landmarks, aligned=None, unit=None) -> "Rig":
        """Apply point/vector maps and a length scale to every muscle and the jaw."""
        def value(key, v):
            if key in POINT_FIELDS:
                return [point(p) for p in v] if isinstance(v, list) else point(v)
            if key in VECTOR_FIELDS:
                return vector(np.asarray(v, dtype=np.float64))
            if key in LENGTH_FIELDS:
                return scale * v
            return v

        muscles = [replace(m, params={k: value(k, v) for k, v in m.params.items()}) for m in self.muscles]
        jaw = None
        if self.jaw is not None:
            jaw = replace(self.jaw, **{k: value(k, getattr(self.jaw, k)) for k in
                                       ("pivot", "axis", "up", "forward", "margin_length", "falloff",
                                        "floor", "back", "fade") if getattr(self.jaw, k) is not None})
        return replace(self, muscles=muscles, jaw=jaw, landmarks=landmarks,
                       scale=self.scale * scale if not self.aligned else self.scale,
                       unit=(self.unit * scale) if unit is None else unit,
                       aligned=self.aligned if aligned is None else aligned)

    def alignment(self, face) -> tuple[np.ndarray, np.ndarray, float]:
        """Umeyama similarity (R, t, s) from rig landmarks to the face's landmark vertices."""
        if not self.landmarks:
            return np.eye(3), np.zeros(3), 1.0
        shared = [n for n in self.landmarks if n in face.landmarks]
        if len(shared) < 3:
            raise FasError(f"{self.path}: rig and face '{face.name}' share {len(shared)} landmarks "
                           f"({', '.join(shared) or 'none'}); alignment needs at least 3")
        src = np.array([self.landmarks[n] for n in shared])
        dst = np.array([face.vertices[face.landmarks[n]] for n in shared])
        return umeyama(src, dst)

    def aligned_to(self, face) -> "Rig":
        """The rig in the face's mesh coordinates: landmarks resolved, everything transformed."""
        if self.aligned:
            return self
        rig = self.expanded(face.source_dir) if self.linear_from and face.source_dir else self
        if rig.linear_from:
            raise FasError(f"{self.path}: linear_from = '{self.linear_from}' needs a face read from a folder")
        rotation, translation, s = rig.alignment(face)

        def point(p):
            if p.landmark is None:
                return s * rotation @ p.offset + translation
            names = (p.landmark,) if isinstance(p.landmark, str) else p.landmark
            bases = []
            for n in names:
                if n in rig.landmarks:
                    bases.append(s * rotation @ rig.landmarks[n] + translation)
                elif n in face.landmarks:
                    bases.append(face.vertices[face.landmarks[n]])
                else:
                    raise FasError(f"{rig.path}: unknown landmark '{n}' (neither in the rig nor in face '{face.name}')")
            return np.mean(bases, axis=0) + s * rotation @ p.offset

        def checked_point(owner):
            def resolve(p):
                try:
                    return point(p)
                except FasError as exc:
                    raise FasError(f"{exc} (used by {owner})") from None
            return resolve

        out = rig
        muscles = []
        for m in rig.muscles:
            single = replace(rig, muscles=[m], jaw=None)._mapped(
                checked_point(f"muscle '{m.name}'"), lambda v: rotation @ v, s, {}, aligned=True,
                unit=rig.scale * s)
            muscles.extend(single.muscles)
        jaw = None
        if rig.jaw is not None:
            jaw = replace(rig, muscles=[])._mapped(checked_point("jaw"), lambda v: rotation @ v, s, {},
                                                   aligned=True, unit=rig.scale * s).jaw
            missing = [n for n in jaw.corners if n not in face.landmarks]  # middle falls back to the corners
            if jaw.below != "mouth_opening" and jaw.below not in face.landmarks:
                missing.append(jaw.below)
            if missing:
                raise FasError(f"{rig.path}:{jaw.line}: jaw: face '{face.name}' lacks landmark '{missing[0]}'")
        out = replace(rig, muscles=muscles, jaw=jaw, aligned=True, unit=rig.scale * s,
                      landmarks={n: face.vertices[i] for n, i in face.landmarks.items()})
        for m in out.muscles:
            if m.type == "sheet":
                att, ins = np.array(m.params["attachment"]), np.array(m.params["insertion"])
                l = np.linalg.norm(ins.mean(0) - att.mean(0))
                if not (l > 0 and m.params["length"] >= l * (1 - 1e-9)):
                    raise ConfigError(rig.path, m.field_lines.get("length", m.line), f"muscle '{m.name}': length",
                                      f"must be at least the attachment-insertion distance {l / s:.4g}")
        return out


def umeyama(src: np.ndarray, dst: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Least-squares similarity (R, t, s) with dst ~ s R src + t (Umeyama 1991)."""
    mu_s, mu_d = src.mean(axis=0), dst.mean(axis=0)
    xs, xd = src - mu_s, dst - mu_d
    cov = xd.T @ xs / len(src)
    u, sig, vt = np.linalg.svd(cov)
    d = np.ones(3)
    if np.linalg.det(u) * np.linalg.det(vt) < 0:
        d[2] = -1.0
    rotation = u @ np.diag(d) @ vt
    var_s = (xs ** 2).sum() / len(src)
    if var_s <= 0 or np.linalg.matrix_rank(xs, tol=1e-9 * max(1.0, np.abs(xs).max())) < 2:
        raise FasError("landmarks for alignment are degenerate (all on one line)")
    s = float((sig * d).sum() / var_s)
    return rotation, mu_d - s * rotation @ mu_s, s


# ---------------------------------------------------------------- loading and validation

class _Lines:
    """Lines of the rig's tables and keys, from the one TOML line finder (configfile.KeyLines). A
    table is named by its first line, as `_muscle` and `_jaw` pass it back to `key`."""

    def __init__(self, text: str):
        self.keys = key_lines(text)
        self.paths: dict[int, tuple] = {}  # a table's first line -> its path in the file
        self.muscle_starts = []
        while ("muscle", len(self.muscle_starts)) in self.keys:
            path = ("muscle", len(self.muscle_starts))
            self.muscle_starts.append(self.keys[path])
            self.paths.setdefault(self.keys[path], path)

    def key(self, name: str, start: int = 0) -> int:
        """Line of `name` in the table that starts at line `start` (0: top level), else `start`."""
        path = self.paths.get(start, ()) if start else ()
        return self.keys.get(path + (name,)) or start or 0

    def table(self, name: str) -> int:
        """First line of the top-level table `name` ([name] or name = { ... }), else 0."""
        line = self.keys.get((name,), 0)
        if line:
            self.paths.setdefault(line, (name,))
        return line


class _Checker:
    """Collects ConfigErrors while converting raw TOML values."""

    def __init__(self, path: str):
        self.path, self.errors = path, []

    def error(self, line, where, message):
        self.errors.append(ConfigError(self.path, line, where, message))

    def number(self, value, line, where, low=None, high=None, low_open=False, high_open=False):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            self.error(line, where, f"must be a number, not {value!r}")
            return None
        bad_low = low is not None and (value <= low if low_open else value < low)
        bad_high = high is not None and (value >= high if high_open else value > high)
        if bad_low or bad_high:
            lo = "" if low is None else f"{'>' if low_open else '>='} {low:g}"
            hi = "" if high is None else f"{'<' if high_open else '<='} {high:g}"
            self.error(line, where, f"must be {' and '.join(x for x in (lo, hi) if x)}, not {value:g}")
            return None
        return float(value)

    def vector(self, value, line, where, nonzero=True):
        if (not isinstance(value, list) or len(value) != 3
                or any(isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x) for x in value)):
            self.error(line, where, f"must be [x, y, z] (three numbers), not {value!r}")
            return None
        v = np.array(value, dtype=np.float64)
        if nonzero and not np.linalg.norm(v) > 0:
            self.error(line, where, "must not be the zero vector")
            return None
        return v

    def point(self, value, line, where):
        if isinstance(value, dict):
            unknown = set(value) - {"landmark", "offset"}
            names = value.get("landmark")
            if isinstance(names, list) and names and all(isinstance(n, str) for n in names):
                names = tuple(names)
            if unknown or not isinstance(names, (str, tuple)):
                self.error(line, where, "a point is [x, y, z] or { landmark = NAME, offset = [dx, dy, dz] }")
                return None
            offset = self.vector(value.get("offset", [0.0, 0.0, 0.0]), line, where + ".offset", nonzero=False)
            return None if offset is None else PointRef(names, offset)
        v = self.vector(value, line, where, nonzero=False)
        return None if v is None else PointRef(None, v)


def _muscle(raw, index, lines: _Lines, check: _Checker, seen: set):
    start = lines.muscle_starts[index] if index < len(lines.muscle_starts) else 0
    at = lambda key: lines.key(key, start) if start else 0  # noqa: E731
    name = raw.get("name")
    if not isinstance(name, str) or not name:
        check.error(start, f"muscle #{index + 1}: name", "missing or not a string")
        return None
    label = f"muscle '{name}'"
    if name in seen:
        check.error(at("name"), f"{label}: name", "defined twice")
    seen.add(name)
    if name == "jaw":
        check.error(at("name"), f"{label}: name", "'jaw' is reserved for the jaw control")
    mtype, side = raw.get("type"), raw.get("side", "centre")
    if mtype not in MUSCLE_TYPES:
        check.error(at("type"), f"{label}: type", f"must be one of {', '.join(MUSCLE_TYPES)}, not {mtype!r}")
        return None
    if side not in SIDES:
        check.error(at("side"), f"{label}: side", f"must be one of {', '.join(SIDES)}, not {side!r}")
    allowed = {"name", "type", "side", "margin", *_REQUIRED[mtype], *_OPTIONAL[mtype]} | ({"blend"} if mtype == "linear" else set())
    for key in raw:
        if key not in allowed:
            check.error(at(key), f"{label}: {key}", f"unknown field for a {mtype} muscle")
    n_errors = len(check.errors)
    params = {}
    for key in _REQUIRED[mtype]:
        if key not in raw:
            check.error(start, f"{label}: {key}", "missing")
    get = lambda key: raw.get(key, _OPTIONAL[mtype].get(key))  # noqa: E731
    where = lambda key: f"{label}: {key}"  # noqa: E731
    if mtype == "linear":
        for key in ("head", "tail"):
            if key in raw:
                params[key] = check.point(raw[key], at(key), where(key))
        fs = check.number(raw["fall_start"], at("fall_start"), where("fall_start"), low=0) if "fall_start" in raw else None
        fe = check.number(raw["fall_end"], at("fall_end"), where("fall_end"), low=0, low_open=True) if "fall_end" in raw else None
        if fs is not None and fe is not None and not fe > fs:
            check.error(at("fall_end"), where("fall_end"), f"must be greater than fall_start ({fs:g})")
        params.update(fall_start=fs, fall_end=fe)
        if "zone" in raw:
            params["zone"] = check.number(raw["zone"], at("zone"), where("zone"), 0, 90, True, True)
        if "edge_blend" in raw:  # smooth only: the cone edge's blend band alone (t units), wider than margin's
            params["edge_blend"] = check.number(raw["edge_blend"], at("edge_blend"), where("edge_blend"),
                                                low=0, high=1.5, low_open=True)
    elif mtype == "sheet":
        for key in ("attachment", "insertion"):
            if key not in raw:
                continue
            value = raw[key]
            if not isinstance(value, list) or len(value) != 2:
                check.error(at(key), where(key), "must be two points [P1, P2]")
                continue
            params[key] = [check.point(p, at(key), f"{where(key)}[{i}]") for i, p in enumerate(value)]
        for key in ("length", "width", "strength"):
            if get(key) is not None:
                params[key] = check.number(get(key), at(key), where(key), low=0, low_open=True)
        if get("peak_blend") is not None:  # lambda units: the C2 fall starts at 1 - peak_blend
            params["peak_blend"] = check.number(get("peak_blend"), at("peak_blend"), where("peak_blend"),
                                                low=0, high=1.0, high_open=True)
        att, ins = params.get("attachment"), params.get("insertion")
        if (att and ins and None not in att + ins and params.get("length")
                and all(p.landmark is None for p in att + ins)):
            l = np.linalg.norm(np.mean([p.offset for p in ins], 0) - np.mean([p.offset for p in att], 0))
            if not l > 0:
                check.error(at("insertion"), where("insertion"), "insertion and attachment midpoints coincide")
            elif params["length"] < l * (1 - 1e-9):
                check.error(at("length"), where("length"),
                            f"must be at least the attachment-insertion distance {l:.4g}")
    elif mtype == "eyelid":
        _eyelid_params(raw, params, get, at, where, check)
    else:
        if "centre" in raw:
            params["centre"] = check.point(raw["centre"], at("centre"), where("centre"))
        for key in ("major_axis", "normal"):
            if get(key) is not None:
                params[key] = check.vector(list(get(key)), at(key), where(key))
        for key in ("semi_major", "semi_minor", "bulge"):
            if key in raw:
                params[key] = check.number(raw[key], at(key), where(key), low=0, low_open=True)
        lx, ly = params.get("semi_major"), params.get("semi_minor")
        if lx is not None and ly is not None and ly > lx:
            check.error(at("semi_minor"), where("semi_minor"), f"must not exceed semi_major ({lx:g})")
    margin = DEFAULT_MARGIN
    if "margin" in raw:
        margin = check.number(raw["margin"], at("margin"), where("margin"), 0, 1.0, True, False) or DEFAULT_MARGIN
    blend = raw.get("blend", "")  # linear: overlap blend group of the smooth variant (deformer.py)
    if not isinstance(blend, str):
        check.error(at("blend"), where("blend"), "must be a string (a blend group name)")
    if len(check.errors) > n_errors:
        return None
    return Muscle(name, mtype, side, params, margin, start, {k: at(k) for k in raw}, blend)


def _eyelid_params(raw, params, get, at, where, check):
    """Fields of an `eyelid` muscle (fas_control/model/eyelid.py)."""
    if "centre" in raw:
        params["centre"] = check.point(raw["centre"], at("centre"), where("centre"))
    corners = raw.get("corners")
    if "corners" in raw:
        if isinstance(corners, list) and len(corners) == 2 and all(isinstance(c, str) and c for c in corners):
            params["corners"] = tuple(corners)
        else:
            check.error(at("corners"), where("corners"), "must be two landmark names [inner, outer]")
    for key in ("upper", "lower"):
        if key in raw:
            if isinstance(raw[key], str) and raw[key]:
                params[key] = raw[key]
            else:
                check.error(at(key), where(key), "must be a landmark name")
    for key in ("axis", "forward"):
        params[key] = check.vector(list(get(key)) if isinstance(get(key), (list, tuple)) else get(key),
                                   at(key), where(key))
    direction = get("direction")
    if direction not in ("close", "raise"):
        check.error(at("direction"), where("direction"), f"must be \"close\" or \"raise\", not {direction!r}")
    params["direction"] = direction
    params["degrees"] = check.number(get("degrees"), at("degrees"), where("degrees"), 0, 45)
    params["reach"] = check.number(get("reach"), at("reach"), where("reach"), low=0, low_open=True)


def _jaw(raw, lines: _Lines, check: _Checker):
    start = lines.table("jaw")
    at = lambda key: lines.key(key, start) if start else 0  # noqa: E731
    n_errors = len(check.errors)
    if not isinstance(raw, dict):
        check.error(start, "jaw", "must be a table")
        return None
    for key in raw:
        if key not in _JAW_FIELDS:
            check.error(at(key), f"jaw: {key}", "unknown field")
    pivot = check.point(raw["pivot"], at("pivot"), "jaw: pivot") if "pivot" in raw else None
    if "pivot" not in raw:
        check.error(start, "jaw: pivot", "missing")
    vectors = {key: check.vector(raw.get(key, default), at(key), f"jaw: {key}")
               for key, default in (("axis", [1.0, 0.0, 0.0]), ("up", [0.0, 1.0, 0.0]), ("forward", [0.0, 0.0, 1.0]))}
    give = check.number(raw.get("sphincter_give", 0.0), at("sphincter_give"), "jaw: sphincter_give", 0, 1)
    dpu = check.number(raw.get("degrees_per_unit", 1.0), at("degrees_per_unit"), "jaw: degrees_per_unit",
                       low=0, low_open=True)
    region = raw.get("region", {})
    weight = raw.get("weight", {})
    below, margin, corners, middle, falloff = "mouth_opening", 0.0, None, None, None
    floor = back = None
    fade = 1.5
    if not isinstance(region, dict) or set(region) - {"below", "margin", "floor", "back", "fade"}:
        check.error(at("region"), "jaw: region", "must be { below = \"mouth_opening\" | LANDMARK, margin = NUMBER, "
                    "floor = POINT, back = POINT, fade = NUMBER }")
    else:
        below = region.get("below", "mouth_opening")
        if not isinstance(below, str):
            check.error(at("region"), "jaw: region.below", "must be \"mouth_opening\" or a landmark name")
        margin = check.number(region.get("margin", 0.0), at("region"), "jaw: region.margin", low=0)
        floor = check.point(region["floor"], at("region"), "jaw: region.floor") if "floor" in region else None
        back = check.point(region["back"], at("region"), "jaw: region.back") if "back" in region else None
        fade = check.number(region.get("fade", 1.5), at("region"), "jaw: region.fade", low=0, low_open=True)
    roundness = corner_drop = 0.0
    if not isinstance(weight, dict) or set(weight) - {"corners", "falloff", "middle", "roundness", "corner_drop"}:
        check.error(at("weight"), "jaw: weight", "must be { corners = [NAME, NAME], falloff = NUMBER, "
                    "middle = [NAME, ...], roundness = 0..1, corner_drop = 0..1 }")
    else:
        corners = weight.get("corners", ["mouth_corner_left", "mouth_corner_right"])
        if not (isinstance(corners, list) and len(corners) == 2 and all(isinstance(c, str) for c in corners)):
            check.error(at("weight"), "jaw: weight.corners", "must be two landmark names")
        middle = weight.get("middle", ["upper_lip_center", "lower_lip_center"])
        if not (isinstance(middle, list) and all(isinstance(c, str) for c in middle)):
            check.error(at("weight"), "jaw: weight.middle", "must be a list of landmark names")
        falloff = check.number(weight.get("falloff", 1.5), at("weight"), "jaw: weight.falloff", low=0, low_open=True)
        roundness = check.number(weight.get("roundness", 0.0), at("weight"), "jaw: weight.roundness", 0, 1)
        corner_drop = check.number(weight.get("corner_drop", 0.0), at("weight"), "jaw: weight.corner_drop", 0, 1)
    overrides = []
    raw_over = raw.get("overrides", [])
    if not isinstance(raw_over, list):
        check.error(at("overrides"), "jaw: overrides", "must be a list of [vertex_index, weight]")
        raw_over = []
    for item in raw_over:
        ok = (isinstance(item, list) and len(item) == 2 and isinstance(item[0], int) and not isinstance(item[0], bool)
              and item[0] >= 0 and isinstance(item[1], (int, float)) and not isinstance(item[1], bool)
              and 0.0 <= item[1] <= 1.0)
        if not ok:
            check.error(at("overrides"), "jaw: overrides", f"each entry must be [vertex_index >= 0, weight 0..1], not {item!r}")
        else:
            overrides.append((int(item[0]), float(item[1])))
    if len(check.errors) > n_errors:
        return None
    return Jaw(pivot, vectors["axis"], vectors["up"], vectors["forward"], dpu, below, margin,
               tuple(corners), tuple(middle), falloff, overrides, start, roundness or 0.0, floor, back, fade,
               corner_drop or 0.0, give or 0.0)


def parse_rig(text: str, path: str = "<rig>") -> Rig:
    """Parse and validate rig TOML text; raises ConfigError / ConfigErrors naming file:line: muscle: field."""
    raw = parse_toml(text, path)
    lines, check = _Lines(text), _Checker(path)
    for key in raw:
        if key not in _TOP_FIELDS:
            check.error(lines.key(key) or lines.table(key), key, "unknown field")
    name = raw.get("name", Path(path).stem)
    if not isinstance(name, str):
        check.error(lines.key("name"), "name", "must be a string")
    scale = check.number(raw.get("scale", 1.0), lines.key("scale"), "scale", low=0, low_open=True)
    landmarks = {}
    table = raw.get("landmarks", {})
    if not isinstance(table, dict):
        check.error(lines.key("landmarks"), "landmarks", "must be a table NAME = [x, y, z]")
        table = {}
    lm_start = lines.table("landmarks")
    for key, value in table.items():
        v = check.vector(value, lines.key(key, lm_start) if lm_start else 0, f"landmarks: {key}", nonzero=False)
        if v is not None:
            landmarks[key] = v
    linear_from = raw.get("linear_from")
    if linear_from is not None and not isinstance(linear_from, str):
        check.error(lines.key("linear_from"), "linear_from", "must be a file name")
    raw_muscles = raw.get("muscle", [])
    if not isinstance(raw_muscles, list):
        check.error(lines.key("muscle"), "muscle", "must be an array of tables [[muscle]]")
        raw_muscles = []
    seen: set = set()
    muscles = [m for i, r in enumerate(raw_muscles)
               if isinstance(r, dict) and (m := _muscle(r, i, lines, check, seen)) is not None]
    jaw = _jaw(raw["jaw"], lines, check) if "jaw" in raw else None
    if len(check.errors) == 1:
        raise check.errors[0]
    if check.errors:
        raise ConfigErrors(check.errors)
    return Rig(name, scale, landmarks, muscles, jaw, path, linear_from, lines.key("linear_from"))


def load_rig(path) -> Rig:
    """Read and validate a rig file."""
    path = Path(path)
    try:
        text = read_config_text(path)
    except FileNotFoundError:
        raise FasError(f"rig file not found: {path}") from None
    except OSError as exc:
        raise FasError(f"cannot read rig file {path}: {exc.strerror}") from None
    return parse_rig(text, str(path))
