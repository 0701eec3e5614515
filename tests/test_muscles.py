"""Muscle and jaw equations: hand-computed values, zero/linearity, equivariance, seams, lids, jaw."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from fas_control.model import muscles as mm
from fas_control.model import jaw as jm
from fas_control.model.deformer import muscle_displacement
from fas_control.model.rig import Muscle

VARIANTS = ("smooth", "paper")
X, Y, Z = np.eye(3)


def grid(n=41, half=5.0, z=0.0):
    """Points on a square grid in the z = const plane."""
    u = np.linspace(-half, half, n)
    xx, yy = np.meshgrid(u, u)
    return np.column_stack([xx.ravel(), yy.ravel(), np.full(xx.size, z)])


# Muscle parameter sets in a simple frame, one per type (all lengths in mesh units, unit = 1).
PARAMS = {
    "linear": dict(head=np.array([10.0, 0, 0]), tail=np.zeros(3), fall_start=5.0, fall_end=10.0, zone=60.0),
    "sphincter_mouth": dict(centre=np.zeros(3), major_axis=X, normal=Z, semi_major=4.0, semi_minor=2.0, bulge=10.0),
    "sphincter_eye": dict(centre=np.zeros(3), major_axis=X, normal=Z, semi_major=4.0, semi_minor=2.0, bulge=30.0),
    "sheet": dict(attachment=np.array([[-1.0, 0, 0], [1.0, 0, 0]]), insertion=np.array([[-1.0, -2, 0], [1.0, -2, 0]]),
                  length=4.0, width=2.0, strength=1.0),
}
FUNCS = {"linear": mm.linear, "sphincter_mouth": mm.sphincter_mouth, "sphincter_eye": mm.sphincter_eye,
         "sheet": mm.sheet}


def disp(kind, points, a=1.0, variant="smooth", **over):
    return FUNCS[kind](np.atleast_2d(np.asarray(points, float)), **{**PARAMS[kind], **over}, a=a, variant=variant)


# ------------------------------------------------------------------ hand-computed values
@pytest.mark.parametrize("variant", VARIANTS)
def test_linear_values(variant):
    p_near = np.array([3.0, math.sqrt(7.0), 0.0])          # r = 4 < fs, cos(mu) = 0.75, cos(Z) = 0.5
    p_fall = p_near * 7.5 / 4.0                            # r = 7.5: radial factor cos(45 deg)
    got = disp("linear", [p_near, p_fall, [0, 9, 0], [11, 0, 0], [0, 0, 0]], a=1.5, variant=variant)
    np.testing.assert_allclose(got[0], 1.5 * -0.5 * p_near, atol=1e-12)
    np.testing.assert_allclose(got[1], 1.5 * -0.5 * math.sqrt(0.5) * p_fall, atol=1e-12)
    np.testing.assert_array_equal(got[2:], 0.0)          # outside the cone, beyond fe, at the tail


def _s5(t):
    """The C2 ramp 6t^5 - 15t^4 + 10t^3 on [0, 1] (written out here, independent of the module)."""
    return 6 * t ** 5 - 15 * t ** 4 + 10 * t ** 3


def test_mouth_sphincter_values_smooth():
    got = disp("sphincter_mouth", [[3, 0, 0], [0, 1, 0], [0, -3, 5]], a=0.3, variant="smooth")
    # (3,0): f = 0.25, g = 0.75, d = 3 past ly (1 + m) = 2.2: the paper's pull D = 0.1875; the bulge
    # rises over f in [0, 0.5], so it is half the paper's: 0.5 (1 - fg) / 10.
    np.testing.assert_allclose(got[0], [-0.3 * 0.1875, 0, 0.3 * 0.5 * (1 - 0.1875) / 10], atol=1e-12)
    # (0,1): f = 0.5, g = 0.25, d = 1: the pull ramps in, D = fg S(1 / 2.2), toward c (-y); full bulge.
    D = 0.5 * 0.25 * _s5(1 / 2.2)
    np.testing.assert_allclose(got[1], [0, -0.3 * D, 0.3 * (1 - 0.125) / 10], atol=1e-12)
    np.testing.assert_array_equal(got[2], 0.0)


@pytest.mark.parametrize("variant", ["paper"])
def test_mouth_sphincter_values(variant):
    got = disp("sphincter_mouth", [[3, 0, 0], [0, 1, 0], [0, -3, 5], [4.5, 0, 0]], a=0.3, variant=variant)
    # (3,0): f = 0.25, g = 0.75, D = 0.1875 toward c; z = (1 - fg) / 10.
    np.testing.assert_allclose(got[0], [-0.3 * 0.1875, 0, 0.3 * (1 - 0.1875) / 10], atol=1e-12)
    # (0,1): d < ly so no in-plane pull; f = 0.5, g = 0.25, z = (1 - 0.125) / 10.
    np.testing.assert_allclose(got[1], [0, 0, 0.3 * 0.875 / 10], atol=1e-12)
    np.testing.assert_array_equal(got[2:], 0.0)          # outside the ellipse


def test_eye_sphincter_values_smooth():
    got = disp("sphincter_eye", [[1, 1, 0], [0, 3, 0]], a=0.4, variant="smooth")
    # (1,1): rho = sqrt(5) / 4, on the C2 taper: t = (1 - rho) / 0.8, w = 6t^5 - 15t^4 + 10t^3;
    # D = 0.25 and |y|/2 = 0.5 lie within 3:1, so the soft minimum is min - (1/4) h^2 k (p + q)
    # with k = 0.5, h = (0.375 - 0.25) / 0.375.
    t = (1.0 - np.sqrt(5.0) / 4.0) / 0.8
    w = 6 * t ** 5 - 15 * t ** 4 + 10 * t ** 3
    h = (0.375 - 0.25) / 0.375
    step = 0.25 - 0.25 * h * h * 0.375
    np.testing.assert_allclose(got[0], [0, -0.4 * step * w, 0.4 * 0.75 / 30 * w], atol=1e-12)
    np.testing.assert_array_equal(got[1], 0.0)
    far = disp("sphincter_eye", [[0.5, 0.3, 0]], a=1.0, variant="smooth")  # D = 0.2275 vs 0.15: not 3:1
    assert far[0, 1] < 0 and far[0, 1] > -0.15


@pytest.mark.parametrize("variant", ["paper"])
def test_eye_sphincter_values(variant):
    got = disp("sphincter_eye", [[1, 1, 0], [0, -0.5, 0], [0, 3, 0]], a=0.4, variant=variant)
    # (1,1): f = 0.5, g = 0.5, D = 0.25 toward the axis (-y); z = (1 - 0.25) / 30.
    np.testing.assert_allclose(got[0], [0, -0.4 * 0.25, 0.4 * 0.75 / 30], atol=1e-12)
    # (0,-0.5): D = 0.75 * 0.25 = 0.1875 toward the axis (+y).
    np.testing.assert_allclose(got[1], [0, 0.4 * 0.1875, 0.4 * (1 - 0.1875) / 30], atol=1e-12)
    np.testing.assert_array_equal(got[2], 0.0)
    # Large unit: the step is capped at |y| / 2 per unit activation (lids meet at a = 2).
    capped = mm.sphincter_eye(np.array([[0, 1.0, 0]]), **PARAMS["sphincter_eye"], a=1.0, unit=4.0, variant=variant)
    assert capped[0, 1] == pytest.approx(-0.5)


@pytest.mark.parametrize("variant", VARIANTS)
def test_sheet_values(variant):
    got = disp("sheet", [[0, -1, 0], [0.5, -3, 0], [0, -2, 0], [0, 1, 0], [0, -5, 0], [2, -1, 0]],
               a=0.4, variant=variant)
    h = math.sqrt(0.5)
    np.testing.assert_allclose(got[0], [0, 0.4 * h, 0], atol=1e-12)    # lambda 0.5: cos(45 deg), toward A
    np.testing.assert_allclose(got[1], [0, 0.4 * h, 0], atol=1e-12)    # lambda 1.5, delta 2: cos(45 deg)
    np.testing.assert_allclose(got[2], [0, 0.4, 0], atol=1e-12)        # on the insertion line: D = 1
    np.testing.assert_array_equal(got[3:], 0.0)                        # behind A, past L, beside W
    strong = disp("sheet", [[0, -1, 0]], variant=variant, strength=2.0)
    np.testing.assert_allclose(strong[0], [0, math.cos(math.radians(67.5)), 0], atol=1e-12)


def test_linear_edge_blend_widens_the_cone_edge_alone():
    """edge_blend b (smooth): the cone edge's C1 band runs over t in [-b, b] (t = (cos mu - cos Z) /
    (1 - cos Z)); inside t >= b and the radial fall-off stay as before; the paper variant ignores it."""
    zone = PARAMS["linear"]["zone"]
    cos_z = math.cos(math.radians(zone))
    mus = np.radians(np.linspace(0.0, zone + 25.0, 400))
    pts = 4.0 * np.column_stack([np.cos(mus), np.sin(mus), 0 * mus])          # r = 4 < fs: radial factor 1
    t = (np.cos(mus) - cos_z) / (1.0 - cos_z)
    base, wide = disp("linear", pts), disp("linear", pts, edge_blend=0.8)
    np.testing.assert_allclose(wide[t >= 0.8], base[t >= 0.8], atol=1e-12)     # inside the band: unchanged
    ramp = np.where(t <= -0.8, 0.0, (t + 0.8) ** 2 / 3.2)                      # (t + b)^2 / 4b, written out
    expect = -(1.0 - cos_z) / cos_z * ramp[:, None] * pts
    band = t < 0.8
    np.testing.assert_allclose(wide[band], expect[band], atol=1e-12)
    outer = (t < -0.4) & (t > -0.8)                                             # past the default band
    assert np.abs(wide[outer]).max() > 0 and np.abs(base[outer]).max() == 0
    far = np.array([[0.0, 0.0, 0.0]]) + 9.9 * np.array([1.0, 0.0, 0.0])       # the fall-off end
    np.testing.assert_array_equal(disp("linear", far, edge_blend=0.8), disp("linear", far))
    np.testing.assert_array_equal(disp("linear", pts, variant="paper", edge_blend=0.8),
                                  disp("linear", pts, variant="paper"))


def test_sheet_peak_blend_is_c2_and_opt_in():
    """peak_blend: one C2 quintic from lambda = 1 - b to the zone end; 0 keeps the old profile."""
    y = -np.linspace(0.0, 5.0, 5001)                    # A at y = 0, I at y = -2 (lambda = -y / 2), delta 2
    pts = np.column_stack([0 * y, y, 0 * y])
    base = disp("sheet", pts)[:, 1]
    np.testing.assert_array_equal(disp("sheet", pts, peak_blend=0.0)[:, 1], base)
    got = disp("sheet", pts, peak_blend=0.3)[:, 1]
    lam = -y / 2
    np.testing.assert_allclose(got[lam <= 0.7], base[lam <= 0.7], atol=1e-12)   # above 1 - b: unchanged
    assert got[np.argmin(abs(lam - 1.0))] < base[np.argmin(abs(lam - 1.0))]     # the peak is rounded off
    assert np.all(got[lam >= 2.15] == 0.0)                                       # same zone end
    h = y[0] - y[1]
    d2 = np.diff(got, 2) / h ** 2
    jump = np.abs(np.diff(d2))[(lam[2:-1] > 0.6) & (lam[2:-1] < 2.3)]
    assert jump.max() < 0.02                                                     # no curvature step
    assert np.abs(np.diff(np.diff(base, 2) / h ** 2)).max() > 0.1                # the old profile had one


def test_jaw_rotation_values():
    p = np.array([[0.0, -3.0, 4.0], [0.0, -3.0, 4.0]])
    out = jm.rotate_jaw(p.copy(), np.array([0, 1]), np.array([1.0, 0.25]), np.zeros(3), X, 3.0)
    c, s = math.cos(math.radians(3)), math.sin(math.radians(3))
    full = np.array([0.0, c * -3 - s * 4, s * -3 + c * 4])            # eq 17's rotation, chin goes down
    np.testing.assert_allclose(out[0], full, atol=1e-12)
    np.testing.assert_allclose(out[1], 0.25 * full + 0.75 * p[1], atol=1e-12)  # eqs 18-19
    assert out[0, 1] < p[0, 1]


# ------------------------------------------------------------------ properties per muscle type
@pytest.mark.parametrize("kind", list(PARAMS))
@pytest.mark.parametrize("variant", VARIANTS)
def test_zero_activation_is_rest_and_linear_in_activation(kind, variant):
    pts = grid(31, 6.0) + [0.1, 0.05, 0.0]
    zero = disp(kind, pts, a=0.0, variant=variant)
    assert np.array_equal(zero, np.zeros_like(pts))
    one = disp(kind, pts, a=1.0, variant=variant)
    assert np.abs(one).max() > 0.05
    np.testing.assert_allclose(disp(kind, pts, a=1.7, variant=variant), 1.7 * one, atol=1e-12)


def random_similarity(seed):
    rng = np.random.default_rng(seed)
    return Rotation.random(random_state=seed).as_matrix(), rng.normal(size=3) * 5, float(rng.uniform(0.3, 3.0))


def _moved(kind, params, rot, t, s):
    out = dict(params)
    for key in ("head", "tail", "centre", "attachment", "insertion"):
        if key in out:
            out[key] = s * np.asarray(out[key]) @ rot.T + t
    for key in ("major_axis", "normal"):
        if key in out:
            out[key] = rot @ out[key]
    for key in ("fall_start", "fall_end", "semi_major", "semi_minor", "length", "width"):
        if key in out:
            out[key] = s * out[key]
    return out


@pytest.mark.parametrize("kind", list(PARAMS))
@pytest.mark.parametrize("variant", VARIANTS)
def test_equivariance_under_similarity(kind, variant):
    rot, t, s = random_similarity(7)
    pts = grid(25, 6.0, z=0.3) + [0.13, 0.07, 0.0]
    muscle = Muscle("m", kind, "centre", PARAMS[kind])
    moved = Muscle("m", kind, "centre", _moved(kind, PARAMS[kind], rot, t, s))
    before = pts + muscle_displacement(muscle, pts, 1.3, variant, unit=1.0)
    pts2 = s * pts @ rot.T + t
    after = pts2 + muscle_displacement(moved, pts2, 1.3, variant, unit=s)
    np.testing.assert_allclose(after, s * before @ rot.T + t, atol=1e-9)


def test_jaw_equivariance():
    rot, t, s = random_similarity(3)
    pts = grid(21, 5.0, z=2.0) + [0.013, 0.011, 0.0]  # off the region's boundary line
    corners = np.array([[-1.5, 0.0, 2.0], [1.5, 0.0, 2.0]])
    middle = np.array([0.0, 0.0, 2.0])
    idx, w = jm.jaw_weights(pts, corners, middle, Y, Z, 0.0, 1.5)
    out = jm.rotate_jaw(pts.copy(), idx, w, np.array([0, 1.0, -3]), X, 4.0)
    move = lambda p: s * p @ rot.T + t  # noqa: E731
    idx2, w2 = jm.jaw_weights(move(pts), move(corners), move(middle), rot @ Y, rot @ Z, 0.0, 1.5 * s)
    np.testing.assert_array_equal(idx, idx2)
    np.testing.assert_allclose(w, w2, atol=1e-12)
    out2 = jm.rotate_jaw(move(pts), idx2, w2, move(np.array([0, 1.0, -3])), rot @ X, 4.0)
    np.testing.assert_allclose(out2, move(out), atol=1e-9)


# ------------------------------------------------------------------ seams
EPS = 1e-6


def _jump(kind, inner, outer, variant, a=2.0):
    return np.linalg.norm(disp(kind, inner, a, variant) - disp(kind, outer, a, variant), axis=1).max()


def _across(points, normals, eps=EPS):
    return points - eps * normals, points + eps * normals


SEAMS = {
    # the circle d = ly inside the mouth ellipse (eq 2's step)
    "mouth_centre_circle": ("sphincter_mouth", lambda t: np.column_stack([2 * np.cos(t), 2 * np.sin(t), 0 * t]),
                            lambda t: np.column_stack([np.cos(t), np.sin(t), 0 * t]), (-1.0, 1.0)),
    # the mouth ellipse boundary (eq 5's bulge)
    "mouth_boundary": ("sphincter_mouth", lambda t: np.column_stack([4 * np.cos(t), 2 * np.sin(t), 0 * t]),
                       lambda t: np.column_stack([np.cos(t) / 4, np.sin(t) / 2, 0 * t]), (0.0, 2 * np.pi)),
    # the eye ellipse boundary near the ends of the major axis (D does not vanish there)
    "eye_boundary": ("sphincter_eye", lambda t: np.column_stack([4 * np.cos(t), 2 * np.sin(t), 0 * t]),
                     lambda t: np.column_stack([np.cos(t) / 4, np.sin(t) / 2, 0 * t]), (-1.2, 1.2)),
    # the lateral edges of the sheet rectangle
    "sheet_edge": ("sheet", lambda t: np.column_stack([1 + 0 * t, -t, 0 * t]),
                   lambda t: np.column_stack([1 + 0 * t, 0 * t, 0 * t]), (0.2, 3.8)),
}


@pytest.mark.parametrize("seam", list(SEAMS))
def test_smooth_variant_is_continuous_across_seams(seam):
    kind, curve, normal, (t0, t1) = SEAMS[seam]
    t = np.linspace(t0, t1, 101)
    inner, outer = _across(curve(t), normal(t))
    assert _jump(kind, inner, outer, "paper") > 1e-3          # the paper's seam is real
    assert _jump(kind, inner, outer, "smooth") < 100 * EPS    # the smooth variant moves O(eps) apart
    # and is continuous in the activation: O(eps) change for an eps change of activation
    p = curve(t)
    step = np.abs(disp(kind, p, 1.0 + EPS, "smooth") - disp(kind, p, 1.0, "smooth")).max()
    assert step < 10 * EPS


def _outside_blend_bands(kind, pts):
    """Points farther than the smooth variant's blend bands (muscles.py constants) from every seam."""
    x, y = pts[:, 0], pts[:, 1]
    if kind == "linear":
        p = PARAMS["linear"]
        r = np.linalg.norm(pts, axis=1)
        cos_z = math.cos(math.radians(p["zone"]))
        t = (x / r - cos_z) / (1 - cos_z)                       # the head lies along +x
        tau = (r - p["fall_start"]) / (p["fall_end"] - p["fall_start"])
        return ((t > mm.LINEAR_ZONE_BLEND + 0.01) & (tau < 1 - mm.LINEAR_END_BLEND - 0.01) \
            & (r > mm.LINEAR_APEX_BLEND * p["fall_start"] + 0.01)) \
            | (t < -mm.LINEAR_ZONE_BLEND - 0.01) | (tau > 1 + mm.LINEAR_END_BLEND + 0.01)
    rho = np.hypot(x / 4, y / 2)
    if kind == "sphincter_mouth":
        return rho > 1 + mm.MOUTH_EDGE_SOFT + 0.01               # the pull ramps in over the whole inside
    if kind == "sphincter_eye":
        p, q = np.abs(1 - np.abs(y) / 2) * np.abs(y) / 2, np.abs(y) / 2
        apart = np.abs(p - q) > mm.EYE_SOFT_MIN * (p + q) + 1e-9
        return (rho > 1.0) | ((rho < 1 - mm.EYE_EDGE_BLEND - 0.01) & apart)
    lam = -y / 2                                                 # the sheet: A at y = 0, I at y = -2, delta 2
    ends = (lam > mm.SHEET_END_BLEND + 0.01) & (lam < 2 - mm.SHEET_END_BLEND - 0.01) \
        | (lam < -mm.SHEET_END_BLEND - 0.01) | (lam > 2 + mm.SHEET_END_BLEND + 0.01)
    return ends & (np.abs(np.abs(x) - 1) > 0.11)


