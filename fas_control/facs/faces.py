"""Glue between the FACS layer and the face model, for the commands: face spec -> library path, rig muscles."""
from __future__ import annotations

from pathlib import Path

from ..errors import FasError
from ..paths import config_path


def face_kind(face_spec: str) -> str:
    """`default`, `waters`, ...: the part of a face spec before the first colon."""
    return str(face_spec).split(":", 1)[0].strip().lower()


def default_library_path(face_spec: str) -> Path:
    """The shipped library for a face: configs/au/<kind>.toml."""
    return config_path("au", f"{face_kind(face_spec)}.toml")


def load_deformer(face_spec: str, resolution: int | None = None):
    """(face, rig, deformer) for a face spec, via fas_control.model."""
    try:
        from ..model import Deformer, load_face
    except ImportError as exc:
        raise FasError(f"face model not available ({exc})") from None
    face, rig = load_face(face_spec, resolution=resolution)
    return face, rig, Deformer(face, rig)


def library_path_for(args_library, face_spec: str | None) -> Path:
    """--library if given, else the face's shipped library (default face when no --face)."""
    return Path(args_library) if args_library else default_library_path(face_spec or "default")
