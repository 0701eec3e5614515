"""Inside the mouth: the cavity joined to the lip edges, the teeth and the tongue (pure numpy).

The cavity is a sealed pocket: rings of vertices run from the lip edges (ring 0, the skin's own
mouth-opening loop) back over the inner lips, the gums and the palate (upper half) or the floor
(lower half) to the throat, where the two halves share one ring on the mouth-opening line. So the
skin and the cavity are one surface without a hole, the upper half lies above the opening line
and the lower half below it (the jaw carries it). Teeth and tongue are closed meshes inside it.
"""
from __future__ import annotations

import numpy as np

# Rings behind the lip edge: (half width, height above/below the line (upper, lower), depth, how
# much the depth follows the lip edge's own curve (1) or a flat arch (0), arch curvature).
CAVITY_RINGS = (
    (1.38, 0.16, 0.16, 0.14, 1.0, 0.0),  # the inner roll of the lips (steeper than a 0.10 x 0.18 roll:
    # the lip edge folds less sharply under the jaw and the lip muscles)
    (1.50, 0.36, 0.36, 0.52, 1.0, 0.0),  # the inner lip surface
    (1.85, 0.98, 0.98, 0.80, 0.6, 0.30),  # the bottom of the vestibule, in front of the gums
    (2.10, 1.10, 1.04, 1.45, 0.0, 0.34),  # over the teeth: gums and the front of the palate
    (2.15, 1.00, 1.04, 2.45, 0.0, 0.30),  # the palate and the floor of the mouth
    (1.70, 0.72, 0.72, 3.40, 0.0, 0.30),  # the soft palate, the root of the tongue
)
SEAL = (1.05, 4.0, 0.30)
LINE_CLEARANCE = 1e-5  # half width, depth, arch curvature of the throat ring
TEETH_FRONT = 0.58  # the upper incisors' front face lies this far behind the upper lip edge
UPPER_TEETH = ((0.50, 0.62, 0.20), (0.40, 0.54, 0.19), (0.44, 0.60, 0.28), (0.40, 0.50, 0.34), (0.40, 0.46, 0.36))
LOWER_TEETH = ((0.32, 0.50, 0.18), (0.35, 0.50, 0.19), (0.40, 0.55, 0.26), (0.40, 0.47, 0.32), (0.42, 0.44, 0.35))
UPPER_OVERBITE = 0.14  # the upper incisal edges reach this far below the opening line, in front of the lower ones
LOWER_BEHIND = 0.25  # the lower incisors' front face lies this far behind the upper ones' (they bite behind them)
LOWER_OVERLAP = 0.16  # the lower incisal edges reach this far above the opening line, behind the upper teeth
LOWER_REACH = (1.0, 1.0, 0.6, 0.0, 0.0)  # per tooth from the midline: 1 overlaps (incisors), 0 meets edge to edge
TOOTH_TILT = (np.radians(12.0), np.radians(18.0))  # (upper, lower): the front teeth lean their edges forward


def _section(f):
    """Height profile of the cavity across the mouth (1 in the middle, 0 at the corners)."""
    return np.sqrt(np.clip(1.0 - f ** 4, 0.0, 1.0))


