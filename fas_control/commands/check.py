"""Validate config files (mappings, rigs, AU libraries, emotion presets, device profiles, landmarks)."""
from __future__ import annotations

import math
import warnings
from pathlib import Path

from fas_control.configfile import parse_toml, read_config_text
from fas_control.errors import ConfigError, ConfigErrors, FasError
from fas_control.paths import REPO_ROOT, config_path

KINDS = ("mapping", "rig", "au library", "emotions", "device profile", "landmarks", "actuators")


def add_arguments(parser) -> None:
    parser.add_argument("files", nargs="+", metavar="FILE",
                        help="config files to check (a folder means every *.toml under it)")


def run(args) -> int:
    """Print every problem as `file:line: field: message`; exit 1 if there is one."""
    failed = False
    paths = expand(args.files)
    if not paths:
        raise FasError(f"check: no config files (*.toml) in {' '.join(map(str, args.files))}")
    for path in paths:
        kind, problems = check_file(path)
        for line in problems:
            print(line)
        if problems:
            failed = True
        else:
            print(f"{path}: ok ({kind})")
    return 1 if failed else 0


def expand(names) -> list[Path]:
    """Files as given; folders become their *.toml files, sorted."""
    out: list[Path] = []
    for name in names:
        path = Path(name)
        out.extend(sorted(path.rglob("*.toml")) if path.is_dir() else [path])
    return out


def detect_kind(data: dict) -> str | None:
    """Which kind of config a parsed TOML file is, from its tables."""
    if "actuator" in data:
        return "actuators"
    if "devices" in data or "binding" in data:
        return "mapping"
    if "muscle" in data or "jaw" in data:
        return "rig"
    if isinstance(data.get("au"), dict):
        return "au library"
    if "emotion" in data:
        return "emotions"
    if "transport" in data and "controls" in data:
        return "device profile"
    if data and all(_is_landmark_value(v) for v in data.values()):
        return "landmarks"
    return None


def check_file(path: Path) -> tuple[str | None, list[str]]:
    """(kind, problem lines) for one file."""
    try:
        text = read_config_text(path)
    except OSError as exc:
        return None, [f"{path}: cannot read: {exc.strerror or exc}"]
    except ConfigError as exc:
        return None, [str(exc)]
    try:
        data = parse_toml(text, path)
    except ConfigError as exc:
        return None, [str(exc)]
    kind = detect_kind(data)
    if kind is None:
        return None, [f"{path}: cannot tell what kind of config this is (one of: {', '.join(KINDS)})"]
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")   # e.g. emotion presets naming AUs a face lacks: not errors
            CHECKERS[kind](path, data)
    except ConfigErrors as exc:
        return kind, [str(e) for e in exc.errors]
    except FasError as exc:
        return kind, [line if line.startswith(str(path)) else f"{path}: {line}" for line in str(exc).splitlines()]
    except ImportError as exc:
        return kind, [f"{path}: cannot check a {kind}: {exc}"]
    return kind, []


def _is_landmark_value(value) -> bool:
    if isinstance(value, int) and not isinstance(value, bool):
        return True
    return (isinstance(value, list) and len(value) == 3
            and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in value))


# --- one checker per kind ---------------------------------------------------------------------------
def _check_mapping(path: Path, data: dict) -> None:
    from fas_control.mapping import load_mapping
    from fas_control.mapping.config import names_for_face
    face = data.get("face") if isinstance(data.get("face"), str) else None
    muscles, aus, emotions = names_for_face(face or "default")
    known = (config_path("rigs", f"{face}.toml").exists() or config_path("au", f"{face}.toml").exists()
             or (REPO_ROOT / "fas_control" / "model" / "faces" / f"{face}.py").exists()) if face else True
    if not known:
        raise ConfigErrors([ConfigError(path, _line_of(path, "face"), "face",
                                        f"no rig or AU library for face {face!r} "
                                        f"({config_path('rigs', face + '.toml')})")])
    load_mapping(path, muscles=muscles, aus=aus, emotions=emotions)


