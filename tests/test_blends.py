"""The smooth variant's seams are C1 (slopes match across them); the paper's are kinks or steps.
And the mouth sphincter's in-plane map stays orientation-preserving up to activation 2."""
from __future__ import annotations

import math

import numpy as np
import pytest

from fas_control.model import jaw as jm
from fas_control.model import muscles as mm
from tests.test_muscles import PARAMS, X, Y, Z, disp, grid

H = 1e-4


def _slope_jump(f, points, normals, h=H):
    """|one-sided slope after - one-sided slope before| of f along each normal, at each point."""
    after = (f(points + 2 * h * normals) - f(points + h * normals)) / h
    before = (f(points - h * normals) - f(points - 2 * h * normals)) / h
    return np.abs(after - before).max()


def _circle(r, t0, t1, n=41, rx=None):
    t = np.linspace(t0, t1, n)
    rx = r if rx is None else rx
    pts = np.column_stack([rx * np.cos(t), r * np.sin(t), 0 * t])
    nor = np.column_stack([np.cos(t) / rx, np.sin(t) / r, 0 * t])
    return pts, nor / np.linalg.norm(nor, axis=1)[:, None]


def _line(p0, p1, normal, n=41):
    t = np.linspace(0, 1, n)[:, None]
    return np.asarray(p0) + t * (np.asarray(p1) - np.asarray(p0)), np.tile(normal, (n, 1)).astype(float)


LIN = PARAMS["linear"]
_cz = math.cos(math.radians(LIN["zone"]))


def _cone(cos_value, radius=4.0, n=31):
    """Points at angle acos(cos_value) from the +x axis (the linear muscle's), radius 4, and the
    unit vector of growing angle there."""
    mu = math.acos(cos_value)
    phi = np.linspace(0.2, 2 * math.pi - 0.2, n)
    pts = radius * np.column_stack([np.full(n, math.cos(mu)), math.sin(mu) * np.cos(phi), math.sin(mu) * np.sin(phi)])
    nor = np.column_stack([np.full(n, -math.sin(mu)), math.cos(mu) * np.cos(phi), math.cos(mu) * np.sin(phi)])
    return pts, nor


def _sphere(r, cos_lo=0.9, n=21):
    phi = np.linspace(0, 2 * math.pi, n, endpoint=False)
    s = math.sqrt(1 - 0.95 ** 2)
    pts = r * np.column_stack([np.full(n, 0.95), s * np.cos(phi), s * np.sin(phi)])
    return pts, pts / r


w, e = mm.LINEAR_ZONE_BLEND, mm.LINEAR_END_BLEND
fs, fe = LIN["fall_start"], LIN["fall_end"]
SEAMS = {
    # kind: (points, normals) on a seam of the paper variant, or on an edge of a smooth blend band
    "linear cone edge": ("linear", _cone(_cz)),
    "linear zone band edge": ("linear", _cone(_cz + w * (1 - _cz))),
    "linear fall-off end fe": ("linear", _sphere(fe)),
    "linear fall-off band edge": ("linear", _sphere(fs + (1 - e) * (fe - fs))),
    "mouth inner circle d = ly": ("sphincter_mouth", _circle(2.0, -1.0, 1.0)),
    "mouth ellipse boundary": ("sphincter_mouth", _circle(2.0, 0.0, 2 * math.pi, rx=4.0)),
    "eye ellipse boundary": ("sphincter_eye", _circle(2.0, -1.2, 1.2, rx=4.0)),
    "sheet lateral edge": ("sheet", _line([1, -0.5, 0], [1, -3.5, 0], X)),
    "sheet attachment end": ("sheet", _line([-0.8, 0, 0], [0.8, 0, 0], -Y)),
    "sheet zone end": ("sheet", _line([-0.8, -4, 0], [0.8, -4, 0], -Y)),
}
PAPER_HAS_NO_SEAM = {"linear zone band edge", "linear fall-off band edge"}


@pytest.mark.parametrize("seam", list(SEAMS))
def test_smooth_seams_are_c1(seam):
    kind, (pts, nor) = SEAMS[seam]
    f_smooth = lambda p: disp(kind, p, 1.7, "smooth")  # noqa: E731
    f_paper = lambda p: disp(kind, p, 1.7, "paper")  # noqa: E731
    jump = _slope_jump(f_smooth, pts, nor)
    assert jump < 50 * H, f"{seam}: slope jumps by {jump:.3g} in the smooth variant"
    if seam not in PAPER_HAS_NO_SEAM:
        step = np.abs(f_paper(pts + H * nor) - f_paper(pts - H * nor)).max()
        assert step > 1e-3 or _slope_jump(f_paper, pts, nor) > 0.05, f"{seam}: the paper has a kink or step here"


