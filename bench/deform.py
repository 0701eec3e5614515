"""Time per frame of the Deformer on the default face, per combine mode, against a naive per-vertex loop.

    .venv/bin/python bench/deform.py [--rig FILE] [--sizes 1000,10000,100000,200000] [--frames N]

Every muscle of the rig is active (1.0, eyelids included: closed) and the jaw is at 2.0; the row
`sum-linear` leaves the eyelids at 0 (the pure sparse product plus the jaw). The baseline is a plain
Python loop over vertices and the linear muscles (the paper variant, summed from rest, then the
jaw), timed in the same run at the two smallest sizes; its result is checked against `sum`/`paper`
with the eyelids at 0. Single thread.
"""
from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from fas_control.errors import FasError  # noqa: E402
from fas_control.model import Deformer, load_face  # noqa: E402

NAIVE_MAX_VERTICES = 20_000


def _sub(a, b):
    return [a[0] - b[0], a[1] - b[1], a[2] - b[2]]


def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _norm(a):
    return math.sqrt(_dot(a, a))


def _frame(m):
    n = [float(c) for c in m["normal"]]
    ln = _norm(n)
    n = [c / ln for c in n]
    ex = [float(c) for c in m["major_axis"]]
    k = _dot(ex, n)
    ex = [ex[i] - k * n[i] for i in range(3)]
    le = _norm(ex)
    ex = [c / le for c in ex]
    ey = [n[1] * ex[2] - n[2] * ex[1], n[2] * ex[0] - n[0] * ex[2], n[0] * ex[1] - n[1] * ex[0]]
    return ex, ey, n


def naive_point(kind, m, p, a, unit):
    """Displacement of one point by one muscle (paper variant), in plain Python."""
    if kind == "linear":
        v = _sub(p, m["tail"])
        axis = _sub(m["head"], m["tail"])
        r = _norm(v)
        if r == 0:
            return [0.0, 0.0, 0.0]
        cos_mu = _dot(v, axis) / (r * _norm(axis))
        cos_z = math.cos(math.radians(m["zone"]))
        if cos_mu < cos_z or r > m["fall_end"]:
            return [0.0, 0.0, 0.0]
        radial = 1.0 if r < m["fall_start"] else math.cos(
            (r - m["fall_start"]) / (m["fall_end"] - m["fall_start"]) * math.pi / 2)
        f = a * (1 - cos_mu / cos_z) * radial
        return [f * c for c in v]
    if kind == "sheet":
        att, ins = m["attachment"], m["insertion"]
        ac = [(att[0][i] + att[1][i]) / 2 for i in range(3)]
        ic = [(ins[0][i] + ins[1][i]) / 2 for i in range(3)]
        u = _sub(ic, ac)
        l = _norm(u)
        u = [c / l for c in u]
        across = _sub(att[1], att[0])
        k = _dot(across, u)
        across = [across[i] - k * u[i] for i in range(3)]
        la = _norm(across)
        rel = _sub(p, ac)
        q, lateral = _dot(rel, u), abs(_dot(rel, across) / la)
        lam, delta, n = q / l, m["length"] / l, m["strength"]
        across = [c / la for c in across]
        normal = [u[1] * across[2] - u[2] * across[1], u[2] * across[0] - u[0] * across[2],
                  u[0] * across[1] - u[1] * across[0]]
        if lam < 0 or lam > delta or lateral > m["width"] / 2 or abs(_dot(rel, normal)) > 1.5 * m["width"] / 2:
            return [0.0, 0.0, 0.0]
        if lam <= 1:
            d = math.cos((1 - lam ** n) * math.pi / 2)
        else:
            d = math.cos((lam ** n - 1) / (delta ** n - 1) * math.pi / 2)
        return [-a * unit * d * c for c in u]
    ex, ey, nz = _frame(m)
    rel = _sub(p, m["centre"])
    x, y = _dot(rel, ex), _dot(rel, ey)
    lx, ly = m["semi_major"], m["semi_minor"]
    if abs(_dot(rel, nz)) > 1.5 * lx:  # planar muscles act near their plane only (docs/model.md)
        return [0.0, 0.0, 0.0]
    rho = math.sqrt((x / lx) ** 2 + (y / ly) ** 2)
    if kind == "sphincter_mouth":
        f = 1 - rho
        if f <= 0:
            return [0.0, 0.0, 0.0]
        d = math.hypot(x, y)
        g = d / lx
        big_d = f * g if d > ly else 0.0
        z = (1 - f * g) / m["bulge"]
        pull = -a * unit * big_d / d if d > 0 else 0.0
        return [pull * (x * ex[i] + y * ey[i]) + a * unit * z * nz[i] for i in range(3)]
    if rho >= 1:
        return [0.0, 0.0, 0.0]
    ay = abs(y)
    big_d = (1 - ay / ly) * (ay / ly)
    step = min(unit * big_d, ay / 2.0)
    sign = (y > 0) - (y < 0)
    z = (1 - big_d) / m["bulge"]
    return [-a * step * sign * ey[i] + a * unit * z * nz[i] for i in range(3)]