def cavity(upper_ring, lower_ring, corners, positions, line_y):
    """Vertices and triangles of the cavity behind the lip loop.

    upper_ring / lower_ring: vertex ids of the upper / lower lip edge copies (ordered by +x),
    corners: (right, left) corner vertex ids, positions: the skin vertices. Returns
    (new vertices (n, 3), triangles (m, 3) using ids >= len(positions) for new vertices).
    """
    base = len(positions)
    upper_ring = np.asarray(upper_ring)
    lower_ring = np.asarray(lower_ring)
    columns = len(upper_ring) + 2
    right, left = positions[corners[0]], positions[corners[1]]
    half = 0.5 * (left[0] - right[0])
    edge_x = positions[upper_ring, 0]
    f = np.concatenate([[-1.0], edge_x / half, [1.0]])
    edge_z = np.concatenate([[right[2]], 0.5 * (positions[upper_ring, 2] + positions[lower_ring, 2]), [left[2]]])
    centre_z = float(np.interp(0.0, f, edge_z))
    new = []

    def ring(width, height, depth, follow, curve):
        x = f * width
        flat = centre_z - depth - curve * x * x
        z = follow * (edge_z - depth) + (1.0 - follow) * flat
        y = line_y + height * _section(f)
        # the corners and the throat ring sit a hair above the opening line, so that the jaw's
        # "below the line" test keeps them fixed in float32 (a mesh file) as in float64
        y = np.where(np.abs(y - line_y) < 1e-9, line_y + LINE_CLEARANCE, y)
        return np.stack([x, y, z], axis=1)

    ids_upper, ids_lower = [], []
    for width, up, low, depth, follow, curve in CAVITY_RINGS:
        top = ring(width, up, depth, follow, curve)
        bottom = ring(width, -low, depth, follow, curve)
        start = base + sum(len(a) for a in new)
        new.append(top)
        upper_ids = start + np.arange(columns)
        lower_ids = np.concatenate([[upper_ids[0]], start + columns + np.arange(columns - 2), [upper_ids[-1]]])
        new.append(bottom[1:-1])
        ids_upper.append(upper_ids)
        ids_lower.append(lower_ids)
    width, depth, curve = SEAL
    start = base + sum(len(a) for a in new)
    new.append(ring(width, 0.0, depth, 0.0, curve))
    seal = start + np.arange(columns)
    edge_upper = np.concatenate([[corners[0]], upper_ring, [corners[1]]])
    edge_lower = np.concatenate([[corners[0]], lower_ring, [corners[1]]])
    # one strip of rows, bottom to top: lower lip edge .. throat seal .. upper lip edge
    rows = [edge_lower] + ids_lower + [seal] + ids_upper[::-1] + [edge_upper]
    tris = []
    for below, above in zip(rows[:-1], rows[1:]):
        bl, br, tl, tr = below[:-1], below[1:], above[:-1], above[1:]
        tris.append(np.stack([bl, br, tr], axis=1))
        tris.append(np.stack([bl, tr, tl], axis=1))
    tris = np.concatenate(tris)
    # the corner column: the same vertex in the upper and lower halves of a ring makes the
    # outermost quads of the strip triangles with a repeated vertex; drop those
    ok = (tris[:, 0] != tris[:, 1]) & (tris[:, 1] != tris[:, 2]) & (tris[:, 0] != tris[:, 2])
    return np.concatenate(new), tris[ok]


def _uv_solid(n_lat, n_lon):
    """Unit sphere as latitude/longitude rings plus two poles: (directions, triangles), outward."""
    lat = np.linspace(0.0, np.pi, n_lat + 2)[1:-1]
    lon = np.linspace(0.0, 2.0 * np.pi, n_lon, endpoint=False)
    la, lo = np.meshgrid(lat, lon, indexing="ij")
    ring = np.stack([np.sin(la) * np.cos(lo), np.cos(la), np.sin(la) * np.sin(lo)], axis=-1).reshape(-1, 3)
    points = np.concatenate([[[0.0, 1.0, 0.0]], ring, [[0.0, -1.0, 0.0]]])
    idx = 1 + np.arange(n_lat * n_lon).reshape(n_lat, n_lon)
    nxt = np.roll(idx, -1, axis=1)
    tris = [np.stack([np.zeros(n_lon, int), nxt[0], idx[0]], axis=1)]
    a, b, c, d = idx[:-1], nxt[:-1], idx[1:], nxt[1:]
    tris.append(np.stack([a.ravel(), b.ravel(), d.ravel()], axis=1))
    tris.append(np.stack([a.ravel(), d.ravel(), c.ravel()], axis=1))
    last = len(points) - 1
    tris.append(np.stack([idx[-1], nxt[-1], np.full(n_lon, last)], axis=1))
    return points, np.concatenate(tris)


def _super(points, exponent):
    """Bend unit-sphere directions toward a rounded box (a superellipsoid)."""
    return np.sign(points) * np.abs(points) ** exponent


