"""Worst new crease / flips / crossings of chosen cases at chosen resolutions (smooth variant, default face):
python bench/cheeks_cases.py 8000,30000 CASE [CASE ...]"""
import sys, warnings
import numpy as np
sys.path.insert(0, "bench")
import mesh_health as mh
from fas_control.model.health import HealthCheck
from fas_control.model import Deformer, load_face
from fas_control.facs.emotions import load_emotions
from fas_control.facs.resolve import Resolver
from fas_control.paths import config_path

ress = [int(x) for x in sys.argv[1].split(",")]; want = sys.argv[2:]
rows = {}
SHOW = ("mouth_corner_left", "nose_ala_left", "nose_tip", "upper_lip_center", "lower_lip_center", "cheek_left")
for res in ress:
    face, rig = load_face("default", resolution=res)
    d = Deformer(face, rig, variant="smooth")
    lib, _ = mh.library_for("default", d.muscle_names)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore"); emo = load_emotions(config_path("emotions.toml"), lib)
    r = Resolver(lib, d.muscle_names, d.sides, emo)
    hc = HealthCheck(face, up=d.rig.jaw.up, forward=d.rig.jaw.forward)
    for label, st in mh.cases(lib, emo, 12, 1):
        if want and label not in want:
            continue
        v = d.deform_vector(*r.resolve_array(st))
        h = hc.check(v)
        mv = {k: v[i] - face.vertices[i] for k, i in face.landmarks.items()}
        h.moved = " ".join(f"{k[:8]}{[round(float(x), 2) for x in mv[k]]}" for k in SHOW if np.linalg.norm(mv[k]) > 0.02)
        rows.setdefault(label, []).append(h)
for label, hs in rows.items():
    print(f"{label:10s} " + " | ".join(f"{h.crease:5.1f} f{h.flipped} x{h.crossings}" for h in hs) + "   " + hs[-1].moved)
