"""Jaw (eqs 16-19, corrected): weighted rotation about the left-right axis through a pivot."""
from __future__ import annotations

import numpy as np

from .muscles import hermite, smootherstep

SIDE_FALLOFF = 2.0  # rounded shape: the band is this much wider one half-width beyond the corners
CAVITY_DEPTH = 0.75  # of the half depth behind the corners: where the cavity's floor moves whole
CORNER_SHARE_RUN = 0.5  # with a corner drop: the upper lip's share rises over the last 2 x this of the half-width
CORNER_ROUND = 0.3  # fixed corners: the last 2 x this of the half-width rounds (C1) into the corner
LIP_SPLIT = 0.65  # the lips' rises (rise()): gentler over the middle 0.65 of the half-width, where the lips are tall
CORNER_SHARE_WIDEN = 4.0  # with a corner drop: above the line the share's fade height grows from falloff to
# SIDE_FALLOFF x falloff over this many half-widths past the corners (1 = the band: folded beside the ala)


def cross_matrix(axis) -> np.ndarray:
    """K with K v = k x v for the unit vector k along `axis`."""
    k = np.asarray(axis, dtype=np.float64)
    k = k / np.linalg.norm(k)
    return np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])


def rotation_matrix(axis, degrees: float) -> np.ndarray:
    """Right-handed rotation by `degrees` about `axis` (Rodrigues); about +x it is eq 17's rotation."""
    theta = np.radians(degrees)
    cross = cross_matrix(axis)
    return np.eye(3) + np.sin(theta) * cross + (1.0 - np.cos(theta)) * (cross @ cross)


def opening_heights(lateral_coords, corners_2d, middle_2d):
    """Height of the mouth-opening line at each lateral coordinate (flat beyond the corners)."""
    order = np.argsort(corners_2d[:, 0])
    c0, c1 = corners_2d[order[0]], corners_2d[order[1]]
    xs = np.array([c0[0], middle_2d[0], c1[0]])
    ys = np.array([c0[1], middle_2d[1], c1[1]])
    return np.interp(lateral_coords, xs, ys), c0, c1


def rise(s, split=0.5):
    """C1 rise from 0 (slope 0) at s <= 0 to 1 (slope 0) at s >= 1: two parabolas meeting at `split`
    (0.5: the least largest curvature, 4; further out: curvature 2 / split before it, 2 / (1 - split) after)."""
    s = np.clip(s, 0.0, 1.0)
    return np.where(s < split, s * s / split, 1.0 - (1.0 - s) ** 2 / (1.0 - split))


