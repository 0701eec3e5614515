"""Muscle displacement fields (pure numpy): linear, sheet, mouth and eye sphincters.

Every function takes rest points (N, 3) in the mesh frame and the muscle's parameters already in
that frame, and returns the displacement (N, 3) for activation `a`; each is linear in `a`.
`variant="paper"` is the paper's equations (typos corrected, docs/model.md); `"smooth"` replaces
every seam by a C1 (mostly C2) blend over a band of width max(`margin`, the seam's minimum below)
and equals the paper outside those bands (docs/model.md lists each band).
`unit` is the rig's length scale in mesh units (mesh units per Waters-face unit).
"""
from __future__ import annotations

import numpy as np

VARIANTS = ("smooth", "paper")
EYE_MAX_ACTIVATION = 2.0  # lids reach the major axis at this activation, never pass it

# Minimum blend widths of the smooth variant (each a fraction of its seam's own scale; the rig's
# `margin` widens them). Chosen so that no triangle folds within the activation range 0-2 and the
# bend at each seam spreads over many triangles (bench/mesh_health.py measures both).
LINEAR_ZONE_BLEND = 0.4    # of the normalised cone coordinate t = (cos mu - cos Z) / (1 - cos Z)
LINEAR_END_BLEND = 0.2     # of the fall-off span (fe - fs), each side of fe
LINEAR_APEX_BLEND = 0.5    # of fall_start: the field fades in (C2) from the tail, the cone's apex
MOUTH_EDGE_BLEND = 0.5     # of f = 1 - rho: the bulge rises over 1 >= rho >= 0.5
MOUTH_EDGE_SOFT = 0.15     # of f: the in-plane pull's C1 corner at the ellipse, each side
EYE_EDGE_BLEND = 0.8       # of 1 - rho
EYE_SOFT_MIN = 0.5         # the step's soft minimum blends where unit D and |y|/2 are within 3:1
DEPTH_REACH = 1.0          # planar muscles act within this x their size in front of / behind their plane
SHEET_END_BLEND = 0.15     # of lambda, each side of the attachment (0) and the zone end (delta)


def smoothstep(t: np.ndarray) -> np.ndarray:
    """C1 ramp: 0 for t <= 0, 1 for t >= 1, 3t^2 - 2t^3 between."""
    t = np.clip(t, 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def smootherstep(t: np.ndarray) -> np.ndarray:
    """C2 ramp: 0 for t <= 0, 1 for t >= 1, 6t^5 - 15t^4 + 10t^3 between."""
    t = np.clip(t, 0.0, 1.0)
    return np.minimum(t * t * t * (t * (6.0 * t - 15.0) + 10.0), 1.0)


def soft_ramp(t: np.ndarray, m: float) -> np.ndarray:
    """C1 version of max(t, 0): 0 below -m, (t + m)^2 / 4m on [-m, m], t above m."""
    t = np.asarray(t, dtype=np.float64)
    return np.where(t >= m, t, np.where(t <= -m, 0.0, (t + m) ** 2 / (4.0 * m)))


def hermite(t, t0, t1, v0, s0, v1, s1):
    """Cubic Hermite on [t0, t1] with values v0, v1 and slopes s0, s1 (per unit t) at its ends."""
    h = t1 - t0
    u = (np.asarray(t, dtype=np.float64) - t0) / h
    u2, u3 = u * u, u * u * u
    return ((2 * u3 - 3 * u2 + 1) * v0 + (u3 - 2 * u2 + u) * h * s0
            + (-2 * u3 + 3 * u2) * v1 + (u3 - u2) * h * s1)


def _unit(v: np.ndarray) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v)


def _check_variant(variant: str) -> None:
    if variant not in VARIANTS:
        raise ValueError(f"variant must be one of {VARIANTS}, not {variant!r}")