def test_linear_smooth_has_no_kink_at_the_tail():
    """The paper's field is A * R * v near the tail: |d| / r stays finite, a cone (a kink at the apex);
    the smooth variant fades in from the tail, so |d| / r -> 0 there (the field is C1 through it)."""
    axis = np.array([1.0, 0.3, 0.0]) / np.linalg.norm([1.0, 0.3, 0.0])
    for r in (1e-2, 1e-3):
        pts = np.array([axis * r])
        assert np.linalg.norm(disp("linear", pts, 1.0, "paper")) / r > 0.5
        assert np.linalg.norm(disp("linear", pts, 1.0, "smooth")) / r < 20 * r


@pytest.mark.parametrize("kind", list(PARAMS))
def test_smooth_equals_paper_away_from_seams(kind):
    pts = grid(61, 6.0) + [0.011, 0.007, 0.0]
    paper, smooth = disp(kind, pts, 1.0, "paper"), disp(kind, pts, 1.0, "smooth")
    far = _outside_blend_bands(kind, pts)
    assert far.sum() > 300
    np.testing.assert_array_equal(smooth[far], paper[far])
    assert not np.array_equal(smooth, paper)


# ------------------------------------------------------------------ eye lids never cross the axis
@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.parametrize("unit", [1.0, 3.0, 10.0])
def test_eyelids_never_cross_major_axis(variant, unit):
    params = dict(PARAMS["sphincter_eye"], major_axis=np.array([1.0, 0.3, 0.0]))
    pts = grid(81, 4.5) + [0.003, 0.002, 0.0]
    ey = np.cross(Z, params["major_axis"] / np.linalg.norm(params["major_axis"]))
    side = np.sign(pts @ ey)
    for a in np.linspace(0.0, 2.0, 9):
        moved = pts + mm.sphincter_eye(pts, **params, a=a, unit=unit, variant=variant)
        after = moved @ ey
        assert np.all(after * side >= -1e-12), f"a lid crossed the axis at a={a}"
    at_max = pts + mm.sphincter_eye(pts, **params, a=2.0, unit=unit, variant=variant)
    assert np.abs(at_max @ ey).min() < 1e-9 or unit == 1.0   # large units close the lids completely


