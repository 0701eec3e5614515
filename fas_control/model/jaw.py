"""Jaw (eqs 16-19, corrected): weighted rotation about the left-right axis through a pivot."""
from __future__ import annotations

import numpy as np

from .muscles import hermite, smootherstep

SIDE_FALLOFF = 2.0  # rounded shape: the band is this much wider one half-width beyond the corners
CORNER_ROUND = 0.3  # rounded shape: the last 2 x this of the half-width rounds (C1) into the corner


def rotation_matrix(axis, degrees: float) -> np.ndarray:
    """Right-handed rotation by `degrees` about `axis` (Rodrigues); about +x it is eq 17's rotation."""
    k = np.asarray(axis, dtype=np.float64)
    k = k / np.linalg.norm(k)
    theta = np.radians(degrees)
    cross = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + np.sin(theta) * cross + (1.0 - np.cos(theta)) * (cross @ cross)


def opening_heights(lateral_coords, corners_2d, middle_2d):
    """Height of the mouth-opening line at each lateral coordinate (flat beyond the corners)."""
    order = np.argsort(corners_2d[:, 0])
    c0, c1 = corners_2d[order[0]], corners_2d[order[1]]
    xs = np.array([c0[0], middle_2d[0], c1[0]])
    ys = np.array([c0[1], middle_2d[1], c1[1]])
    return np.interp(lateral_coords, xs, ys), c0, c1


def jaw_weights(points, corners, middle, up, forward, margin, falloff, roundness=0.0):
    """Region and weight rule: (indices of jaw vertices, their weights in [0, 1]).

    The opening line runs corner - middle - corner in the front plane (lateral, up), flat beyond
    the corners. A vertex is in the jaw if it lies more than `margin` below that line. Its weight
    mixes two rules, (1 - roundness) w_rays + roundness w_round:
    w_rays (the paper's rule): a C2 ramp (smootherstep) of the distance to the two rays running
    outward from the (margin-lowered) corners, over b; the lower lip drops as a V.
    w_round: with t the lateral position (-1 and 1 at the corners) and d the depth below the
    line, 1 - L(t) (1 - S(d / b)), L(t) = t^2 rounded C1 into 1 at the corners and 1 beyond, S
    the C2 ramp: the lower lip drops as a parabola (a rounded opening), its middle and the chin
    below it move whole. b = falloff between the corners, growing (C2) to SIDE_FALLOFF x falloff
    one half-width beyond them (a wide band on the jaw's sides, which shades smoothly).
    Both are 0 at the corners and continuous everywhere except across the opening between them.
    """
    up = np.asarray(up, dtype=np.float64) / np.linalg.norm(up)
    forward = np.asarray(forward, dtype=np.float64)
    forward = forward - (forward @ up) * up
    forward = forward / np.linalg.norm(forward)
    lateral = np.cross(up, forward)
    basis = np.stack([lateral, up], axis=1)
    p2 = np.asarray(points, dtype=np.float64) @ basis
    c2 = np.asarray(corners, dtype=np.float64) @ basis
    m2 = np.asarray(middle, dtype=np.float64) @ basis
    heights, c0, c1 = opening_heights(p2[:, 0], c2, m2)
    below = p2[:, 1] < heights - margin
    weight = np.zeros(len(p2))
    half = 0.5 * (c1[0] - c0[0])
    t = np.abs(p2[:, 0] - 0.5 * (c0[0] + c1[0])) / half
    band = falloff * (1.0 + (SIDE_FALLOFF - 1.0) * smootherstep(t - 1.0))  # wider on the jaw's sides
    if roundness < 1.0:
        r0, r1 = c0 - [0.0, margin], c1 - [0.0, margin]
        to_ray0 = np.where(p2[:, 0] < r0[0], np.abs(p2[:, 1] - r0[1]), np.hypot(*(p2 - r0).T))
        to_ray1 = np.where(p2[:, 0] > r1[0], np.abs(p2[:, 1] - r1[1]), np.hypot(*(p2 - r1).T))
        weight += (1.0 - roundness) * smootherstep(np.minimum(to_ray0, to_ray1) / band)
    if roundness > 0.0:
        t0 = 1.0 - 2.0 * CORNER_ROUND
        L = np.where(t < t0, t * t, np.where(t < 1.0, hermite(t, t0, 1.0, t0 * t0, 2.0 * t0, 1.0, 0.0), 1.0))
        depth = heights - margin - p2[:, 1]
        weight += roundness * (1.0 - L * (1.0 - smootherstep(depth / band)))
    weight = np.clip(weight, 0.0, 1.0)
    index = np.flatnonzero(below & (weight > 0))
    return index, weight[index]


def apply_overrides(index, weight, overrides, n_vertices):
    """Replace or add explicit per-vertex weights; drops vertices whose weight becomes 0."""
    full = np.zeros(n_vertices)
    full[index] = weight
    for vertex, w in overrides:
        full[int(vertex)] = float(w)
    index = np.flatnonzero(full > 0)
    return index, full[index]


def rotate_jaw(positions, index, weight, pivot, axis, degrees):
    """Eqs 17-19: rotate the jaw vertices about the axis through `pivot`, blended by weight (in place)."""
    if degrees == 0.0 or len(index) == 0:
        return positions
    turn = rotation_matrix(axis, degrees) - np.eye(3)  # p' - P = (R - I)(P - pivot)
    p = positions[index]
    positions[index] = p + weight[:, None] * ((p - pivot) @ turn.T)
    return positions