def linear(points, head, tail, fall_start, fall_end, zone, a=1.0, variant="smooth", margin=0.0, edge_blend=None):
    """Waters linear muscle (geoface form): pulls points in the cone at `tail` toward `tail`.

    `paper` is geoface's formula (continuous, with kinks at the cone edge and at fe); `smooth`
    rounds the angular factor at the cone edge and the radial fall-off at fe (C1 both);
    `edge_blend` widens the cone edge's band alone (the fall-off's stays with `margin`).
    """
    _check_variant(variant)
    points = np.asarray(points, dtype=np.float64)
    v = points - np.asarray(tail, dtype=np.float64)
    m = np.asarray(head, dtype=np.float64) - np.asarray(tail, dtype=np.float64)
    r = np.sqrt(np.einsum("ij,ij->i", v, v))
    cos_zone = np.cos(np.radians(zone))
    span = fall_end - fall_start
    with np.errstate(invalid="ignore", divide="ignore"):
        cos_mu = (v @ m) / (r * np.linalg.norm(m))
        tau = (r - fall_start) / span
    if variant == "paper":
        radial = np.where(r < fall_start, 1.0, np.cos(tau * (np.pi / 2)))
        inside = (r > 0) & (cos_mu >= cos_zone) & (r <= fall_end)
        angular = 1.0 - cos_mu / cos_zone
    else:
        e = max(margin, LINEAR_END_BLEND)
        t0 = 1.0 - e
        join = hermite(tau, t0, 1.0 + e, np.cos(t0 * np.pi / 2), -np.pi / 2 * np.sin(t0 * np.pi / 2), 0.0, 0.0)
        radial = np.where(r < fall_start, 1.0,
                          np.where(tau < t0, np.cos(tau * (np.pi / 2)), np.where(tau < 1.0 + e, join, 0.0)))
        w = max(margin, edge_blend or 0.0, LINEAR_ZONE_BLEND)
        t = (cos_mu - cos_zone) / (1.0 - cos_zone)
        inside = (r > 0) & (t > -w) & (tau < 1.0 + e)
        angular = np.where(t >= w, 1.0 - cos_mu / cos_zone, -(1.0 - cos_zone) / cos_zone * soft_ramp(t, w))
        radial = radial * smootherstep(r / (LINEAR_APEX_BLEND * fall_start)) if fall_start > 0 else radial
    factor = np.where(inside, a * angular * radial, 0.0)
    return factor[:, None] * v


def depth_fade(offset, reach, variant):
    """Planar muscles (sphincters, sheets) act only near their plane (a whole head has a back):
    1 within `reach` along the normal, then a C2 fade to 0 at 1.5 x reach (paper: a cut there)."""
    d = np.abs(offset)
    if variant == "paper":
        return (d <= 1.5 * reach).astype(np.float64)
    return 1.0 - smootherstep((d - reach) / (0.5 * reach))


def _ellipse_coordinates(points, centre, major_axis, normal):
    """Local in-plane coordinates (x along the major axis, y along the minor) and the frame."""
    n = _unit(normal)
    ex = np.asarray(major_axis, dtype=np.float64)
    ex = _unit(ex - (ex @ n) * n)
    ey = np.cross(n, ex)
    rel = np.asarray(points, dtype=np.float64) - np.asarray(centre, dtype=np.float64)
    return rel @ ex, rel @ ey, ex, ey, n, rel @ n


