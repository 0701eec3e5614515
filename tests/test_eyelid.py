"""The eyelid mechanism on the default face: closure meets the lower lid between the corners, never
past them and never crossing; raising lifts the lid; no triangle flips; the same in every mode."""
from __future__ import annotations

import textwrap

import numpy as np
import pytest

from fas_control.errors import ConfigError, FasError
from fas_control.model import Deformer, load_face, parse_rig
from fas_control.model import eyelid as el
from fas_control.model.deformer import COMBINE_MODES
from fas_control.model.health import HealthCheck

RESOLUTION = 6000
BOTH_CLOSED = {"eyelid_close_left": 1.0, "eyelid_close_right": 1.0}


@pytest.fixture(scope="module")
def setup():
    face, rig = load_face("default", resolution=RESOLUTION)
    deformers = {c: Deformer(face, rig, c) for c in COMBINE_MODES}
    return face, deformers, HealthCheck(face)


def _fields(d):
    return {f.name: f for _, f in d._eyelids}


def _distance_to_polyline(points, line):
    """Distance of each point to the polyline through `line` (rows in order)."""
    a, b = line[:-1], line[1:]
    ab = b - a
    t = np.clip(np.einsum("pij,ij->pi", points[:, None] - a[None], ab) / np.einsum("ij,ij->i", ab, ab), 0, 1)
    foot = a[None] + t[..., None] * ab[None]
    return np.linalg.norm(points[:, None] - foot, axis=2).min(axis=1)


def test_full_closure_meets_the_lower_margin_between_the_corners(setup):
    face, deformers, check = setup
    d = deformers["sum"]
    out = d.deform(BOTH_CLOSED)
    for name in ("eyelid_close_left", "eyelid_close_right"):
        f = _fields(d)[name]
        inner = f.upper[1:-1]                                  # the margin between the corners
        gap = _distance_to_polyline(out[inner], out[f.lower])
        width = np.linalg.norm(d.rest[f.upper[0]] - d.rest[f.upper[-1]])
        assert gap.max() < 1e-9 * width, "the upper margin must land on the lower margin"
        rest_gap = _distance_to_polyline(d.rest[inner], d.rest[f.lower])
        assert rest_gap.max() > 0.2 * width                    # the eye was open
        # corners and the lower lid do not move
        np.testing.assert_array_equal(out[[f.upper[0], f.upper[-1]]], d.rest[[f.upper[0], f.upper[-1]]])
        np.testing.assert_array_equal(out[f.lower], d.rest[f.lower])
    assert check.check(out).flipped == 0
    assert check.check(out).crossings == 0


@pytest.mark.parametrize("a", [0.25, 0.5, 0.75, 1.0, 1.5, 2.0])
def test_partial_closure_never_crosses_or_flips(setup, a):
    face, deformers, check = setup
    out = deformers["sum"].deform({"eyelid_close_left": a, "eyelid_close_right": a})
    health = check.check(out)
    assert health.flipped == 0 and health.crossings == 0
    f = _fields(deformers["sum"])["eyelid_close_left"]
    moved = np.linalg.norm(out[f.upper] - face.vertices[f.upper], axis=1).max()
    assert moved > 0.1
    if a >= 1.0:  # closure saturates at 1: more activation does nothing more
        np.testing.assert_allclose(out, deformers["sum"].deform(BOTH_CLOSED), atol=1e-12)


def test_closure_after_a_squint_still_meets_and_never_crosses(setup):
    face, deformers, check = setup
    d = deformers["sum"]
    out = d.deform({"orbicularis_oculi_left": 1.0, "eyelid_close_left": 1.0})
    f = _fields(d)["eyelid_close_left"]
    gap = _distance_to_polyline(out[f.upper[1:-1]], out[f.lower])
    assert gap.max() < 1e-3
    health = check.check(out)
    assert health.flipped == 0 and health.crossings == 0