# ------------------------------------------------------------------ jaw rule
def _jaw_plane():
    pts = grid(101, 5.0, z=2.0)
    corners = np.array([[-1.5, 0.0, 2.0], [1.5, 0.0, 2.0]])
    idx, w = jm.jaw_weights(pts, corners, np.array([0.0, -0.1, 2.0]), Y, Z, 0.0, 1.5)
    return pts, corners, idx, w


def test_jaw_region_and_weights():
    pts, corners, idx, w = _jaw_plane()
    assert np.all(pts[idx, 1] < 0.0)                               # below the opening line only
    assert np.all((w > 0) & (w <= 1))
    full = np.zeros(len(pts))
    full[idx] = w
    chin = np.argmin(np.linalg.norm(pts - [0, -4, 2], axis=1))
    assert full[chin] == 1.0


def test_jaw_near_corners_moves_less_the_nearer():
    pts, corners, idx, w = _jaw_plane()
    full = np.zeros(len(pts))
    full[idx] = w
    out = jm.rotate_jaw(pts.copy(), idx, w, np.array([0.0, 1.0, -4.0]), X, 4.0)
    moved = np.linalg.norm(out - pts, axis=1)
    for corner in corners:
        inward = np.array([-np.sign(corner[0]), -1.0, 0.0]) / math.sqrt(2)
        probe = corner + np.outer(np.linspace(0.05, 1.0, 12), inward)
        nearest = np.unique([int(np.argmin(np.linalg.norm(pts - q, axis=1))) for q in probe])
        nearest = nearest[pts[nearest, 1] < 0]
        dist = np.linalg.norm(pts[nearest] - corner, axis=1)
        order = np.argsort(dist)
        assert np.all(np.diff(moved[nearest][order]) > 0), "jaw motion must grow away from the corner"
        assert moved[nearest][order][0] < 0.1 * moved[nearest][order][-1]
    # vertices at the corners themselves do not move
    for corner in corners:
        assert moved[np.argmin(np.linalg.norm(pts - corner, axis=1))] == 0.0