@pytest.mark.parametrize("roundness, corner_drop", [(0.0, 0.0), (0.6, 0.0), (1.0, 0.0), (1.0, 0.5), (0.6, 0.5)])
def test_jaw_weight_band_is_c1_below_the_corners_and_on_the_chin(roundness, corner_drop):
    corners = np.array([[-1.5, 0.0, 0.0], [1.5, 0.0, 0.0]])
    weight = lambda p: _jaw_weight(p, corners, roundness, corner_drop)  # noqa: E731
    for x in (-4.0, -2.5, -1.5, -0.7, 0.0, 0.7, 1.5, 2.5, 4.0):    # vertical lines through the band
        ys = np.linspace(-0.3, -4.0, 60)
        pts = np.column_stack([np.full_like(ys, x), ys, 0 * ys])
        assert _slope_jump(weight, pts, np.tile(-Y, (60, 1))) < 50 * H
    for y in (-0.4, -1.0, -2.0):                                     # horizontal lines across the corners
        xs = np.linspace(-4.0, 4.0, 81)
        pts = np.column_stack([xs, np.full_like(xs, y), 0 * xs])
        assert _slope_jump(weight, pts, np.tile(X, (81, 1))) < 50 * H


def _jaw_weight(points, corners, roundness, corner_drop=0.0):
    idx, w = jm.jaw_weights(points, corners, np.zeros(3), Y, Z, 0.0, 1.5, roundness, corner_drop=corner_drop)
    full = np.zeros(len(points))
    full[idx] = w
    return full[:, None]


def test_rounded_jaw_opening_is_not_a_v():
    """Along the lower lip the rounded rule drops the lip more near the corners than the rays rule
    (a rounded, not a V-shaped, opening), and the middle of the lip whole."""
    corners = np.array([[-1.5, 0.0, 0.0], [1.5, 0.0, 0.0]])
    xs = np.linspace(-1.45, 1.45, 59)
    lip = np.column_stack([xs, np.full_like(xs, -1e-3), 0 * xs])
    rays, rounded = _jaw_weight(lip, corners, 0.0)[:, 0], _jaw_weight(lip, corners, 1.0, 0.5)[:, 0]
    quarter = np.abs(np.abs(xs) - 1.125) < 0.03                       # three quarters of the way out
    assert np.all(rounded[quarter] > 1.5 * rays[quarter])
    assert rounded[np.argmin(np.abs(xs))] == pytest.approx(1.0, abs=1e-6)
    assert np.all(np.diff(rounded[xs >= 0]) <= 1e-12)                # falls monotonically to the corner


@pytest.mark.parametrize("corner_drop", [0.0, 0.5, 1.0])
def test_jaw_corners_never_tear(corner_drop):
    """With a corner drop the corners move `corner_drop` of the way with the jaw, the upper lip near
    them follows: above and below the line the weights meet at the corners and beyond them, the
    upper lip's middle stays."""
    corners = np.array([[-1.5, 0.0, 0.0], [1.5, 0.0, 0.0]])
    xs = np.concatenate([np.linspace(-4.0, -1.5, 26), np.linspace(1.5, 4.0, 26)])
    above = _jaw_weight(np.column_stack([xs, np.full_like(xs, 1e-7), 0 * xs]), corners, 1.0, corner_drop)[:, 0]
    below = _jaw_weight(np.column_stack([xs, np.full_like(xs, -1e-7), 0 * xs]), corners, 1.0, corner_drop)[:, 0]
    np.testing.assert_allclose(above, below, atol=1e-5)
    np.testing.assert_allclose(below[[25, 26]], corner_drop, atol=1e-5)     # at the corners
    upper_middle = _jaw_weight(np.array([[0.0, 1e-3, 0.0]]), corners, 1.0, corner_drop)[0, 0]
    assert upper_middle == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("a", [0.65, 1.0, 1.6, 2.0])
def test_mouth_map_stays_orientation_preserving(a):
    """In-plane, P -> P + d(P) keeps a positive Jacobian (the paper's folds above a ~0.65)."""
    n, half = 241, 5.0
    pts = grid(n, half)
    h = 2 * half / (n - 1)

    def det(variant):
        q = (pts + mm.sphincter_mouth(pts, **PARAMS["sphincter_mouth"], a=a, variant=variant))[:, :2]
        q = q.reshape(n, n, 2)
        dxu, dxv = np.gradient(q[..., 0], h, axis=1), np.gradient(q[..., 0], h, axis=0)
        dyu, dyv = np.gradient(q[..., 1], h, axis=1), np.gradient(q[..., 1], h, axis=0)
        return dxu * dyv - dxv * dyu

    assert det("smooth").min() > 0.05
    assert det("paper").min() < 0


def test_soft_min_is_below_min_and_c1():
    p = np.linspace(0.0, 3.0, 3001)
    q = np.ones_like(p)
    s = mm.soft_min(p, q)
    assert np.all(s <= np.minimum(p, q) + 1e-15) and np.all(s >= 0)
    assert np.abs(np.diff(s, 2)).max() < 1e-5                          # no slope jump
    far = np.abs(p - q) >= 0.5 * (p + q)
    np.testing.assert_array_equal(s[far], np.minimum(p, q)[far])