def test_raise_lifts_the_upper_lid_without_folds(setup):
    face, deformers, check = setup
    d = deformers["sum"]
    f = _fields(d)["levator_palpebrae_left"]
    mid = f.upper[len(f.upper) // 2]
    lifts = []
    for a in (0.5, 1.0, 2.0):
        out = d.deform({"levator_palpebrae_left": a})
        lifts.append(out[mid, 1] - face.vertices[mid, 1])
        assert check.check(out).flipped == 0
        np.testing.assert_array_equal(out[f.lower], face.vertices[f.lower])
    assert 0 < lifts[0] < lifts[1] <= lifts[2]


def test_every_combine_mode_gives_the_same_lids(setup):
    face, deformers, check = setup
    acts = {"eyelid_close_left": 0.6, "levator_palpebrae_right": 1.0}
    ref = deformers["sum"].deform(acts)
    for combine in ("sequential", "average"):
        np.testing.assert_allclose(deformers[combine].deform(acts), ref, atol=1e-12)


def test_lids_move_only_lid_vertices_and_zero_is_rest(setup):
    face, deformers, _ = setup
    d = deformers["sum"]
    np.testing.assert_array_equal(d.deform({"eyelid_close_left": 0.0}), face.vertices)
    out = d.deform({"eyelid_close_left": 1.0})
    moved = np.flatnonzero(np.any(out != face.vertices, axis=1))
    f = _fields(d)["eyelid_close_left"]
    assert set(moved) <= set(f.index)
    assert np.all(face.vertices[moved, 0] > 0)                # the subject's left eye only


def test_eyelid_fields_are_linear_free_in_the_basis(setup):
    """Eyelids are not in the sparse basis (sum stays a linear basis of the other muscles)."""
    face, deformers, _ = setup
    d = deformers["sum"]
    lids = [i for i, m in enumerate(d.rig.muscles) if m.type == "eyelid"]
    assert lids and all(len(d._fields[i][0]) == 0 for i in lids)


def test_similarity_equivariance_of_the_lids():
    from scipy.spatial.transform import Rotation
    face, rig = load_face("default", resolution=3000)
    rot, t, s = Rotation.random(random_state=5).as_matrix(), np.array([1.0, -2.0, 3.0]), 1.7
    moved = face.transformed(rot, t, s)
    acts = {"eyelid_close_left": 0.7, "levator_palpebrae_right": 1.0, "orbicularis_oculi_left": 0.4}
    before = Deformer(face, rig).deform(acts)
    after = Deformer(moved, rig).deform(acts)
    np.testing.assert_allclose(after, s * before @ rot.T + t, atol=1e-9)


EYELID = """
name = "lids"
[[muscle]]
name = "lid"
type = "eyelid"
centre = [0.0, 0.0, 0.0]
corners = ["a", "b"]
upper = "u"
lower = "l"
{extra}
"""


@pytest.mark.parametrize("extra, words", [
    ('direction = "shut"', ["direction", "close", "raise"]),
    ("degrees = 90.0", ["degrees", "45"]),
    ("reach = 0.0", ["reach"]),
    ("radius = 1.0", ["radius", "unknown"]),
])
def test_eyelid_fields_are_validated_with_file_and_line(extra, words):
    with pytest.raises(ConfigError) as info:
        parse_rig(textwrap.dedent(EYELID.format(extra=extra)), "lids.toml")
    message = str(info.value)
    assert message.startswith("lids.toml:") and "muscle 'lid'" in message
    for w in words:
        assert w in message


def test_eyelid_on_a_face_without_an_opening_is_one_clear_error():
    from fas_control.model import Face
    xs = np.linspace(-1, 1, 5)
    xx, yy = np.meshgrid(xs, xs)
    v = np.column_stack([xx.ravel(), yy.ravel(), np.zeros(25)])
    i, j = np.meshgrid(np.arange(4), np.arange(4), indexing="ij")
    a = (i * 5 + j).ravel()
    faces = np.vstack([np.column_stack([a, a + 1, a + 6]), np.column_stack([a, a + 6, a + 5])])
    lm = {"a": 10, "b": 14, "u": 17, "l": 7}
    rig = parse_rig(textwrap.dedent(EYELID.format(extra="")), "lids.toml")
    with pytest.raises(FasError) as info:
        Deformer(Face("flat", v, faces, lm), rig)
    assert "lids.toml" in str(info.value) and "'lid'" in str(info.value)


def test_boundary_chain_follows_the_opening():
    face, rig = load_face("default", resolution=3000)
    graph, on_boundary = el.boundary_graph(face.faces, len(face.vertices))
    assert len(on_boundary) > 0
    lm = face.landmarks
    chain = el.boundary_chain(graph, face.vertices, lm["eye_inner_corner_left"], lm["eye_outer_corner_left"],
                              lm["lower_lid_left"])
    assert chain[0] == lm["eye_inner_corner_left"] and chain[-1] == lm["eye_outer_corner_left"]
    assert lm["upper_lid_left"] in chain and lm["lower_lid_left"] not in chain


def test_the_faces_eyeball_comes_first_then_the_rigs_centre():
    """An eyelid turns about the face's eyeball on its side (Face.eyeballs); the rig's `centre`
    serves faces without one; with neither, one clear error."""
    import re
    from pathlib import Path
    from fas_control.model import Face
    face, _ = load_face("default", resolution=3000)
    text = (Path(__file__).resolve().parents[1] / "configs/rigs/default.toml").read_text()
    lid = "[[muscle]]" + next(b for b in text.split("[[muscle]]") if 'name = "eyelid_close_left"' in b)
    centre = face.eyeballs["left"][0]
    exact = re.sub(r"^centre = .*$", f"centre = [{float(centre[0])!r}, {float(centre[1])!r}, {float(centre[2])!r}]",
                   lid, flags=re.M)
    odd = re.sub(r"^centre = .*$", "centre = [0.0, 40.0, 0.0]", lid, flags=re.M)
    none = re.sub(r"^centre = .*\n", "", lid, flags=re.M)
    acts = {"eyelid_close_left": 0.7}
    bare = Face(face.name, face.vertices, face.faces, face.landmarks, face.parts)
    ref = Deformer(bare, parse_rig(exact, "lid.toml")).deform(acts)
    assert np.abs(ref - face.vertices).max() > 0.1
    for rig_text in (odd, none, lid):   # the face's eyeball wins over any rig centre
        np.testing.assert_allclose(Deformer(face, parse_rig(rig_text, "lid.toml")).deform(acts), ref, atol=1e-12)
    np.testing.assert_allclose(Deformer(bare, parse_rig(lid, "lid.toml")).deform(acts), ref, atol=1e-3)
    with pytest.raises(FasError) as info:
        Deformer(bare, parse_rig(none, "lid.toml"))
    assert "centre" in str(info.value) and "eyeball" in str(info.value)