def test_jaw_weight_one_vertices_move_rigidly():
    pts, corners, idx, w = _jaw_plane()
    out = jm.rotate_jaw(pts.copy(), idx, w, np.array([0.0, 1.0, -4.0]), X, 4.0)
    rigid = idx[w == 1.0]
    assert len(rigid) > 100
    sample = rigid[:: max(1, len(rigid) // 60)]
    d0 = np.linalg.norm(pts[sample][:, None] - pts[sample][None], axis=2)
    d1 = np.linalg.norm(out[sample][:, None] - out[sample][None], axis=2)
    np.testing.assert_allclose(d1, d0, atol=1e-12)
    assert np.abs(out[sample] - pts[sample]).max() > 0.1


def test_jaw_weights_continuous_outside_the_opening():
    """Beside the mouth (beyond the corners) the region edge must not tear: weights go to 0 there."""
    corners = np.array([[-1.5, 0.0, 0.0], [1.5, 0.0, 0.0]])
    x = np.linspace(1.6, 5.0, 50)
    above = np.column_stack([x, np.full_like(x, EPS), 0 * x])
    below = np.column_stack([x, np.full_like(x, -EPS), 0 * x])
    pts = np.vstack([above, below])
    idx, w = jm.jaw_weights(pts, corners, np.zeros(3), Y, Z, 0.0, 1.5)
    full = np.zeros(len(pts))
    full[idx] = w
    assert np.abs(full[:50] - full[50:]).max() < 1e-9