def naive_frame(deformer, a, jaw):
    """The whole rig, vertex by vertex: every muscle from rest, summed, then the weighted jaw."""
    rig = deformer.rig
    params = [{k: (v.tolist() if isinstance(v, np.ndarray) else [x.tolist() for x in v] if isinstance(v, list) else v)
               for k, v in m.params.items()} for m in rig.muscles]
    rest = deformer.rest.tolist()
    rigid = set(deformer._rigid.tolist())  # teeth, tongue: no muscle moves them
    out = []
    for vi, p in enumerate(rest):
        q = list(p)
        for m, prm, value in zip(rig.muscles, params, a):
            if vi in rigid:
                break
            if value and m.type != "eyelid":  # eyelids turn, they are not in the linear sum
                d = naive_point(m.type, prm, p, value, rig.unit)
                q = [q[i] + d[i] for i in range(3)]
        out.append(q)
    j = rig.jaw
    if jaw and j is not None:
        k = [float(c) for c in j.axis]
        lk = _norm(k)
        k = [c / lk for c in k]
        th = math.radians(jaw * j.degrees_per_unit)
        c, s = math.cos(th), math.sin(th)
        piv = j.pivot.tolist()
        for vi, w in zip(*deformer.jaw_weights):
            v = _sub(out[vi], piv)
            kxv = [k[1] * v[2] - k[2] * v[1], k[2] * v[0] - k[0] * v[2], k[0] * v[1] - k[1] * v[0]]
            kv = _dot(k, v)
            rot = [v[i] * c + kxv[i] * s + k[i] * kv * (1 - c) + piv[i] for i in range(3)]
            out[vi] = [w * rot[i] + (1 - w) * out[vi][i] for i in range(3)]
    return np.array(out)


def per_frame(fn, frames: int, min_time=0.2) -> float:
    """Best-of-3 mean seconds per call."""
    fn()
    best = math.inf
    for _ in range(3):
        n, start = 0, time.perf_counter()
        while n < frames or time.perf_counter() - start < min_time:
            fn()
            n += 1
            if n >= 10 * frames:
                break
        best = min(best, (time.perf_counter() - start) / n)
    return best


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rig", default=None, help="rig file (default configs/rigs/default.toml)")
    parser.add_argument("--sizes", default="1000,10000,100000,200000")
    parser.add_argument("--frames", type=int, default=20)
    args = parser.parse_args(argv)
    jaw = 2.0
    print(f"{'target':>8} {'verts':>7} {'nnz':>8} {'mode':>10} {'ms/frame':>10} {'naive ms':>10} {'naive/mode':>10}")
    for size in (int(s) for s in args.sizes.split(",")):
        try:
            face, rig = load_face("default", resolution=size, rig_path=args.rig)
            deformers = {c: Deformer(face, rig, c) for c in ("sum", "sequential", "average")}
        except FasError as exc:
            print(f"cannot load the default face/rig: {exc}", file=sys.stderr)
            return 2
        a = np.ones(len(deformers["sum"].muscle_names))
        linear = a * np.array([m.type != "eyelid" for m in deformers["sum"].rig.muscles])
        naive_ms = None
        if len(face.vertices) <= NAIVE_MAX_VERTICES:
            paper = Deformer(face, rig, "sum", "paper")
            start = time.perf_counter()
            naive = naive_frame(paper, linear, jaw)
            naive_ms = (time.perf_counter() - start) * 1e3
            err = np.abs(naive - paper.deform_vector(linear, jaw)).max()
            if err > 1e-9:
                print(f"naive loop disagrees with sum/paper by {err:.3g}", file=sys.stderr)
                return 1
        rows = [(mode, d, a) for mode, d in deformers.items()] + [("sum-linear", deformers["sum"], linear)]
        for mode, d, act in rows:
            ms = per_frame(lambda: d.deform_vector(act, jaw), args.frames) * 1e3
            ratio = f"{naive_ms / ms:10.0f}" if naive_ms else f"{'-':>10}"
            naive_col = f"{naive_ms:10.1f}" if naive_ms else f"{'-':>10}"
            print(f"{size:>8} {len(face.vertices):>7} {deformers['sum'].nnz:>8} {mode:>10} {ms:10.3f} {naive_col} {ratio}")
        sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
