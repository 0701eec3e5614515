"""Crease diagnosis for the linear muscles: python bench/cheeks_where.py RES CASE [CASE ...]

Per case: the worst edges (as /work/crease_where.py) and, at each, every active muscle's share
(the crease it makes alone at its activation) and, for linear muscles, its cone coordinate t and
fall-off coordinate tau there (blend bands: |t| < w, |tau - 1| < e)."""
import sys, warnings
import numpy as np
sys.path.insert(0, "bench")
import mesh_health as mh
from fas_control.model.health import HealthCheck, _normals
from fas_control.model import Deformer, load_face
from fas_control.model import muscles as mm
from fas_control.facs.emotions import load_emotions
from fas_control.facs.resolve import Resolver
from fas_control.paths import config_path

res = int(sys.argv[1]); want = sys.argv[2:]
nshow = 3
face, rig = load_face("default", resolution=res)
d = Deformer(face, rig, variant="smooth")
lib, _ = mh.library_for("default", d.muscle_names)
with warnings.catch_warnings():
    warnings.simplefilter("ignore"); emo = load_emotions(config_path("emotions.toml"), lib)
r = Resolver(lib, d.muscle_names, d.sides, emo)
hc = HealthCheck(face, up=d.rig.jaw.up, forward=d.rig.jaw.forward)
part_of = np.full(len(face.faces), "?", object)
for name, idx in face.parts.items():
    part_of[np.asarray(idx)] = name
lm = {k: face.vertices[v] for k, v in face.landmarks.items()}


def crease(v):
    n, _ = _normals(v, hc.faces)
    return hc._dihedral(n) - hc.rest_dihedral


def coords(m, p):
    P = m.params
    v = p - np.asarray(P["tail"]); ax = np.asarray(P["head"]) - np.asarray(P["tail"])
    rr = np.linalg.norm(v); cz = np.cos(np.radians(P["zone"]))
    cm = v @ ax / (rr * np.linalg.norm(ax))
    return (cm - cz) / (1 - cz), (rr - P["fall_start"]) / (P["fall_end"] - P["fall_start"]), rr


for label, st in mh.cases(lib, emo, 12, 1):
    if want and label not in want:
        continue
    a, jaw = r.resolve_array(st)
    ch = crease(d.deform_vector(a, jaw))
    print(f"{label}: worst {ch.max():.1f}, n>15 {(ch > 15).sum()}, jaw {jaw:.2f}")
    alone = {}
    for i in np.flatnonzero(a):
        b = np.zeros_like(a); b[i] = a[i]
        alone[i] = crease(d.deform_vector(b, 0.0))
    if jaw:
        alone[-1] = crease(d.deform_vector(np.zeros_like(a), jaw))
    seen = []
    for e in np.argsort(-ch):
        if ch[e] < 15 or len(seen) >= nshow:
            break
        f0, f1 = hc.pairs[e]
        c = face.vertices[np.intersect1d(hc.faces[f0], hc.faces[f1])].mean(0)
        if any(np.linalg.norm(c - s) < 0.15 for s in seen):
            continue
        seen.append(c)
        near = min(lm, key=lambda k: np.linalg.norm(lm[k] - c))
        print(f"  {ch[e]:.1f} {part_of[f0]}/{part_of[f1]} at ({c[0]:+.2f},{c[1]:+.2f},{c[2]:+.2f}) near {near}")
        for i, cr in alone.items():
            if i == -1:
                print(f"      jaw {jaw:.2f}: {cr[e]:+.1f}"); continue
            m = d.rig.muscles[i]
            s = f"      {m.name} {a[i]:.2f}: {cr[e]:+.1f}"
            if m.type == "linear":
                t, tau, rr = coords(m, c)
                s += f"  t={t:+.2f} tau={tau:.2f} r={rr:.2f} margin={m.margin}"
            print(s)
