"""Regenerate the README picture (docs/images/faces.png): the default face at rest, with 6+12 (a
smile) and with 1+2+26 (surprise), from the front and in three-quarter view.

    .venv/bin/python scripts/readme_picture.py [--out docs/images/faces.png] [--size 400] [--face default]

Run by hand after the face, rig or renderer change (no test or CI step runs it).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

EXPRESSIONS = (("rest", ""), ("6+12 smile", "6+12"), ("1+2+26 surprise", "1+2+26"))
VIEWS = ("front", "three-quarter")


def expression_vertices(face_spec: str, resolution: int | None) -> tuple[object, list[np.ndarray]]:
    """(face, [vertices per EXPRESSIONS entry]) through the face's own AU library."""
    from fas_control.facs import Resolver, load_library, parse_expression
    from fas_control.facs.faces import library_path_for, load_deformer
    from fas_control.state import FaceState

    face, _rig, deformer = load_deformer(face_spec, resolution)
    library = load_library(library_path_for(None, face_spec), deformer.muscle_names)
    resolver = Resolver(library, deformer.muscle_names, deformer.sides)
    shapes = []
    for _, text in EXPRESSIONS:
        activations, jaw = resolver.resolve(FaceState(aus=parse_expression(text) if text else {}))
        shapes.append(deformer.deform(activations, jaw=jaw))
    return face, shapes


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(REPO / "docs" / "images" / "faces.png"))
    parser.add_argument("--size", type=int, default=400, help="pixels per face (square)")
    parser.add_argument("--face", default="default")
    parser.add_argument("--resolution", type=int, default=None)
    args = parser.parse_args(argv)

    from fas_control.facs.sheet import save_image
    from fas_control.render import Renderer, contact_sheet
    from fas_control.render.renderer import STILL_SAMPLES

    face, shapes = expression_vertices(args.face, args.resolution)
    images, labels = [], []
    for view in VIEWS:
        with Renderer(face, args.size, args.size, view=view, samples=STILL_SAMPLES) as renderer:
            for (name, _), vertices in zip(EXPRESSIONS, shapes):
                images.append(renderer.render(vertices))
                labels.append(f"{name} ({view})")
    out = save_image(contact_sheet(images, labels, columns=len(EXPRESSIONS)), args.out)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