def jaw_weights(points, corners, middle, up, forward, margin, falloff, roundness=0.0, cavity=None, corner_drop=0.0):
    """Region and weight rule: (indices of jaw vertices, their weights in [0, 1]).

    The opening line runs corner - middle - corner in the front plane (lateral, up), flat beyond
    the corners. A vertex is in the jaw if it lies more than `margin` below that line. Its weight
    mixes two rules, (1 - roundness) w_rays + roundness w_round:
    w_rays (the paper's rule): a C2 ramp (smootherstep) of the distance to the two rays running
    outward from the (margin-lowered) corners, over b; the lower lip drops as a V.
    w_round: with t the lateral position (-1 and 1 at the corners) and d the depth below the
    line, 1 - L(t) (1 - S(d / b)), S the C2 ramp, L(t) = rise(t, LIP_SPLIT) (two parabolas, C1,
    slope 0 at the middle and at the corners, 1 beyond; with fixed corners, corner_drop 0, t^2
    rounded C1 into 1 over the last 2 CORNER_ROUND): the lower lip drops as a rounded U, its
    middle and the chin below it move whole.
    c = `corner_drop`: w = s + (1 - s) w_rule with s = r c below the line and r c K(t) (1 - S(h / b))
    at height h above it (K = rise(t): 0 at the upper lip's middle, 1 at and beyond the corners; S over
    b_s, which grows from falloff to SIDE_FALLOFF x falloff over CORNER_SHARE_WIDEN half-widths past the corners):
    the corners go down c of the way with the jaw, the upper lip near them follows, the corner
    is one weight on both lips (no tear) and the lower lip's bend is 1 - c of what it was. b = falloff between the corners, growing (C2) to SIDE_FALLOFF x falloff
    one half-width beyond them (a wide band on the jaw's sides, which shades smoothly).
    Both are 0 at the corners and continuous everywhere except across the opening between them.
    `cavity` (vertex indices of a mouth cavity joined to the lips' inner edges, or None): there
    the cut at the line becomes a C2 ramp S((line - height) / b_c + 1/2), b_c = half the depth
    behind the mouth corners (0 at the lips, so the lip edges keep the step), and deeper than the
    lips the corner rule gives way to 1, so the cavity's floor goes with the jaw whole, its roof
    stays and the strip between them stretches.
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
    depth = heights - margin - p2[:, 1]
    if roundness > 0.0:
        if corner_drop > 0.0:
            L = rise(t, LIP_SPLIT)
        else:  # fixed corners (the Waters rig): t^2, rounded C1 into the corner over the last 2 CORNER_ROUND
            t0 = 1.0 - 2.0 * CORNER_ROUND
            L = np.where(t < t0, t * t, np.where(t < 1.0, hermite(t, t0, 1.0, t0 * t0, 2.0 * t0, 1.0, 0.0), 1.0))
        weight += roundness * (1.0 - L * (1.0 - smootherstep(depth / band)))
    weight = np.clip(weight, 0.0, 1.0)
    share_height = falloff * (1.0 + (SIDE_FALLOFF - 1.0) * smootherstep((t - 1.0) / CORNER_SHARE_WIDEN))
    # the corners' share rB: continuous across the line beyond and at the corners (no tear)
    share = roundness * corner_drop * np.where(
        below, 1.0, rise((t - 1.0) / (2.0 * CORNER_SHARE_RUN) + 1.0, LIP_SPLIT) * (1.0 - smootherstep(-depth / share_height)))
    rule = weight
    weight = share + (1.0 - share) * np.where(below, rule, 0.0)
    inside = below | (share > 0)
    if cavity is not None and len(cavity):
        cavity = np.asarray(cavity, dtype=np.int64)
        depth = np.clip(0.5 * (c2_forward(corners, forward) - np.asarray(points)[cavity] @ forward), 0.0, None)
        drop = heights[cavity] - margin - p2[cavity, 1]
        with np.errstate(divide="ignore", invalid="ignore"):
            ramp = np.where(depth > 0, smootherstep(drop / np.where(depth > 0, depth, 1.0) + 0.5), (drop > 0) * 1.0)
        # deep in the cavity the floor moves whole: the corner rule gives way to 1 (C2 in depth)
        rule = rule[cavity]
        lip = share[cavity] * (1.0 - smootherstep(depth / CAVITY_DEPTH))  # the lips' share, not the roof
        floor = (rule + (1.0 - rule) * smootherstep(depth / CAVITY_DEPTH)) * ramp
        weight[cavity] = lip + (1.0 - lip) * floor
        inside = inside.copy()
        inside[cavity] = True
    index = np.flatnonzero(inside & (weight > 0))
    return index, weight[index]


def c2_forward(corners, forward):
    """Mean forward coordinate of the corners."""
    return float(np.mean(np.asarray(corners, dtype=np.float64) @ forward))


def bounded(points, faces, index, weight, up, forward, floor=None, back=None, fade=1.5):
    """The weights faded out along the skin past the jaw proper (the neck, the back of a whole head).

    Behind `back` a vertex is scaled by S(1 - b / fade), b its depth behind that point (toward
    the ears and the back of the head). The jaw proper is the region's vertices at or above the
    height of `floor` (either may be None); every jaw vertex below it is scaled by S(1 - g / fade),
    g its shortest path over the mesh edges (`faces`) to the jaw proper, so the chin's motion
    spreads over `fade` of skin under the chin and down the neck instead of folding there.
    Vertices whose weight becomes 0 are dropped.
    """
    if floor is None and back is None:
        return index, weight
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra
    up = np.asarray(up, dtype=np.float64) / np.linalg.norm(up)
    forward = np.asarray(forward, dtype=np.float64)
    forward = forward - (forward @ up) * up
    forward = forward / np.linalg.norm(forward)
    points = np.asarray(points, dtype=np.float64)
    p = points[index]
    proper = np.ones(len(index), dtype=bool)
    if floor is not None:
        proper &= p @ up >= np.asarray(floor) @ up
    if back is not None:  # a plane: the graph distance's kinks folded the jaw's sides toward the ears
        weight = weight * smootherstep(1.0 - np.clip(np.asarray(back) @ forward - p @ forward, 0.0, None) / fade)
    if proper.all():
        keep = weight > 0
        return index[keep], weight[keep]
    local = np.full(len(points), -1)
    local[index] = np.arange(len(index))
    edges = local[np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])]
    edges = edges[(edges >= 0).all(axis=1)]
    lengths = np.linalg.norm(p[edges[:, 0]] - p[edges[:, 1]], axis=1)
    graph = coo_matrix((lengths, (edges[:, 0], edges[:, 1])), shape=(len(index), len(index))).tocsr()
    if proper.any():
        dist = dijkstra(graph, directed=False, indices=np.flatnonzero(proper), min_only=True, limit=fade + FLOOR_SMOOTH)
        dist = smoothed(p, np.minimum(dist, fade + FLOOR_SMOOTH), p @ up < np.asarray(floor) @ up + FLOOR_SMOOTH)
    else:
        dist = np.full(len(index), np.inf)
    w = np.asarray(weight, dtype=np.float64) * smootherstep(1.0 - dist / fade)
    if floor is not None:
        w = w * _above_open_end(points, faces, p, up, np.asarray(floor) @ up)
    keep = w > 0
    return index[keep], w[keep]


FLOOR_SMOOTH = 1.0  # the floor fade's graph distance is averaged over this radius (smoothed): its ridges,
# where the shortest paths from the two sides of the jaw meet (the throat's midline), were C0 folds


def smoothed(points, values, where, radius=FLOOR_SMOOTH):
    """`values` at the points `where` replaced by their average over the points within `radius`, weighted
    by the C2 bump (1 - (r / radius)^2)^3: a distance field's ridges (C0) become C2 bends of width radius."""
    from scipy.spatial import cKDTree
    sel = np.flatnonzero(where)
    if not len(sel) or radius <= 0:
        return values
    tree = cKDTree(points)
    pairs = cKDTree(points[sel]).sparse_distance_matrix(tree, radius, output_type="coo_matrix")
    k = (1.0 - (pairs.data / radius) ** 2) ** 3
    num = np.bincount(pairs.row, weights=k * values[pairs.col], minlength=len(sel))
    den = np.bincount(pairs.row, weights=k, minlength=len(sel)) + 1.0  # + the point itself (distance 0)
    out = np.array(values, dtype=np.float64)
    out[sel] = (num + values[sel]) / den
    return out


