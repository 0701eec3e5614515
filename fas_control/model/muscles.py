"""Muscle displacement fields (pure numpy): linear, sheet, mouth and eye sphincters.

Every function takes rest points (N, 3) in the mesh frame and the muscle's parameters already in
that frame, and returns the displacement (N, 3) for activation `a`; each is linear in `a`.
`variant="paper"` is the paper's equations (typos corrected, docs/model.md); `"smooth"` removes
the seams within `margin` (a fraction of the relevant radius) of each, and equals the paper elsewhere.
`unit` is the rig's length scale in mesh units (mesh units per Waters-face unit).
"""
from __future__ import annotations

import numpy as np

VARIANTS = ("smooth", "paper")
EYE_MAX_ACTIVATION = 2.0  # lids reach the major axis at this activation, never pass it


def smoothstep(t: np.ndarray) -> np.ndarray:
    """C1 ramp: 0 for t <= 0, 1 for t >= 1, 3t^2 - 2t^3 between."""
    t = np.clip(t, 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def _unit(v: np.ndarray) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v)


def _check_variant(variant: str) -> None:
    if variant not in VARIANTS:
        raise ValueError(f"variant must be one of {VARIANTS}, not {variant!r}")


def linear(points, head, tail, fall_start, fall_end, zone, a=1.0, variant="smooth"):
    """Waters linear muscle (geoface form): pulls points in the cone at `tail` toward `tail`.

    Already continuous, so both variants are the same formula.
    """
    _check_variant(variant)
    points = np.asarray(points, dtype=np.float64)
    v = points - np.asarray(tail, dtype=np.float64)
    m = np.asarray(head, dtype=np.float64) - np.asarray(tail, dtype=np.float64)
    r = np.sqrt(np.einsum("ij,ij->i", v, v))
    cos_zone = np.cos(np.radians(zone))
    with np.errstate(invalid="ignore", divide="ignore"):
        cos_mu = (v @ m) / (r * np.linalg.norm(m))
        radial = np.where(r < fall_start, 1.0,
                          np.cos((r - fall_start) / (fall_end - fall_start) * (np.pi / 2)))
    inside = (r > 0) & (cos_mu >= cos_zone) & (r <= fall_end)
    factor = np.where(inside, a * (1.0 - cos_mu / cos_zone) * radial, 0.0)
    return factor[:, None] * v


def _ellipse_coordinates(points, centre, major_axis, normal):
    """Local in-plane coordinates (x along the major axis, y along the minor) and the frame."""
    n = _unit(normal)
    ex = np.asarray(major_axis, dtype=np.float64)
    ex = _unit(ex - (ex @ n) * n)
    ey = np.cross(n, ex)
    rel = np.asarray(points, dtype=np.float64) - np.asarray(centre, dtype=np.float64)
    return rel @ ex, rel @ ey, ex, ey, n


def sphincter_mouth(points, centre, major_axis, normal, semi_major, semi_minor, bulge,
                    a=1.0, unit=1.0, variant="smooth", margin=0.1):
    """Mouth sphincter (eqs 1-5): in-plane pull toward the centre plus a bulge along the normal."""
    _check_variant(variant)
    x, y, ex, ey, n = _ellipse_coordinates(points, centre, major_axis, normal)
    lx, ly = float(semi_major), float(semi_minor)
    rho = np.sqrt((x / lx) ** 2 + (y / ly) ** 2)
    f = 1.0 - rho                                   # eq 3
    d = np.sqrt(x * x + y * y)
    g = d / lx                                      # eq 4
    inside = f > 0
    if variant == "paper":
        D = np.where(inside & (d > ly), f * g, 0.0)  # eq 2
        z = np.where(inside, (1.0 - f * g) / bulge, 0.0)  # eq 5
    else:
        ramp = smoothstep((d - ly * (1.0 - margin)) / (2.0 * margin * ly))
        D = np.where(inside, f * g * ramp, 0.0)
        z = np.where(inside, (1.0 - f * g) / bulge * smoothstep(f / margin), 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        pull = np.where(d > 0, -a * unit * D / d, 0.0)   # eq 1: unit vector from P toward c
    return pull[:, None] * (x[:, None] * ex + y[:, None] * ey) + (a * unit * z)[:, None] * n


def sphincter_eye(points, centre, major_axis, normal, semi_major, semi_minor, bulge,
                  a=1.0, unit=1.0, variant="smooth", margin=0.1):
    """Eye sphincter (eqs 6-9): points converge to the major axis (squint), plus the eq-5 bulge.

    Per unit activation a point moves at most |y| / 2, so up to activation 2.0 no lid crosses the axis.
    """
    _check_variant(variant)
    x, y, ex, ey, n = _ellipse_coordinates(points, centre, major_axis, normal)
    lx, ly = float(semi_major), float(semi_minor)
    rho = np.sqrt((x / lx) ** 2 + (y / ly) ** 2)
    inside = rho < 1.0
    ay = np.abs(y)
    D = (1.0 - ay / ly) * (ay / ly)                 # eqs 7-9, f = 1 - |y|/ly
    step = np.minimum(unit * D, ay / EYE_MAX_ACTIVATION)
    z = (1.0 - D) / bulge
    taper = 1.0 if variant == "paper" else smoothstep((1.0 - rho) / margin)
    step = np.where(inside, step * taper, 0.0)
    z = np.where(inside, z * taper, 0.0)
    return (-a * step * np.sign(y))[:, None] * ey + (a * unit * z)[:, None] * n


def sheet(points, attachment, insertion, length, width, strength=1.0,
          a=1.0, unit=1.0, variant="smooth", margin=0.1):
    """Sheet muscle (eqs 10-15): points in the rectangle move toward the attachment line."""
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
    lam_n = np.clip(lam, 0.0, None) ** n
    with np.errstate(invalid="ignore", divide="ignore"):
        far = np.cos((lam_n - 1.0) / (delta ** n - 1.0) * (np.pi / 2))
    D = np.where(lam <= 1.0, np.cos((1.0 - lam_n) * (np.pi / 2)), far)  # eq 11
    half = 0.5 * float(width)
    inside = (lam >= 0) & (lam <= delta) & (lateral <= half)
    if variant == "smooth":
        D = D * smoothstep((half - lateral) / (margin * half))
    D = np.where(inside, D, 0.0)
    return (-a * unit * D)[:, None] * u             # eq 10: toward the attachment line
