"""Mesh health of the face under every AU at E, every emotion preset and random combinations.

    .venv/bin/python bench/mesh_health.py [--faces default@8000,default@30000,waters:PATH]
                                          [--random 12] [--seed 1] [--rows all|worst]

Per case: flipped triangles (normal reversed against rest), the worst new crease (growth of the
dihedral angle over interior edges, degrees) and lip/lid crossings (upper margin vertices newly
below the lower margin, fas_control/model/health.py), for the `smooth` variant and, as the
baseline from the same run, the `paper` variant. Targets (issue 10, default face): 0 flipped,
0 crossings, worst new crease < 15 degrees. The AU library and emotions are read as they are; AUs
or muscles the rig lacks are skipped and counted.
"""
from __future__ import annotations

import argparse
import dataclasses
import sys
import warnings
from pathlib import Path

import numpy as np

from fas_control.errors import FasError
from fas_control.facs.emotions import load_emotions
from fas_control.facs.faces import default_library_path
from fas_control.facs.library import load_library
from fas_control.facs.resolve import Resolver
from fas_control.model import Deformer, load_face
from fas_control.model.health import HealthCheck
from fas_control.paths import config_path
from fas_control.state import FaceState

TARGET_CREASE = 15.0
WATERS = Path(__file__).resolve().parents[1].parent / "shared" / "waters-geoface"


def face_specs(text: str) -> list[tuple[str, int | None]]:
    """'default@8000,waters:PATH' -> [(spec, resolution)]."""
    out = []
    for item in filter(None, (s.strip() for s in text.split(","))):
        spec, _, res = item.partition("@") if item.startswith("default") else (item, "", "")
        out.append((spec, int(res) if res else None))
    return out


def library_for(spec: str, muscle_names):
    """The face's AU library with muscles the rig lacks dropped; (library, dropped muscle names)."""
    library = load_library(default_library_path(spec))
    known = set(muscle_names)
    dropped = sorted({m for e in library.aus.values() for m in e.muscles} - known)
    aus = {n: dataclasses.replace(e, muscles={m: v for m, v in e.muscles.items() if m in known})
           for n, e in library.aus.items()}
    return dataclasses.replace(library, aus=aus), dropped


def cases(library, emotions, n_random: int, seed: int, aus=None, presets=None):
    """[(label, FaceState)]: each AU at E, each emotion preset at 1, random AU sets at E."""
    numbers = sorted(library.aus) if aus is None else [n for n in aus if n in library.aus]
    out = [(f"AU{n}", FaceState(aus={str(n): 1.0})) for n in numbers]
    names = list(emotions) if presets is None else [p for p in presets if p in emotions]
    out += [(name, FaceState(emotions={name: 1.0})) for name in names]
    rng = np.random.default_rng(seed)
    for _ in range(n_random):
        pick = sorted(rng.choice(numbers, size=min(3, len(numbers)), replace=False).tolist())
        out.append(("+".join(str(n) for n in pick), FaceState(aus={str(n): 1.0 for n in pick})))
    return out


def evaluate(spec, resolution, n_random=12, seed=1, aus=None, presets=None):
    """(rows, notes): rows of (label, smooth Health, paper Health) for one face."""
    face, rig = load_face(spec, resolution=resolution)
    smooth, paper = Deformer(face, rig, variant="smooth"), Deformer(face, rig, variant="paper")
    library, dropped = library_for(spec, smooth.muscle_names)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        emotions = load_emotions(config_path("emotions.toml"), library)
    missing = sorted({k for keys in emotions.missing.values() for k in keys})
    resolver = Resolver(library, smooth.muscle_names, smooth.sides, emotions)
    j = rig.jaw
    check = HealthCheck(face, up=j.up if j is not None else (0, 1, 0), forward=j.forward if j is not None else (0, 0, 1))
    rows = []
    for label, state in cases(library, emotions, n_random, seed, aus, presets):
        a, jaw = resolver.resolve_array(state)
        rows.append((label, check.check(smooth.deform_vector(a, jaw)), check.check(paper.deform_vector(a, jaw))))
    notes = []
    if dropped:
        notes.append(f"muscles the rig lacks, skipped: {', '.join(dropped)}")
    if missing:
        notes.append(f"AUs the emotion presets use that the library lacks: {', '.join(missing)} ({len(caught)} warnings)")
    return face, rows, notes


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--faces", default=f"default@8000,default@30000,waters:{WATERS}")
    parser.add_argument("--random", type=int, default=12, help="random 3-AU combinations per face")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--rows", choices=("all", "worst"), default="all")
    args = parser.parse_args(argv)
    print(f"targets (default face): 0 flipped, 0 crossings, worst new crease < {TARGET_CREASE:g} deg; "
          "baseline: the paper variant, same cases, same run")
    summary = []
    for spec, res in face_specs(args.faces):
        try:
            face, rows, notes = evaluate(spec, res, args.random, args.seed)
        except FasError as exc:
            print(f"{spec}: skipped ({exc})")
            continue
        name = f"{spec.split(':')[0]}@{len(face.vertices)}"
        print(f"\n{name}: {len(face.faces)} triangles")
        for note in notes:
            print(f"  note: {note}")
        print(f"  {'case':<22} {'flipped':>8} {'crease':>7} {'cross':>6} | {'paper:flip':>10} {'crease':>7} {'cross':>6}")
        shown = rows if args.rows == "all" else sorted(rows, key=lambda r: -r[1].crease)[:10]
        for label, s, p in shown:
            flag = " *" if (s.flipped or s.crossings or s.crease >= TARGET_CREASE) else ""
            print(f"  {label:<22} {s.flipped:>8} {s.crease:>7.1f} {s.crossings:>6} | "
                  f"{p.flipped:>10} {p.crease:>7.1f} {p.crossings:>6}{flag}")
        worst = max(rows, key=lambda r: r[1].crease)
        worst_p = max(rows, key=lambda r: r[2].crease)
        summary.append((name, len(rows), sum(r[1].flipped for r in rows), sum(r[1].crossings for r in rows),
                        worst[1].crease, worst[0], sum(r[1].crease >= TARGET_CREASE for r in rows),
                        sum(r[2].flipped for r in rows), sum(r[2].crossings for r in rows), worst_p[2].crease))
    print(f"\n{'face':<16} {'cases':>5} {'flipped':>8} {'cross':>6} {'worst crease':>13} {'(case)':<14} {'>=15':>5}"
          f" | {'paper:flip':>10} {'cross':>6} {'crease':>7}")
    for (name, n, fl, cr, wc, wl, over, pfl, pcr, pwc) in summary:
        print(f"{name:<16} {n:>5} {fl:>8} {cr:>6} {wc:>13.1f} {wl:<14} {over:>5} | {pfl:>10} {pcr:>6} {pwc:>7.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
