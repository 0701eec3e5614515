"""Rigid parts: muscles never move the teeth or the tongue; the jaw carries the lower teeth and the
tongue with weight 1 and never moves the upper teeth; faces without those parts work unchanged."""
from __future__ import annotations

import numpy as np
import pytest

from fas_control.model import Deformer, Face, load_face
from fas_control.model.deformer import COMBINE_MODES, part_vertices, rigid_vertices
from fas_control.model.jaw import rotation_matrix

RESOLUTION = 3000
RIGID = ("teeth_upper", "teeth_lower", "tongue")


@pytest.fixture(scope="module")
def head():
    face, rig = load_face("default", resolution=RESOLUTION)
    for name in RIGID:
        assert len(part_vertices(face, name)) > 0, f"the default head has no {name}"
    return face, rig


def _without_parts(face, names):
    """The same mesh with the named parts forgotten (their vertices then count as skin)."""
    parts = {k: v for k, v in face.parts.items() if k not in names}
    return Face(face.name, face.vertices, face.faces, face.landmarks, parts, face.source_dir,
                getattr(face, "eyeballs", {}))


@pytest.mark.parametrize("combine", COMBINE_MODES)
def test_muscles_never_move_rigid_parts(head, combine):
    face, rig = head
    d = Deformer(face, rig, combine)
    out = d.deform({name: 1.0 for name in d.muscle_names})
    for name in RIGID:
        idx = part_vertices(face, name)
        np.testing.assert_array_equal(out[idx], face.vertices[idx])
    assert np.abs(out - face.vertices).max() > 0.3


def test_jaw_carries_lower_teeth_and_tongue_rigidly_never_upper_teeth(head):
    face, rig = head
    d = Deformer(face, rig)
    out = d.deform({"orbicularis_oris": 1.0}, jaw=3.0)
    upper = part_vertices(face, "teeth_upper")
    np.testing.assert_array_equal(out[upper], face.vertices[upper])
    j = d.rig.jaw
    rot = rotation_matrix(j.axis, 3.0 * j.degrees_per_unit)
    for name in ("teeth_lower", "tongue"):
        idx = part_vertices(face, name)
        expected = (face.vertices[idx] - j.pivot) @ rot.T + j.pivot   # weight 1, no muscle on them
        np.testing.assert_allclose(out[idx], expected, atol=1e-12)
        assert np.abs(out[idx] - face.vertices[idx]).max() > 0.3
    index, _ = d.jaw_weights
    assert not np.isin(upper, index).any()


def test_the_part_rule_and_not_the_geometry_keeps_the_teeth_still(head):
    """Forget the parts and the same vertices move with the muscles: the rule is what holds them."""
    face, rig = head
    plain = _without_parts(face, RIGID)
    assert len(rigid_vertices(plain)) == 0
    acts = {"orbicularis_oris": 1.6}
    teeth = part_vertices(face, "teeth_upper")
    moved = Deformer(plain, rig).deform(acts)
    assert np.abs(moved[teeth] - face.vertices[teeth]).max() > 1e-3
    np.testing.assert_array_equal(Deformer(face, rig).deform(acts)[teeth], face.vertices[teeth])


def test_faces_without_parts_work(waters_dir):
    face, rig = load_face(f"waters:{waters_dir}")
    assert len(rigid_vertices(face)) == 0
    out = Deformer(face, rig).deform({"eyelid_close_left": 1.0}, jaw=2.0)
    assert np.abs(out - face.vertices).max() > 0.1
