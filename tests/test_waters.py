"""The Waters geoface face: reader, landmarks, rig, and agreement with geoface's own muscle loop."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from fas_control.errors import FasError
from fas_control.model import Deformer, load_face
from fas_control.model.faces.waters import geoface_triangles, load_waters_face, read_muscles


@pytest.fixture(scope="module")
def waters(waters_dir):
    return load_face(f"waters:{waters_dir}")


def _numbers(path):
    return path.read_text().split()


def test_reader_mirrors_merges_midline_and_winds_outward(waters_dir):
    half = np.array(_numbers(waters_dir / "faceline.dat")[1:], float).reshape(-1, 3)
    face = load_waters_face(waters_dir)
    on_mid = (half[:, 0] == 0).sum()
    assert len(face.vertices) == 2 * len(half) - on_mid
    np.testing.assert_array_equal(face.vertices[: len(half)], half)
    # every vertex has its mirror image in the mesh; no duplicated positions
    mirrored = face.vertices * [-1, 1, 1]
    assert len(np.unique(np.vstack([face.vertices, mirrored]), axis=0)) == len(face.vertices)
    # quads split in two, 1000-marked polygons are one triangle, doubled by the mirror
    idx = np.array(_numbers(waters_dir / "index.dat")[1:], int).reshape(-1, 4)
    n_tri = (idx[:, 0] == 1000).sum()
    assert len(face.faces) == 2 * (n_tri + 2 * (len(idx) - n_tri))
    # outward: normals point toward the viewer (+z) on the front of the face
    tri = face.vertices[face.faces]
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    assert (normals[:, 2] > 0).mean() > 0.9
    # the same triangles as geoface builds (as sets of corner positions)
    ours = {tuple(sorted(map(tuple, t.round(6)))) for t in tri}
    theirs = {tuple(sorted(map(tuple, t.round(6)))) for t in geoface_triangles(waters_dir)}
    assert ours == theirs


def test_muscle_file_names_and_sides(waters_dir):
    muscles = read_muscles(waters_dir / "muscle.dat")
    assert len(muscles) == 18
    for m in muscles:
        head_x = m.params["head"].offset[0]
        if m.name.startswith(("L_", "Left_")):
            assert m.side == "right" and head_x < 0     # sits at -x: the subject's right
        else:
            assert m.name.startswith(("R_", "Right_")) and m.side == "left" and head_x > 0


def test_landmarks_sit_where_their_names_say(waters):
    face, _ = waters
    p = {k: face.vertices[i] for k, i in face.landmarks.items()}
    for side, sign in (("left", 1), ("right", -1)):
        for key in ("brow_inner", "eye_center", "eye_inner_corner", "eye_outer_corner", "cheek", "mouth_corner",
                    "nose_ala", "upper_lid", "lower_lid", "brow_outer", "brow_mid"):
            assert sign * p[f"{key}_{side}"][0] > 0, f"{key}_{side} must be on the subject's {side} (x sign {sign})"
        assert abs(p[f"eye_outer_corner_{side}"][0]) > abs(p[f"eye_inner_corner_{side}"][0])
        assert p[f"upper_lid_{side}"][1] > p[f"lower_lid_{side}"][1]
        assert p[f"brow_mid_{side}"][1] > p[f"upper_lid_{side}"][1] > p[f"cheek_{side}"][1] > p[f"mouth_corner_{side}"][1]
    for key in ("forehead_center", "nose_bridge", "nose_tip", "upper_lip_center", "lower_lip_center", "chin"):
        assert p[key][0] == 0.0
    assert p["forehead_center"][1] > p["nose_bridge"][1] > p["nose_tip"][1] > p["upper_lip_center"][1]
    assert p["upper_lip_center"][1] >= p["lower_lip_center"][1] > p["chin"][1]
    assert p["nose_tip"][2] == face.vertices[:, 2].max()


def test_rig_has_the_papers_muscles(waters):
    face, rig = waters
    d = Deformer(face, rig)
    added = {f"{n}_{s}" for n in ("risorius", "buccinator", "depressor_labii", "mentalis", "orbicularis_orbital",
                                  "procerus") for s in ("left", "right")}
    lids = {f"{n}_{s}" for n in ("eyelid_close", "levator_palpebrae") for s in ("left", "right")}
    assert len(d.muscle_names) == 23 + len(added) + len(lids) and d.muscle_names[0] == "L_Zygomatic_Major"
    assert lids <= set(d.muscle_names)
    assert added <= set(d.muscle_names)   # linear muscles added for the EMFACS AUs (docs/facs.md)
    types = [m.type for m in d.rig.muscles]
    assert types.count("linear") == 18 + len(added) and types.count("sheet") == 2
    assert types.count("sphincter_mouth") == 1 and types.count("sphincter_eye") == 2
    for muscle, (idx, field) in zip(d.rig.muscles, d.unit_displacements()):
        name = muscle.name
        if muscle.type == "eyelid":
            continue   # applied after the linear field (fas_control/model/eyelid.py)
        assert len(idx) > 3 and np.abs(field).max() > 0.05, f"{name} moves nothing"
    assert d.sides["frontalis_sheet_left"] == "left" and d.sides["L_Zygomatic_Major"] == "right"


def _geoface_loop(folder, activations):
    """Independent re-implementation of geoface: per-polygon vertex copies, muscles in file order."""
    tok = (folder / "faceline.dat").read_text().split()
    line = [[float(tok[1 + 3 * i + k]) for k in range(3)] for i in range(int(tok[0]))]
    tok = (folder / "index.dat").read_text().split()
    polygons = []
    for i in range(int(tok[0])):
        p = [int(t) - 1 for t in tok[1 + 4 * i: 5 + 4 * i]]
        halves = [[p[1], p[2], p[3]]] if p[0] == 999 else [[p[0], p[1], p[2]], [p[0], p[2], p[3]]]
        for h in halves:
            poly = [list(line[k]) for k in h]
            polygons.append(poly)
            mirror = [[-v[0], v[1], v[2]] for v in poly]
            polygons.append([mirror[1], mirror[0], mirror[2]])
    tok = (folder / "muscle.dat").read_text().split()
    muscles = []
    for m in range(int(tok[0])):
        b = tok[1 + 11 * m: 12 + 11 * m]
        muscles.append((b[0], [float(x) for x in b[1:4]], [float(x) for x in b[4:7]], *map(float, b[7:10])))
    rest = [[list(v) for v in poly] for poly in polygons]
    for name, head, tail, fs, fe, zone in muscles:
        val = activations.get(name, 0.0)
        thet = math.cos(math.radians(zone))
        va = [head[k] - tail[k] for k in range(3)]
        valen = math.sqrt(sum(c * c for c in va))
        for poly in polygons:
            for vert in poly:
                vb = [vert[k] - tail[k] for k in range(3)]
                vblen = math.sqrt(sum(c * c for c in vb))
                if valen > 0 and vblen > 0:
                    cosa = sum(va[k] * vb[k] for k in range(3)) / (valen * vblen)
                    if cosa >= thet and vblen <= fe:
                        cosv = val * (1.0 - cosa / thet)
                        if fs <= vblen <= fe:
                            newv = math.cos(math.radians((vblen - fs) / (fe - fs) * 90.0))
                            newp = [vb[k] * cosv * newv for k in range(3)]
                        else:
                            newp = [vb[k] * cosv for k in range(3)]
                        for k in range(3):
                            vert[k] += newp[k]
    return np.array(rest).reshape(-1, 3), np.array(polygons).reshape(-1, 3)


def test_sequential_paper_matches_geoface(waters, waters_dir):
    face, rig = waters
    d = Deformer(face, rig, combine="sequential", variant="paper")
    names = d.muscle_names[:18]
    acts = {n: round(0.15 + 0.1 * (i % 7), 2) for i, n in enumerate(names)}
    ours = d.deform(acts)
    rest, theirs = _geoface_loop(waters_dir, acts)
    index = {tuple(v): i for i, v in enumerate(face.vertices.tolist())}
    mapping = np.array([index[tuple(v)] for v in rest.tolist()])
    assert np.abs(theirs - rest).max() > 0.1
    np.testing.assert_allclose(ours[mapping], theirs, rtol=0, atol=1e-12)


@pytest.mark.parametrize("combine", ["sum", "sequential", "average"])
def test_waters_zero_is_rest_and_sum_is_linear(waters, combine):
    face, rig = waters
    d = Deformer(face, rig, combine)
    assert np.array_equal(d.deform({}), face.vertices)
    if combine == "sum":
        rng = np.random.default_rng(4)
        a, b = rng.uniform(0, 1, len(d.muscle_names)), rng.uniform(0, 1, len(d.muscle_names))
        linear = np.array([m.type != "eyelid" for m in d.rig.muscles])   # the eyelid turn is not linear
        a, b = a * linear, b * linear
        np.testing.assert_allclose(d.deform_vector(a + b) - face.vertices,
                                   (d.deform_vector(a) - face.vertices) + (d.deform_vector(b) - face.vertices),
                                   atol=1e-12)


@pytest.mark.parametrize("variant", ["smooth", "paper"])
def test_waters_equivariance_with_rig(waters, variant):
    face, rig = waters
    rot, t, s = Rotation.random(random_state=11).as_matrix(), np.array([1.0, 2.0, -3.0]), 0.4
    moved_face, moved_rig = face.transformed(rot, t, s), rig.transformed(rot, t, s)
    ref, got = Deformer(face, rig, variant=variant), Deformer(moved_face, moved_rig, variant=variant)
    for name in ref.muscle_names + ["jaw"]:
        acts, jaw = ({}, 4.0) if name == "jaw" else ({name: 2.0}, 0.0)
        np.testing.assert_allclose(got.deform(acts, jaw), s * ref.deform(acts, jaw) @ rot.T + t, atol=1e-9)


def test_waters_lids_do_not_cross_and_jaw_corners_hold(waters):
    face, rig = waters
    d = Deformer(face, rig)
    lm = face.landmarks
    for side in ("left", "right"):
        m = next(m for m in d.rig.muscles if m.name == f"orbicularis_oculi_{side}")
        ex = m.params["major_axis"] / np.linalg.norm(m.params["major_axis"])
        ey = np.cross([0, 0, 1.0], ex)
        out = d.deform({m.name: 2.0})
        for lid in (f"upper_lid_{side}", f"lower_lid_{side}"):
            before = (face.vertices[lm[lid]] - m.params["centre"]) @ ey
            after = (out[lm[lid]] - m.params["centre"]) @ ey
            assert np.sign(before) * after >= -1e-12 and abs(after) < abs(before)  # rounding only
    idx, w = d.jaw_weights
    weights = dict(zip(idx.tolist(), w))
    assert lm["mouth_corner_left"] not in weights and lm["mouth_corner_right"] not in weights
    assert weights[lm["chin"]] == 1.0 and lm["upper_lip_center"] not in weights
    opened = d.deform({}, jaw=4.0)
    assert opened[lm["chin"], 1] < face.vertices[lm["chin"], 1]
    assert np.array_equal(opened[lm["mouth_corner_left"]], face.vertices[lm["mouth_corner_left"]])


def test_bad_folder_is_a_clear_error(tmp_path):
    with pytest.raises(FasError, match="geoface folder not found"):
        load_face(f"waters:{tmp_path / 'missing'}")
    (tmp_path / "faceline.dat").write_text("3\n0 0 0\n1 0 0\n")
    (tmp_path / "index.dat").write_text("1\n1 2 3 4\n")
    with pytest.raises(FasError, match="faceline.dat: header says 3"):
        load_face(f"waters:{tmp_path}")
