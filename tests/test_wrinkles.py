"""Wrinkle lines in the shading (render/wrinkles.py): lines across compressed skin, none at rest."""
from __future__ import annotations

import warnings

import numpy as np
import pytest

from fas_control.model import Deformer, load_face
from fas_control.model.face import Face
from fas_control.render.wrinkles import AMPLITUDE, FULL_AT, WAVELENGTH, Wrinkles, add_wrinkles, wrinkle_weights

SPACING = 0.1


def sheet(n: int = 41) -> Face:
    """A flat n x n grid in the x-y plane facing +z, SPACING apart, no landmarks (it all wrinkles)."""
    x, y = np.meshgrid(np.arange(n) * SPACING, np.arange(n) * SPACING)
    vertices = np.column_stack([x.ravel(), y.ravel(), np.zeros(n * n)])
    i = np.arange(n - 1)
    a = (i[None, :] + n * i[:, None]).ravel()
    faces = np.vstack([np.column_stack([a, a + 1, a + n]), np.column_stack([a + 1, a + n + 1, a + n])])
    return Face("sheet", vertices, faces)


def inner(face: Face, w: Wrinkles, margin: float = 0.3) -> np.ndarray:
    """Rows of w.index away from the sheet's border."""
    p = face.vertices[w.index]
    hi = p[:, :2].max(axis=0)
    return np.flatnonzero(np.all((p[:, :2] > margin) & (p[:, :2] < hi - margin), axis=1))


def test_a_squeeze_up_the_face_draws_lines_across_it_at_the_wavelength():
    face = sheet()
    w = Wrinkles(face, centre=(2.0, 2.0, -20.0))
    assert w.amplitude == pytest.approx(AMPLITUDE)
    squeezed = face.vertices * [1.0, 1.0 - 1.5 * FULL_AT, 1.0]       # compressed well past FULL_AT in y
    off = w.offsets(squeezed)
    rows = inner(face, w)
    height = face.vertices[w.index[rows], 1] - 2.0                    # the phase runs from the centre's height
    expected = np.sin(2.0 * np.pi * height / WAVELENGTH)
    clear = np.abs(expected) > 0.3                                       # lines at constant height
    assert np.mean(np.sign(off[rows, 1][clear]) == np.sign(expected[clear])) > 0.98
    assert np.abs(off[rows, 1]).max() == pytest.approx(AMPLITUDE, rel=0.1)
    assert np.abs(off[rows, 0]).max() < 0.2 * AMPLITUDE and np.abs(off[rows, 2]).max() == 0.0


def test_no_lines_at_rest_under_a_rigid_move_or_a_stretch():
    face = sheet()
    w = Wrinkles(face, centre=(2.0, 2.0, -20.0))
    assert not np.any(w.offsets(face.vertices))
    turn = np.array([[0.8, -0.6, 0.0], [0.6, 0.8, 0.0], [0.0, 0.0, 1.0]])
    assert np.abs(w.offsets(face.vertices @ turn.T + [3.0, -1.0, 2.0])).max() < 1e-12
    assert not np.any(w.offsets(face.vertices * [1.3, 1.2, 1.0]))


def test_the_offsets_add_to_unnormalised_normals_in_proportion():
    normals = np.array([[0.0, 0.0, 2.0], [0.0, 0.0, 1.0], [0.0, 0.0, 4.0]], np.float32)
    add_wrinkles(normals, np.array([0, 2]), np.array([[0.5, 0.0, 0.0], [0.0, -0.25, 0.0]], np.float32))
    assert normals.tolist() == [[1.0, 0.0, 2.0], [0.0, 0.0, 1.0], [0.0, -1.0, 4.0]]


@pytest.fixture(scope="module")
def default_30k():
    return load_face("default", resolution=30000)


def test_lines_only_where_skin_forms_them_on_the_default_face(default_30k):
    face, _ = default_30k
    zone = wrinkle_weights(face)
    lm = face.landmarks
    assert zone[lm["forehead_center"]] == 1.0 and zone[lm["nose_bridge"]] == 1.0
    assert zone[lm["cheek_left"]] == 0.0 and zone[lm["mouth_corner_left"]] == 0.0 and zone[lm["chin"]] == 0.0
    w = Wrinkles(face)
    hair = face.part_vertices("hair")
    assert not np.isin(hair, w.index).any()


def test_frowning_lines_the_skin_between_the_brows(default_30k):
    face, rig = default_30k
    d = Deformer(face, rig)
    w = Wrinkles(face)
    assert w.amplitude == pytest.approx(AMPLITUDE)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        frown = d.deform({"corrugator_left": 1.0, "corrugator_right": 1.0})
    off = np.linalg.norm(w.offsets(frown), axis=1)
    lined = face.vertices[w.index[off > 0.3 * AMPLITUDE]]
    assert len(lined) > 20
    glabella = face.vertices[face.landmarks["nose_bridge"]] + [0.0, 0.8, 0.0]
    assert np.median(np.linalg.norm(lined - glabella, axis=1)) < 1.2


def test_a_coarse_mesh_draws_no_lines():
    face, _ = load_face("default", resolution=3000)
    w = Wrinkles(face)
    assert w.amplitude == 0.0 and not np.any(w.offsets(face.vertices * 0.5))


@pytest.mark.render
def test_the_renderer_draws_the_lines_only_on_a_compressed_face(default_30k):
    from fas_control.render import Renderer

    face, rig = default_30k
    d = Deformer(face, rig)
    frown = d.deform({"corrugator_left": 1.0, "corrugator_right": 1.0})
    images = {}
    for wrinkles in (True, False):
        with Renderer(face, 200, 200, wrinkles=wrinkles, moving=False) as r:
            images[wrinkles] = (r.render(), r.render(frown))
    rest = np.abs(images[True][0].astype(int) - images[False][0].astype(int)).sum(axis=2)
    assert (rest > 3).sum() <= 5                                          # at rest: no lines (llvmpipe: +-1 noise)
    diff = np.abs(images[True][1].astype(int) - images[False][1].astype(int)).sum(axis=2)
    rows, cols = np.nonzero(diff > 12)
    assert len(rows) > 20
    assert abs(np.median(cols) - 100) < 20 and np.median(rows) < 100       # between the brows, above the middle


def test_the_cheek_raiser_lines_the_eye_corners(default_30k):
    """AU6 (orbicularis oculi, orbital part, at 1.5): crow's feet beside each outer eye corner."""
    face, rig = default_30k
    d = Deformer(face, rig)
    w = Wrinkles(face)
    squint = d.deform({"orbicularis_orbital_left": 1.5, "orbicularis_orbital_right": 1.5,
                       "orbicularis_oculi_left": 0.4, "orbicularis_oculi_right": 0.4})
    off = np.linalg.norm(w.offsets(squint), axis=1)
    for side, sign in (("left", 1.0), ("right", -1.0)):
        corner = face.vertices[face.landmarks[f"eye_outer_corner_{side}"]]
        near = np.linalg.norm(face.vertices[w.index] - corner, axis=1) < 1.5
        outside = sign * (face.vertices[w.index, 0] - corner[0]) > 0.1
        assert off[near & outside].max() > 0.5 * AMPLITUDE
