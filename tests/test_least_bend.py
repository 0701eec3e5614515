"""The least-bend extension (fas_control/model/bend.py) and the jaw's use of it below the floor
(jaw.least_bend_levers): exact on rigid motions, in the turn's plane, and no crease under the chin."""
from __future__ import annotations

import numpy as np

from fas_control.model import Deformer, load_face
from fas_control.model.bend import bend_angles, bend_jacobian, diamonds, least_bend
from fas_control.model.health import HealthCheck
from fas_control.model.jaw import rotation_matrix


def _sheet(n=9, bulge=0.0):
    """An n x n grid over [0, 1]^2, z = bulge * (x - 0.5)^2 (a curved sheet when bulge != 0)."""
    xs = np.linspace(0, 1, n)
    xx, yy = np.meshgrid(xs, xs, indexing="ij")
    v = np.column_stack([xx.ravel(), yy.ravel(), bulge * (xx.ravel() - 0.5) ** 2])
    i, j = np.meshgrid(np.arange(n - 1), np.arange(n - 1), indexing="ij")
    a = (i * n + j).ravel()
    f = np.vstack([np.column_stack([a, a + n, a + n + 1]), np.column_stack([a, a + n + 1, a + 1])])
    return v, f


def test_bend_angles_and_their_derivative():
    v, f = _sheet(5, bulge=1.0)
    quads = diamonds(f)
    assert len(quads) == 3 * 16 - 2 * 4                                     # interior edges of a 4x4 quad grid
    flat = bend_angles(_sheet(5)[0][quads])
    assert np.abs(flat).max() < 1e-12
    jac, weight = bend_jacobian(v, f)
    step = np.random.default_rng(3).normal(size=v.shape) * 1e-5
    exact = bend_angles((v + step)[quads]) - bend_angles(v[quads])
    assert np.allclose(jac @ step.ravel(), exact, rtol=1e-2, atol=1e-8)    # the linearisation it minimises
    assert (weight > 0).all()


def test_a_shift_extends_as_itself_and_a_hinge_bends_evenly():
    v, f = _sheet(9, bulge=0.8)
    free = (v[:, 0] > 0.2) & (v[:, 0] < 0.8)
    shift = np.tile([0.1, -0.2, 0.05], (len(v), 1))
    (solved,) = least_bend(v, f, free, [shift])
    assert np.allclose(solved, shift[free], atol=1e-8)                      # costs nothing: stays a shift
    flat, f = _sheet(11)
    lift = np.zeros_like(flat)
    lift[flat[:, 0] > 0.85, 2] = 0.3 * (flat[flat[:, 0] > 0.85, 0] - 0.5)   # one end tilts up, the other stays
    free = (flat[:, 0] > 0.15) & (flat[:, 0] <= 0.85)
    (solved,) = least_bend(flat, f, free, [lift])
    moved = flat.copy()
    moved[free] += solved
    moved[~free] += lift[~free]
    bends = np.degrees(np.abs(bend_angles(moved[diamonds(f)])))
    abrupt = np.degrees(np.abs(bend_angles((flat + lift)[diamonds(f)])))    # the tilt without an extension
    assert bends.max() < 3.0 and abrupt.max() > 30.0                       # 16.7 degrees over 8 columns: 2.1 each


def test_the_plane_holds_the_free_vertices():
    v, f = _sheet(9, bulge=0.8)
    free = (v[:, 0] > 0.2) & (v[:, 0] < 0.8)
    field = np.zeros_like(v)
    field[v[:, 0] <= 0.2] = [0.0, 0.1, 0.2]
    plane = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])                 # y and z only
    (solved,) = least_bend(v, f, free, [field], plane)
    assert np.abs(solved[:, 0]).max() == 0.0 and np.abs(solved).max() > 0.01