def sphincter_mouth(points, centre, major_axis, normal, semi_major, semi_minor, bulge,
                    a=1.0, unit=1.0, variant="smooth", margin=0.1):
    """Mouth sphincter (eqs 1-5): in-plane pull toward the centre plus a bulge along the normal.

    Smooth: the pull ramps in (C2) from the centre to d = ly (1 + margin) instead of stepping at
    d = ly, so the in-plane map stays orientation-preserving up to activation 2; the pull's corner
    at the ellipse is rounded (C1) and the bulge rises (C2) over 1 >= rho >= 1 - MOUTH_EDGE_BLEND.
    """
    _check_variant(variant)
    x, y, ex, ey, n, depth = _ellipse_coordinates(points, centre, major_axis, normal)
    lx, ly = float(semi_major), float(semi_minor)
    rho = np.sqrt((x / lx) ** 2 + (y / ly) ** 2)
    f = 1.0 - rho                                   # eq 3
    d = np.sqrt(x * x + y * y)
    g = d / lx                                      # eq 4
    if variant == "paper":
        inside = f > 0
        D = np.where(inside & (d > ly), f * g, 0.0)  # eq 2
        z = np.where(inside, (1.0 - f * g) / bulge, 0.0)  # eq 5
    else:
        soft = max(0.5 * margin, MOUTH_EDGE_SOFT)
        D = soft_ramp(f, soft) * g * smootherstep(d / (ly * (1.0 + margin)))
        z = np.where(f > 0, (1.0 - f * g) / bulge * smootherstep(f / max(margin, MOUTH_EDGE_BLEND)), 0.0)
    near = depth_fade(depth, DEPTH_REACH * lx, variant)
    D, z = D * near, z * near
    with np.errstate(invalid="ignore", divide="ignore"):
        pull = np.where(d > 0, -a * unit * D / d, 0.0)   # eq 1: unit vector from P toward c
    return pull[:, None] * (x[:, None] * ex + y[:, None] * ey) + (a * unit * z)[:, None] * n


def soft_min(p, q, k=0.5):
    """C1 minimum of non-negative p, q: min(p, q) where they differ by k (p + q) or more, below it
    (and >= 0) in between; k < 1."""
    p, q = np.asarray(p, dtype=np.float64), np.asarray(q, dtype=np.float64)
    width = k * (p + q)
    with np.errstate(divide="ignore", invalid="ignore"):
        h = np.where(width > 0, np.clip(width - np.abs(p - q), 0.0, None) / width, 0.0)
    return np.minimum(p, q) - 0.25 * h * h * width


def sphincter_eye(points, centre, major_axis, normal, semi_major, semi_minor, bulge,
                  a=1.0, unit=1.0, variant="smooth", margin=0.1):
    """Eye sphincter (eqs 6-9): points converge to the major axis (squint), plus the eq-5 bulge.

    Per unit activation a point moves at most |y| / 2, so up to activation 2.0 no lid crosses the
    axis (paper: a hard min; smooth: a soft minimum below it, and a C2 taper at the ellipse).
    """
    _check_variant(variant)
    x, y, ex, ey, n, depth = _ellipse_coordinates(points, centre, major_axis, normal)
    lx, ly = float(semi_major), float(semi_minor)
    rho = np.sqrt((x / lx) ** 2 + (y / ly) ** 2)
    inside = rho < 1.0
    ay = np.abs(y)
    D = (1.0 - ay / ly) * (ay / ly)                 # eqs 7-9, f = 1 - |y|/ly
    z = (1.0 - D) / bulge
    if variant == "paper":
        step = np.minimum(unit * D, ay / EYE_MAX_ACTIVATION)
        taper = 1.0
    else:
        step = soft_min(unit * np.clip(D, 0.0, None), ay / EYE_MAX_ACTIVATION, EYE_SOFT_MIN)
        taper = smootherstep((1.0 - rho) / max(margin, EYE_EDGE_BLEND))
    taper = taper * depth_fade(depth, DEPTH_REACH * lx, variant)
    step = np.where(inside, step * taper, 0.0)
    z = np.where(inside, z * taper, 0.0)
    return (-a * step * np.sign(y))[:, None] * ey + (a * unit * z)[:, None] * n


def _sheet_profile(lam, delta, n):
    """Eq 11: D(lambda) for 0 <= lambda <= delta (n = strength), and its slope dD/dlambda."""
    lam_n = np.clip(lam, 0.0, None) ** n
    near = lam <= 1.0
    with np.errstate(invalid="ignore", divide="ignore"):
        k = (np.pi / 2) / (delta ** n - 1.0)
        far_arg = (lam_n - 1.0) * k
        D = np.where(near, np.cos((1.0 - lam_n) * (np.pi / 2)), np.cos(far_arg))
        dlam_n = n * np.clip(lam, 1e-300, None) ** (n - 1.0)
        slope = np.where(near, np.sin((1.0 - lam_n) * (np.pi / 2)) * (np.pi / 2) * dlam_n,
                         -np.sin(far_arg) * k * dlam_n)
    return D, slope


