"""Rigid parts: muscles never move the teeth or the tongue; the jaw carries the lower teeth and the
tongue with weight 1 and never moves the upper teeth; faces without those parts work unchanged."""
from __future__ import annotations

import numpy as np
import pytest

from fas_control.model import Deformer, Face, load_face
from fas_control.model.deformer import COMBINE_MODES, part_vertices

RESOLUTION = 3000


def _box(centre, size, start):
    """A closed box mesh (8 vertices, 12 triangles) with vertex numbers from `start`."""
    c = np.asarray(centre, float)
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float) * size / 2 + c
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    tris = [(a, b, c_) for a, b, c_, d in quads] + [(a, c_, d) for a, b, c_, d in quads]
    return corners, np.array(tris) + start


def face_with_parts(cls=Face):
    skin, rig = load_face("default", resolution=RESOLUTION)
    vertices, faces, parts = [skin.vertices], [skin.faces], dict(skin.parts)
    n, m = len(skin.vertices), len(skin.faces)
    lm = skin.vertices[skin.landmarks["upper_lip_center"]]
    for name, offset in (("teeth_upper", [0, 0.15, -0.5]), ("teeth_lower", [0, -0.35, -0.5]),
                         ("tongue", [0, -0.5, -1.2])):
        v, f = _box(lm + offset, np.array([2.0, 0.3, 0.4]), n)
        vertices.append(v), faces.append(f)
        parts[name] = np.arange(m, m + len(f))
        n, m = n + len(v), m + len(f)
    face = cls("with_parts", np.vstack(vertices), np.vstack(faces), skin.landmarks, parts)
    return skin, face, rig


class FaceWithPartVertices(Face):
    """A face that names its part vertices itself (the face-geometry branch's API)."""

    def part_vertices(self, name):
        return np.unique(self.faces[self.parts[name]])


@pytest.fixture(scope="module")
def faces():
    return face_with_parts()


ALL_ON = 1.0


@pytest.mark.parametrize("combine", COMBINE_MODES)
def test_muscles_never_move_rigid_parts(faces, combine):
    skin, face, rig = faces
    d = Deformer(face, rig, combine)
    out = d.deform({name: ALL_ON for name in d.muscle_names})
    for name in ("teeth_upper", "teeth_lower", "tongue"):
        idx = part_vertices(face, name)
        assert len(idx) == 8
        np.testing.assert_array_equal(out[idx], face.vertices[idx])
    # the skin itself moves exactly as on the face without parts
    np.testing.assert_allclose(out[: len(skin.vertices)], Deformer(skin, rig, combine).deform(
        {name: ALL_ON for name in d.muscle_names}), atol=1e-12)


@pytest.mark.parametrize("cls", [Face, FaceWithPartVertices])
def test_jaw_carries_lower_teeth_and_tongue_rigidly_never_upper_teeth(cls):
    skin, face, rig = face_with_parts(cls)
    d = Deformer(face, rig)
    out = d.deform({"orbicularis_oris": 1.0}, jaw=3.0)
    upper = part_vertices(face, "teeth_upper")
    np.testing.assert_array_equal(out[upper], face.vertices[upper])
    j = d.rig.jaw
    from fas_control.model.jaw import rotation_matrix
    rot = rotation_matrix(j.axis, 3.0 * j.degrees_per_unit)
    for name in ("teeth_lower", "tongue"):
        idx = part_vertices(face, name)
        expected = (face.vertices[idx] - j.pivot) @ rot.T + j.pivot   # weight 1, no muscle on them
        np.testing.assert_allclose(out[idx], expected, atol=1e-12)
        assert np.abs(out[idx] - face.vertices[idx]).max() > 0.3
    index, weight = d.jaw_weights
    assert not np.isin(upper, index).any()


def test_faces_without_parts_are_unchanged():
    skin, rig = load_face("default", resolution=RESOLUTION)
    assert len(part_vertices(skin, "teeth_lower")) == 0
    d = Deformer(skin, rig)
    out = d.deform({"zygomatic_major_left": 1.0}, jaw=2.0)
    assert np.abs(out - skin.vertices).max() > 0.1
