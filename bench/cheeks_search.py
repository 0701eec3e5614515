"""Random search of one linear muscle pair's parameters for the least crease of some cases (a tuning aid):
python bench/cheeks_search.py PREFIX N CASE [CASE ...]  (prints the best parameter sets found)"""
import sys, warnings, dataclasses
import numpy as np
sys.path.insert(0, "bench")
import mesh_health as mh
from fas_control.model.health import HealthCheck
from fas_control.model import Deformer, load_face
from fas_control.model import muscles as mm
from fas_control.facs.emotions import load_emotions
from fas_control.facs.resolve import Resolver
from fas_control.paths import config_path

prefix, n = sys.argv[1], int(sys.argv[2]); want = sys.argv[3:]
setups = []
for res in (8000, 30000):
    face, rig = load_face("default", resolution=res)
    d = Deformer(face, rig, variant="smooth", combine="sum")
    lib, _ = mh.library_for("default", d.muscle_names)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore"); emo = load_emotions(config_path("emotions.toml"), lib)
    r = Resolver(lib, d.muscle_names, d.sides, emo)
    hc = HealthCheck(face, up=d.rig.jaw.up, forward=d.rig.jaw.forward)
    idx = [i for i, m in enumerate(d.rig.muscles) if m.name.startswith(prefix)]
    cs = [(lab, r.resolve_array(st)) for lab, st in mh.cases(lib, emo, 12, 1) if lab in want]
    setups.append((face, d, hc, idx, cs))
m0 = {i: setups[0][1].rig.muscles[i] for i in setups[0][3]}
rng = np.random.default_rng(int(__import__("os").environ.get("SEED", 0)))


def evaluate(change):
    worst, moved = [], None
    for face, d, hc, idx, cs in setups:
        for lab, (a, jaw) in cs:
            v = d.deform_vector(a, jaw)
            for i in idx:
                m = d.rig.muscles[i]
                p = dict(m.params); margin = m.margin
                old = mm.linear(d.rest, **p, a=a[i], variant="smooth", margin=margin)
                p, margin = change(m, p, margin)
                g = p.pop("_gain", 1.0)
                new = mm.linear(d.rest, **p, a=a[i] * g, variant="smooth", margin=margin)
                rig_ = d._rigid
                dd = new - old; dd[rig_] = 0
                v = v + dd
            h = hc.check(v)
            worst.append(h.crease + 100 * h.flipped + 100 * h.crossings)
            if moved is None:
                moved = {k: np.round(v[j] - face.vertices[j], 2) for k, j in face.landmarks.items()}
    return worst, moved


def show(moved, keys=("nose_tip", "nose_ala_left", "upper_lip_center", "mouth_corner_left", "cheek_left")):
    return " ".join(f"{k[:9]}{list(map(float, moved[k]))}" for k in keys)


base, mv = evaluate(lambda m, p, mg: (p, mg))
print("base", np.round(base, 1), show(mv))
results = []
for k in range(n):
    dz = rng.uniform(-1.6, 1.0); dy = rng.uniform(-0.8, 0.8); dx = rng.uniform(-0.4, 0.4)
    fs = rng.uniform(0.1, 3.0); span = rng.uniform(1.5, 5.0); zone = rng.uniform(22, 42)
    mg = rng.choice([0.1, 0.3, 0.5, 0.7]); gain = rng.uniform(0.7, 1.3)
    def change(m, p, margin, dz=dz, dy=dy, dx=dx, fs=fs, span=span, zone=zone, mg=mg, gain=gain):
        s = 1.0 if m.side == "left" else -1.0
        p["tail"] = np.asarray(p["tail"]) + [s * dx, dy, dz]
        p.update(fall_start=fs, fall_end=fs + span, zone=zone, _gain=gain)
        return p, mg
    w, mv = evaluate(change)
    spec = [x for x in __import__("os").environ.get("NEED", "").split(",") if x]
    need = {k: float(v) for k, v in (x.split("=") for x in spec if "=" in x)}
    floor = {k: float(v) for k, v in (x.split(">") for x in spec if ">" in x)}
    def comp(k):
        lab, ax = k.split(".")
        return float(mv[lab]["xyz".index(ax)])
    pen = sum(100 * (max(0.0, v - comp(k)) if v > 0 else max(0.0, comp(k) - v)) for k, v in need.items())
    pen += sum(100 * max(0.0, v - comp(k)) for k, v in floor.items())
    results.append((max(w) + pen, w, dict(dx=dx, dy=dy, dz=dz, fs=fs, fe=fs + span, zone=zone, margin=mg, gain=gain), mv))
results.sort(key=lambda t: t[0])
for s, w, prm, mv in results[:8]:
    print(np.round(w, 1), {k: round(float(v), 2) for k, v in prm.items()}, show(mv))
