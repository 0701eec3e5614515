"""Jaw (eqs 16-19, corrected): weighted rotation about the left-right axis through a pivot."""
from __future__ import annotations

import numpy as np

from .muscles import smootherstep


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


def jaw_weights(points, corners, middle, up, forward, margin, falloff, lateral_falloff=None):
    """Region and weight rule: (indices of jaw vertices, their weights in [0, 1]).

    The opening line runs corner - middle - corner in the front plane (lateral, up), flat beyond
    the corners. A vertex is in the jaw if it lies more than `margin` below that line. Its weight
    is a C2 ramp (smootherstep) of its scaled distance to the two rays that run outward from the
    (margin-lowered) corners: depth below a ray over `falloff`, and between the corners the
    offset from the corner with its lateral part over `lateral_falloff` (default `falloff`; a
    shorter one lets the lower lip drop nearly whole, a rounded opening rather than a V). 0 at the
    corners, continuous everywhere except across the opening between the corners.
    """
    lateral_falloff = falloff if lateral_falloff is None else lateral_falloff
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
    c0 = c0 - [0.0, margin]
    c1 = c1 - [0.0, margin]
    scale = np.array([lateral_falloff, falloff])
    depth0, depth1 = np.abs(p2[:, 1] - c0[1]) / falloff, np.abs(p2[:, 1] - c1[1]) / falloff
    to_ray0 = np.where(p2[:, 0] < c0[0], depth0, np.hypot(*((p2 - c0) / scale).T))
    to_ray1 = np.where(p2[:, 0] > c1[0], depth1, np.hypot(*((p2 - c1) / scale).T))
    weight = smootherstep(np.minimum(to_ray0, to_ray1))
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