def test_no_crease_under_the_chin_when_the_jaw_opens_wide():
    """AU27's jaw (4.0) on the default face at 8k: below the floor the weight's fade alone creased
    the skin 20.6 degrees under the chin; the least-bend extension keeps it under 15 (smooth variant;
    the paper variant keeps the fade)."""
    face, rig = load_face("default", resolution=8000)
    smooth_deformer = Deformer(face, rig, variant="smooth")
    jaw = smooth_deformer.rig.jaw  # aligned: points as arrays
    up = np.asarray(jaw.up) / np.linalg.norm(jaw.up)
    above = np.flatnonzero(face.vertices[face.faces].mean(axis=1) @ up > jaw.floor @ up)
    check = HealthCheck(face, up=jaw.up, forward=jaw.forward, skip_faces=above)
    smooth = check.check(smooth_deformer.deform({}, 4.0))
    faded = check.check(Deformer(face, rig, variant="paper").deform({}, 4.0))
    assert smooth.flipped == 0 and smooth.crease < 15.0, smooth
    assert faded.crease > 18.0, faded                                      # what it was without it


def test_the_jaw_proper_turns_as_before():
    """Only vertices below the floor get the correction; above it the jaw is eq 17-19's weighted turn."""
    face, rig = load_face("default", resolution=5000)
    d = Deformer(face, rig, variant="smooth")
    jaw = d.rig.jaw
    positions, corrections = d._jaw_levers
    index, weight = d.jaw_weights
    up = np.asarray(jaw.up) / np.linalg.norm(jaw.up)
    assert len(positions) and (face.vertices[index[positions]] @ up < jaw.floor @ up).all()
    assert corrections.shape == (2, 3, len(positions))
    moved = d.deform({}, 4.0)
    proper = np.setdiff1d(np.arange(len(index)), positions)
    turn = rotation_matrix(jaw.axis, 4.0 * jaw.degrees_per_unit) - np.eye(3)
    p = face.vertices[index[proper]]
    expect = p + weight[proper, None] * ((p - jaw.pivot) @ turn.T)
    assert np.allclose(moved[index[proper]], expect, atol=1e-12)


def test_the_open_jaw_gives_the_lower_lip_less_of_the_sphincters_pull():
    """jaw.sphincter_give g (smooth variant): on the jaw region the mouth sphincter's displacement is
    d (1 - g w jaw / 4); at jaw 0 and off the jaw it is the sphincter's own, and the paper variant
    ignores g. AU24 with the jaw wide open (24+27) kept the lower lip's inner margin folding 17.5
    degrees at 30k; with the give it stays under 15."""
    face, rig = load_face("default", resolution=5000)
    d = Deformer(face, rig, variant="smooth")
    give = d.rig.jaw.sphincter_give
    assert give > 0
    index, weight = d.jaw_weights
    sph = {"orbicularis_oris": 1.66}
    turn = rotation_matrix(d.rig.jaw.axis, 4.0 * d.rig.jaw.degrees_per_unit) - np.eye(3)
    free = np.setdiff1d(np.arange(len(index)), d._jaw_levers[0]) if d._jaw_levers is not None else np.arange(len(index))
    own = d.deform(sph, 0.0) - face.vertices                              # the sphincter alone
    moved = d.deform(sph, 4.0)
    jaw_only = d.deform({}, 4.0)
    p = face.vertices[index[free]] + own[index[free]] * (1.0 - give * weight[free, None])
    expect = jaw_only[index[free]] + (p - face.vertices[index[free]]) + weight[free, None] * (
        (p - face.vertices[index[free]]) @ turn.T)
    assert np.allclose(moved[index[free]], expect, atol=1e-9)
    off = np.setdiff1d(np.arange(len(face.vertices)), index)
    assert np.allclose(moved[off], d.deform(sph, 0.0)[off] + jaw_only[off] - face.vertices[off], atol=1e-12)
    paper = Deformer(face, rig, variant="paper")
    assert paper._give is None
    face30, rig30 = load_face("default", resolution=30000)
    d30 = Deformer(face30, rig30, variant="smooth")
    check = HealthCheck(face30, up=d30.rig.jaw.up, forward=d30.rig.jaw.forward)
    acts = {"orbicularis_oris": 1.66, "mentalis_left": 0.5, "mentalis_right": 0.5}
    assert check.check(d30.deform(acts, 4.0)).crease < 15.0
    d30._give = None                                                      # without the give
    assert check.check(d30.deform(acts, 4.0)).crease > 16.5
