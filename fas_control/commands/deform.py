"""Deform a face with muscle activations and the jaw; write the mesh (npz/obj/ply/glb) and optionally a PNG."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import FasError
from . import numbers
from ..model import COMBINE_MODES, VARIANTS, Deformer, load_face
from ..model.faces import SPEC_HELP

MESH_FORMATS = (".obj", ".ply", ".glb")


def add_arguments(parser) -> None:
    parser.add_argument("--face", required=True, metavar="SPEC", help=SPEC_HELP)
    parser.add_argument("--resolution", type=numbers.resolution, default=None, metavar="N",
                        help="resolution of the default face (about N vertices)")
    parser.add_argument("--rig", default=None, metavar="FILE", help="rig TOML (required for mesh:)")
    parser.add_argument("--landmarks", default=None, metavar="FILE",
                        help="landmarks TOML for mesh: (default PATH.landmarks.toml)")
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", dest="settings",
                        help="a muscle activation (0.0-2.0) or jaw=VALUE (0.0-4.0); repeatable")
    parser.add_argument("--combine", choices=COMBINE_MODES, default="sum")
    parser.add_argument("--variant", choices=VARIANTS, default="smooth")
    parser.add_argument("--out", metavar="FILE", help=".npz (rest, deformed, faces), .obj, .ply or .glb "
                        "(--out, --render or both)")
    parser.add_argument("--render", default=None, metavar="FILE.png", help="also render a lit view (--view, --zoom)")
    from ..render.view import add_view_arguments

    add_view_arguments(parser)


def parse_settings(settings: list[str]) -> tuple[dict[str, float], float]:
    """NAME=VALUE strings -> (muscle activations, jaw value)."""
    activations, jaw = {}, 0.0
    for item in settings:
        name, sep, value = item.partition("=")
        name = name.strip()
        if not sep or not name:
            raise FasError(f"--set {item!r}: expected NAME=VALUE")
        try:
            number = float(value)
        except ValueError:
            raise FasError(f"--set {item!r}: value {value!r} is not a number") from None
        if name == "jaw":
            jaw = number
        else:
            activations[name] = number
    return activations, jaw


def write_output(path: Path, face, deformed: np.ndarray) -> None:
    """Write the rest/deformed arrays (.npz) or the deformed mesh (.obj/.ply/.glb)."""
    suffix = path.suffix.lower()
    if suffix == ".npz":
        np.savez(path, rest=face.vertices.astype(np.float64), deformed=deformed.astype(np.float64),
                 faces=face.faces.astype(np.int64))
    elif suffix in MESH_FORMATS:
        import trimesh
        trimesh.Trimesh(deformed, face.faces, process=False).export(str(path))
    else:
        raise FasError(f"--out {path}: unknown format '{suffix}' (use .npz, {', '.join(MESH_FORMATS)})")


def run(args) -> int:
    if not args.out and not args.render:
        raise FasError("deform: say what to write: --out FILE (mesh), --render FILE.png, or both")
    out = Path(args.out) if args.out else None
    if out is not None and out.suffix.lower() not in (".npz", *MESH_FORMATS):
        raise FasError(f"--out {out}: unknown format '{out.suffix}' (use .npz, {', '.join(MESH_FORMATS)})")
    if args.render and Path(args.render).suffix.lower() != ".png":
        raise FasError(f"--render {args.render}: must be a .png file")
    activations, jaw = parse_settings(args.settings)
    face, rig = load_face(args.face, resolution=args.resolution, rig_path=args.rig,
                          landmarks_path=args.landmarks)
    deformer = Deformer(face, rig, combine=args.combine, variant=args.variant)
    deformed = deformer.deform(activations, jaw=jaw)
    if out is not None:
        if out.parent and not out.parent.exists():
            raise FasError(f"--out {out}: folder {out.parent} does not exist")
        write_output(out, face, deformed)
    if args.render:
        try:
            from ..render import render_png
        except ImportError as exc:
            raise FasError(f"--render: rendering is not available ({exc})") from None
        from ..render.view import view_options

        render_png(face, deformed, args.render, width=512, height=512, **view_options(args))
    return 0