def _arch(front_z, curve, widths, gap=0.025):
    """Centre (x, z) and outward normal of each tooth along the parabolic arch z = front_z - curve x^2."""
    x = np.linspace(0.0, 3.0, 3001)
    z = front_z - curve * x * x
    s = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(z)))])
    ends = np.cumsum([w + gap for w in widths])
    centres = ends - np.asarray(widths) / 2 - gap / 2
    cx, cz = np.interp(centres, s, x), np.interp(centres, s, z)
    normal = np.stack([2 * curve * cx, np.ones_like(cx)], axis=1)
    return cx, cz, normal / np.linalg.norm(normal, axis=1, keepdims=True)


def teeth(front_z, line_y, upper: bool, n_lat, n_lon, per_side=5):
    """One row of teeth (`per_side` each side of the midline) as rounded boxes: (vertices, triangles, count)."""
    table = (UPPER_TEETH if upper else LOWER_TEETH)[:per_side]
    widths = [t[0] for t in table]
    curve = 0.40 if upper else 0.46
    cx, cz, normal = _arch(front_z, curve, widths)
    unit, tri = _uv_solid(n_lat, n_lon)
    box = _super(unit, 0.45)
    verts, faces = [], []
    for side in (1.0, -1.0):
        for rank, ((width, height, thick), x, z, n) in enumerate(zip(table, cx, cz, normal)):
            across = np.array([n[1], 0.0, -n[0]])  # along the arch, outward for side +1
            out = np.array([side * n[0], 0.0, n[1]])
            along = np.array([side * across[0], 0.0, across[2]])
            local = box * [0.5 * width, 0.5 * height, 0.5 * thick]
            if upper:
                centre_y = line_y - UPPER_OVERBITE + 0.5 * height
            else:
                # the incisors bite behind the upper ones, the back teeth meet the upper ones' edges
                reach = LOWER_REACH[min(rank, len(LOWER_REACH) - 1)]
                top = line_y - UPPER_OVERBITE - 0.02 + reach * (LOWER_OVERLAP + UPPER_OVERBITE + 0.02)
                centre_y = top - 0.5 * height
            centre = np.array([side * x, centre_y, z]) - out * 0.5 * thick
            # incisal edges thinner than the crown: taper the thickness toward the bite
            edge = (local[:, 1] / (0.5 * height)) * (-1.0 if upper else 1.0)  # 1 at the bite, -1 at the root
            local[:, 2] *= 0.8 - 0.2 * np.clip(edge, -1, 1)
            # the front teeth lean forward (less toward the molars): the edge ahead of the root
            lean = (TOOTH_TILT[0] if upper else TOOTH_TILT[1]) * max(0.0, 1.0 - 0.3 * rank)
            s = -1.0 if upper else 1.0
            up = np.array([0.0, np.cos(lean), 0.0]) + out * (s * np.sin(lean))
            front = out * np.cos(lean) - np.array([0.0, s * np.sin(lean), 0.0])
            p = centre + local[:, :1] * along + local[:, 1:2] * up + local[:, 2:3] * front
            if side < 0:  # mirrored frame: keep the winding outward
                faces.append(tri[:, ::-1] + sum(len(v) for v in verts))
            else:
                faces.append(tri + sum(len(v) for v in verts))
            verts.append(p)
    return np.concatenate(verts), np.concatenate(faces), 2 * len(table)


def tongue(front_z, line_y, n_lat, n_lon):
    """The tongue: a flattened ellipsoid with a shallow groove, resting on the floor of the mouth."""
    unit, tri = _uv_solid(n_lat, n_lon)
    radii = np.array([0.92, 0.28, 1.12])
    p = unit * radii
    p[:, 1] -= 0.06 * np.exp(-((p[:, 0] / 0.25) ** 2)) * (unit[:, 1] > 0)  # the midline groove
    p[:, 1] *= np.where(unit[:, 1] > 0, 1.0, 0.7)  # flatter underneath
    centre = np.array([0.0, line_y - 0.42, front_z - 0.5 - radii[2]])
    return p + centre, tri