def _check_rig(path: Path, data: dict) -> None:
    from fas_control.model.rig import load_rig
    load_rig(path)


def _check_library(path: Path, data: dict) -> None:
    from fas_control.facs import load_library
    muscles = None
    rig_name = data.get("rig")
    if isinstance(rig_name, str) and config_path("rigs", f"{rig_name}.toml").exists():
        from fas_control.mapping.config import rig_muscle_names
        try:
            muscles = rig_muscle_names(config_path("rigs", f"{rig_name}.toml"))
        except FasError:
            muscles = None   # the rig's own problems are reported when the rig is checked
    library = load_library(path, muscle_names=muscles)
    emotions_path = _emotions_beside(path)
    if emotions_path is not None:
        _raise_disagreement(path, emotions_path, library)


def _check_emotions(path: Path, data: dict) -> None:
    from fas_control.facs import agreement_errors, load_emotions, load_library
    load_emotions(path)
    errors = []
    for library_path in _libraries_beside(path):
        try:
            library = load_library(library_path)
        except FasError:
            continue   # the library's own problems are reported when the library is checked
        errors.extend(agreement_errors(path, library))
    if errors:
        raise ConfigErrors(errors)


# Agreement rule (docs/facs.md): every AU library in `au/` beside an emotions file (configs/au/*.toml
# beside configs/emotions.toml) has every AU the presets use, so no face drops part of a preset.
def _libraries_beside(emotions_path: Path) -> list[Path]:
    folder = emotions_path.parent / "au"
    return sorted(folder.glob("*.toml")) if folder.is_dir() else []


def _emotions_beside(library_path: Path) -> Path | None:
    candidate = library_path.parent.parent / "emotions.toml"
    return candidate if library_path.parent.name == "au" and candidate.is_file() else None


def _raise_disagreement(library_path: Path, emotions_path: Path, library) -> None:
    """ConfigError at the library's `rig` line naming each preset AU the library lacks."""
    from fas_control.facs import lacking_aus, load_emotions
    try:
        presets = load_emotions(emotions_path)
    except FasError:
        return   # the emotions file's own problems are reported when it is checked
    lacking = lacking_aus(presets, library)
    if lacking:
        numbers = sorted({k.lstrip("LR") for keys in lacking.values() for k in keys}, key=int)
        users = ", ".join(f"{name} ({'+'.join(keys)})" for name, keys in lacking.items())
        raise ConfigErrors([ConfigError(library_path, _line_of(library_path, "rig") or None, "au",
                                        f"has no AU {', '.join(numbers)}, which the presets of {emotions_path} "
                                        f"use: {users}")])


def _check_profile(path: Path, data: dict) -> None:
    from fas_control.devices.profiles import load_profile
    load_profile(path)


def _check_landmarks(path: Path, data: dict) -> None:
    problems = []
    for name, value in data.items():
        bad = (isinstance(value, int) and value < 0) or (
            isinstance(value, list) and not all(math.isfinite(float(x)) for x in value))
        if bad:
            problems.append(ConfigError(path, _line_of(path, name), name, "must be a vertex index >= 0 or [x, y, z]"))
    if problems:
        raise ConfigErrors(problems)


def _check_actuators(path: Path, data: dict) -> None:
    from fas_control.mapping.config import names_for_face
    from fas_control.outputs.actuator_config import load_actuators
    muscles, aus, emotions = names_for_face("default")
    from fas_control.model.faces import load_face  # landmarks every face provides (docs/architecture.md)
    face, _ = load_face("default", resolution=200)
    load_actuators(path, {"au": {str(a) for a in aus} if aus else None, "muscle": muscles,
                          "emotion": emotions, "landmark": set(face.landmarks)})


CHECKERS = {"actuators": _check_actuators, "mapping": _check_mapping, "rig": _check_rig, "au library": _check_library,
            "emotions": _check_emotions, "device profile": _check_profile, "landmarks": _check_landmarks}


def _line_of(path: Path, key: str) -> int:
    from fas_control.configfile import key_lines
    return key_lines(path.read_text(encoding="utf-8")).get((key,), 0)