NECK_CLEAR = 0.5  # the jaw weight is 0 this far above the open end of the skin below the floor (the neck's end)
NECK_RAMP = 2.0    # ... and rises (C2) to full over this height


def _above_open_end(points, faces, p, up, floor_height):
    """S((h - top - NECK_CLEAR) / NECK_RAMP) for the points p: h their height, top the highest vertex of
    the skin's open boundary below the floor (the neck's end), so the neck's end never moves with the
    jaw; 1 where the skin has no open end below the floor."""
    edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    unique, counts = np.unique(edges, axis=0, return_counts=True)
    ends = np.unique(unique[counts == 1])
    heights = points[ends] @ up if len(ends) else np.zeros(0)
    heights = heights[heights < floor_height]
    if not len(heights):
        return np.ones(len(p))
    return smootherstep((p @ up - heights.max() - NECK_CLEAR) / NECK_RAMP)


def least_bend_levers(points, faces, index, weight, pivot, axis, up, floor):
    """(positions in `index`, (2, 3, k) corrections) of the jaw vertices below the floor.

    The jaw moves vertex i by (R - I) L_i = sin(t) K L_i + (1 - cos(t)) K^2 L_i, K the axis's cross
    matrix and L_i = w_i (p_i - pivot) its lever. Below the floor both fields K L and K^2 L are
    replaced by their least-bend extension (bend.py) from the jaw proper's values to 0 outside the
    region, in the plane of the turn, so the chin's turn dies out down the neck without a crease
    under the chin: the weight's fade alone turned the under-chin with the jaw while it pushed the
    throat's top back (an S-bend of +23 and -32 degrees there at AU27).
    """
    from .bend import least_bend
    up = np.asarray(up, dtype=np.float64) / np.linalg.norm(up)
    points = np.asarray(points, dtype=np.float64)
    below = np.zeros(len(points), dtype=bool)
    below[index] = points[index] @ up < np.asarray(floor) @ up
    if not below.any():
        return np.zeros(0, dtype=np.int64), np.zeros((2, 3, 0))
    near = below.copy()  # the faces within three rings of the region below the floor
    for _ in range(3):
        near[faces[near[faces].any(axis=1)].ravel()] = True
    sub = faces[near[faces].all(axis=1)]
    used = np.unique(sub)
    local = np.full(len(points), -1)
    local[used] = np.arange(len(used))
    lever = np.zeros((len(points), 3))
    lever[index] = weight[:, None] * (points[index] - np.asarray(pivot))
    k = np.asarray(axis, dtype=np.float64) / np.linalg.norm(axis)
    cross = cross_matrix(k)
    fields = [lever[used] @ m.T for m in (cross, cross @ cross)]
    plane = np.linalg.svd(np.eye(3) - np.outer(k, k))[0][:, :2]
    free = below[used]
    solved = least_bend(points[used], local[sub], free, fields, plane)
    pos = np.full(len(points), -1)
    pos[index] = np.arange(len(index))
    return pos[used[free]], np.stack([(s - f[free]).T for s, f in zip(solved, fields)])