def _quintic_fall(lam, t0, t1, v0, d0, c0):
    """C2 quintic Hermite on [t0, t1] from value v0, slope d0, curvature c0 at t0 to 0, 0, 0 at t1."""
    h = t1 - t0
    s = np.clip((lam - t0) / h, 0.0, 1.0)
    s3 = s ** 3
    return (v0 * (1 - 10 * s3 + 15 * s3 * s - 6 * s3 * s * s) + h * d0 * (s - 6 * s3 + 8 * s3 * s - 3 * s3 * s * s)
            + h * h * c0 * 0.5 * (s * s - 3 * s3 + 3 * s3 * s - s3 * s * s))


def sheet(points, attachment, insertion, length, width, strength=1.0,
          a=1.0, unit=1.0, variant="smooth", margin=0.1, peak_blend=0.0):
    """Sheet muscle (eqs 10-15): points in the rectangle move toward the attachment line.

    Smooth: C2 taper at the lateral edges, C1 Hermite joins at both ends of the zone (lambda = 0
    and lambda = delta), each running SHEET_END_BLEND past the end. peak_blend b > 0 (smooth only):
    from lambda = 1 - b to the zone's end the fall is one C2 quintic (no curvature step at the peak).
    """
    _check_variant(variant)
    attachment = np.asarray(attachment, dtype=np.float64)
    insertion = np.asarray(insertion, dtype=np.float64)
    a_c, i_c = attachment.mean(axis=0), insertion.mean(axis=0)
    l = float(np.linalg.norm(i_c - a_c))
    u = (i_c - a_c) / l
    across = attachment[1] - attachment[0]
    across = _unit(across - (across @ u) * u)
    rel = np.asarray(points, dtype=np.float64) - a_c
    q = rel @ u                                     # eqs 14-15: projection on the axis
    lateral = np.abs(rel @ across)
    lam = q / l                                     # eq 12
    delta = float(length) / l                       # eq 13
    n = float(strength)
    D, _ = _sheet_profile(lam, delta, n)            # eq 11
    half = 0.5 * float(width)
    if variant == "paper":
        inside = (lam >= 0) & (lam <= delta) & (lateral <= half)
    else:
        e = SHEET_END_BLEND
        (d0,), (s0,) = _sheet_profile(np.array([e]), delta, n)
        D = np.where(lam < e, hermite(lam, -e, e, 0.0, 0.0, d0, s0), D)
        e_far = min(SHEET_END_BLEND, 0.5 * (delta - 1.0))
        if e_far > 1e-9:  # delta == 1 ends the zone at D's peak: a step no blend of this kind removes
            (d1,), (s1,) = _sheet_profile(np.array([delta - e_far]), delta, n)
            D = np.where(lam > delta - e_far, hermite(lam, delta - e_far, delta + e_far, d1, s1, 0.0, 0.0), D)
        b = float(peak_blend)
        if b > 0.0:
            t0, t1 = 1.0 - b, delta + max(e_far, 0.0)
            g, g1, g2 = t0 ** n, n * t0 ** (n - 1.0), n * (n - 1.0) * t0 ** (n - 2.0)
            ph = (1.0 - g) * np.pi / 2
            v0, d0 = np.cos(ph), np.sin(ph) * (np.pi / 2) * g1
            c0 = (np.pi / 2) * (-np.cos(ph) * (np.pi / 2) * g1 * g1 + np.sin(ph) * g2)
            D = np.where(lam > t0, _quintic_fall(lam, t0, t1, v0, d0, c0), D)
        D = D * smootherstep((half - lateral) / (margin * half))
        inside = (lam > -e) & (lam < delta + max(e_far, 0.0)) & (lateral < half)
    normal = np.cross(u, across)
    D = np.where(inside, D * depth_fade(rel @ normal, DEPTH_REACH * half, variant), 0.0)
    return (-a * unit * D)[:, None] * u             # eq 10: toward the attachment line
