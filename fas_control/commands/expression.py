"""Show a FACS expression (e.g. "6+12", "1+2+5B+26") on a face: render it and/or save the vertices."""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from ..errors import FasError
from ..outfiles import make_parent
from ..paths import config_path
from . import numbers


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("expression", help='FACS expression: "6+12", "R12A+R14A", "{12: 0.8, 26: 0.3}", '
                        "or an emotion preset name (happiness, ...)")
    parser.add_argument("--face", default="default", metavar="SPEC", help="face spec (default: default)")
    parser.add_argument("--library", metavar="FILE", help="AU library (default: configs/au/<face>.toml)")
    parser.add_argument("--emotions", metavar="FILE", help="emotion presets (default: configs/emotions.toml)")
    parser.add_argument("--scale", choices=("unit", "openface"), default="unit",
                        help="numbers in a mapping are 0..1 (unit) or OpenFace 0..5")
    parser.add_argument("--render", metavar="PNG", help="write a rendered image")
    parser.add_argument("--out", metavar="NPZ", help="write rest, deformed (float64) and faces (int) arrays")
    parser.add_argument("--width", type=numbers.pixels, default=512)
    parser.add_argument("--height", type=numbers.pixels, default=512)
    parser.add_argument("--resolution", type=numbers.resolution, default=None, help="mesh resolution for generated faces")
    from ..render.view import add_view_arguments

    add_view_arguments(parser)


def expression_state(text: str, emotions_path=None, scale: str = "unit"):
    """A FaceState for an expression string, or for an emotion preset named by `text`."""
    from ..facs import parse_expression
    from ..state import FaceState

    path = Path(emotions_path) if emotions_path else config_path("emotions.toml")
    name = text.strip()
    if name.isidentifier() and path.exists():
        import tomllib

        if name in tomllib.loads(path.read_text(encoding="utf-8")).get("emotion", {}):
            return FaceState(emotions={name: 1.0}), path
    return FaceState(aus=parse_expression(text, scale=scale)), None


def run(args) -> int:
    import warnings

    from ..facs import Resolver, load_emotions, load_library
    from ..facs.faces import library_path_for, load_deformer

    if not args.render and not args.out:
        raise FasError("give --render PNG and/or --out NPZ")
    state, emotions_path = expression_state(args.expression, args.emotions, args.scale)
    face, _rig, deformer = load_deformer(args.face, args.resolution)
    library = load_library(library_path_for(args.library, args.face), deformer.muscle_names)
    emotions = None
    if emotions_path is not None:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            emotions = load_emotions(emotions_path, library)
        for w in caught:
            print(f"fas-control: warning: {w.message}")
    missing = sorted({k for k in state.aus if int(k.lstrip("LR")) not in library.aus}, key=lambda k: k.lstrip("LR"))
    if missing:
        raise FasError(f"expression {args.expression!r}: library '{library.rig}' ({library.path}) has no "
                       f"AU {', '.join(missing)}")
    resolver = Resolver(library, deformer.muscle_names, deformer.sides, emotions)
    activations, jaw = resolver.resolve(state)
    rest = np.asarray(face.vertices, dtype=np.float64)
    deformed = np.asarray(deformer.deform(activations, jaw=jaw), dtype=np.float64)
    if args.out:
        out = Path(args.out)
        make_parent(out)
        np.savez(out, rest=rest, deformed=deformed, faces=np.asarray(face.faces, dtype=np.int64))
        print(f"wrote {out}")
    if args.render:
        from ..render import render_png
        from ..render.view import view_options

        render_png(face, deformed, args.render, args.width, args.height, **view_options(args))
        print(f"wrote {args.render}")
    return 0
