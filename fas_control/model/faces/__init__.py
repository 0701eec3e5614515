"""Face sources: `default`, `waters:FOLDER` (geoface data) and `mesh:FILE` (any trimesh-readable mesh)."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ...errors import ConfigError, FasError
from ...paths import config_path
from ..face import Face
from ..rig import Rig, load_rig
from ...configfile import key_lines, parse_toml, read_config_text

SPEC_HELP = "default | waters:PATH_TO_GEOFACE_FOLDER | mesh:PATH (with a rig)"


def read_landmarks(path, vertices: np.ndarray) -> dict[str, int]:
    """A landmarks TOML: name = vertex index, or name = [x, y, z] snapped to the nearest vertex."""
    path = Path(path)
    try:
        text = read_config_text(path)
    except FileNotFoundError:
        raise FasError(f"landmarks file not found: {path}") from None
    raw = parse_toml(text, path)
    lines = key_lines(text)

    def line_of(key):
        return lines.get((key,))

    out = {}
    for name, value in raw.items():
        if isinstance(value, int) and not isinstance(value, bool):
            if not 0 <= value < len(vertices):
                raise ConfigError(path, line_of(name), name, f"vertex index {value} outside 0-{len(vertices) - 1}")
            out[name] = value
        elif (isinstance(value, list) and len(value) == 3
              and all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in value)):
            out[name] = int(np.argmin(np.linalg.norm(vertices - np.array(value, float), axis=1)))
        else:
            raise ConfigError(path, line_of(name), name, "must be a vertex index or [x, y, z]")
    return out


def _load_mesh(path: Path):
    import trimesh
    if not path.exists():
        raise FasError(f"mesh file not found: {path}")
    try:
        mesh = trimesh.load(str(path), force="mesh", process=False)
    except Exception as exc:  # trimesh raises many kinds for unreadable files
        raise FasError(f"cannot read mesh {path}: {exc}") from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise FasError(f"cannot read mesh {path}: no triangles found")
    return mesh


def load_face(spec: str, resolution: int | None = None, rig_path=None, landmarks_path=None) -> tuple[Face, Rig]:
    """Load a face and its rig (aligned later by the Deformer) from a face spec."""
    kind, _, rest = spec.partition(":")
    if kind == "default" and not rest:
        from .default import make_default_face
        face = make_default_face(resolution) if resolution is not None else make_default_face()
        rig = load_rig(rig_path or config_path("rigs", "default.toml"))
        return face, rig
    if kind == "waters" and rest:
        from .waters import load_waters_face
        folder = Path(rest)
        if not folder.is_dir():
            raise FasError(f"Waters geoface folder not found: {folder}")
        probe = load_waters_face(folder)
        lm = read_landmarks(landmarks_path or config_path("faces", "waters-landmarks.toml"), probe.vertices)
        face = load_waters_face(folder, lm)
        rig = load_rig(rig_path or config_path("rigs", "waters.toml")).expanded(folder)
        return face, rig
    if kind == "mesh" and rest:
        path = Path(rest)
        mesh = _load_mesh(path)
        if rig_path is None:
            raise FasError(f"face '{spec}': a mesh face needs a rig (--rig FILE)")
        sidecar = Path(landmarks_path) if landmarks_path else Path(str(path) + ".landmarks.toml")
        if not sidecar.exists():
            raise FasError(f"face '{spec}': landmarks file not found: {sidecar} (or pass --landmarks FILE)")
        vertices = np.asarray(mesh.vertices, dtype=np.float64)
        face = Face(path.stem, vertices, np.asarray(mesh.faces, dtype=np.int64),
                    read_landmarks(sidecar, vertices), source_dir=path.parent)
        return face, load_rig(rig_path)
    raise FasError(f"unknown face spec '{spec}' (expected {SPEC_HELP})")