def apply_overrides(index, weight, overrides, n_vertices):
    """Replace or add explicit per-vertex weights; drops vertices whose weight becomes 0."""
    full = np.zeros(n_vertices)
    full[index] = weight
    for vertex, w in overrides:
        full[int(vertex)] = float(w)
    index = np.flatnonzero(full > 0)
    return index, full[index]


def add_levers(step, levers, degrees):
    """Add the least-bend corrections (least_bend_levers) at `degrees` to a (3, k) jaw step, in place."""
    if levers is not None and len(levers[0]):
        t = np.radians(degrees)
        step[:, levers[0]] += np.sin(t) * levers[1][0] + (1.0 - np.cos(t)) * levers[1][1]
    return step


def rotate_jaw(positions, index, weight, pivot, axis, degrees, levers=None):
    """Eqs 17-19: rotate the jaw vertices about the axis through `pivot`, blended by weight (in place);
    `levers`: the least-bend corrections below the floor (smooth variant)."""
    if degrees == 0.0 or len(index) == 0:
        return positions
    turn = rotation_matrix(axis, degrees) - np.eye(3)  # p' - P = (R - I)(P - pivot)
    p = positions[index]
    step = (weight[:, None] * ((p - pivot) @ turn.T)).T
    positions[index] = p + add_levers(step, levers, degrees).T
    return positions
