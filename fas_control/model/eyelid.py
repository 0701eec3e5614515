"""Eyelid mechanism: the upper-lid skin turns about a horizontal axis through the eyeball centre.

Each lid vertex turns by its own angle, so the margin slides over the eyeball sphere. Closing
(`direction = "close"`, closure c = min(a, 1)): the margin at each lateral position s between the
corners turns down by c times the angle between it and the lower margin at the same s (measured
per frame from the current positions, so a squint first and a blink after still meet and never
cross), and its distance from the axis blends toward the lower margin's; at c = 1 the two
margins meet along a curve between the corners. Above the margin the turn fades (C2) to 0 over
`reach` (at the lid crease / brow), and it is blurred laterally in proportion to the height
above the margin, so the fade to 0 at the corners is smooth. Raising (`direction = "raise"`):
the same field turns the lid up by a * `degrees` at the middle, proportional to the closure
profile, limited so the skin above the margin never folds. Not linear in the activation, so the
deformer applies it after the muscles, in every combine mode, on the lid vertices only.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra

from ..errors import FasError
from .muscles import smootherstep

DIRECTIONS = ("close", "raise")
BLUR = 1.15           # lateral blur half-width per unit height above the margin
QUADRATURE = 15       # samples of the lateral blur
FADE_SLOPE = 1.875    # max |d/dt| of 1 - smootherstep(t)
RAISE_SAFETY = 0.6    # the raise turn stays below this fraction of the fold limit
DENSE_LIMIT = 200_000  # weights with at most this many entries are kept dense
CORNER_MIRROR = 0.15  # past each corner the mirrored lid turn fades out over this x the eye's width
CORNER_RAMP = 0.4     # ... and rises from the seam's height over this x the angular reach
RADIAL_START, RADIAL_END = 0.6, 1.5  # the turn fades out this far off the lid sphere (of its radius)


@dataclass
class EyelidField:
    """Precomputed per face: the lid vertices, the margin chains and the turn weights."""

    name: str
    direction: str
    index: np.ndarray          # lid vertices (k,)
    centre: np.ndarray
    frame: np.ndarray          # (3, 3): rows = axis (lateral), up, forward
    upper: np.ndarray          # upper margin chain vertices (K,), corner to corner
    lower: np.ndarray          # lower margin chain vertices (L,)
    weights: object            # (k, K) dense or CSR: fade and blur of the margin samples onto the lid
    raise_turn: np.ndarray     # (k,) radians at activation 1 (raise only)
    raise_limit: float         # largest safe raise turn at the margin (radians)
    plane: np.ndarray          # (3, 2): columns up, forward
    centre_yz: np.ndarray      # (2,): the centre's up, forward coordinates
    centre_local: np.ndarray   # (3,): the centre in frame coordinates


def _polar(points, centre, frame):
    rel = (points - centre) @ frame.T
    return rel[:, 0], np.arctan2(rel[:, 1], rel[:, 2]), np.hypot(rel[:, 1], rel[:, 2])


def _hat_matrix(s_query, s_nodes):
    """Sparse (len(s_query), len(s_nodes)) linear-interpolation weights, clamped at the ends."""
    n = len(s_nodes)
    s = np.clip(s_query, s_nodes[0], s_nodes[-1])
    j = np.clip(np.searchsorted(s_nodes, s, side="right") - 1, 0, n - 2)
    span = s_nodes[j + 1] - s_nodes[j]
    t = np.where(span > 0, (s - s_nodes[j]) / np.where(span > 0, span, 1.0), 0.0)
    rows = np.repeat(np.arange(len(s)), 2)
    cols = np.column_stack([j, j + 1]).ravel()
    vals = np.column_stack([1.0 - t, t]).ravel()
    return sp.csr_matrix((vals, (rows, cols)), shape=(len(s), n))


def _corner_mirror(s_query, h_query, s_nodes, reach):
    """Sparse weights of the margin samples mirrored about each corner, for queries beyond the
    corners: the skin past a corner turns with the lid beside it, fading (C2) to 0 over
    CORNER_MIRROR x the eye's width and rising (C2) from 0 at the margin's height over
    CORNER_RAMP x reach (so the corner and the skin at or below the seam never move)."""
    lo, hi = s_nodes[0], s_nodes[-1]
    past = np.where(s_query < lo, lo - s_query, np.where(s_query > hi, s_query - hi, 0.0))
    mirrored = np.where(s_query < lo, 2.0 * lo - s_query, 2.0 * hi - s_query)
    weight = ((past > 0) * (1.0 - smootherstep(past / (CORNER_MIRROR * (hi - lo))))
              * smootherstep(h_query / (CORNER_RAMP * reach)))
    return sp.diags(weight) @ _hat_matrix(mirrored, s_nodes)


def boundary_graph(faces, n_vertices):
    """Sparse symmetric graph of the mesh's boundary edges (edges used by one triangle)."""
    edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    uniq, counts = np.unique(edges, axis=0, return_counts=True)
    b = uniq[counts == 1]
    g = sp.coo_matrix((np.ones(len(b)), (b[:, 0], b[:, 1])), shape=(n_vertices, n_vertices))
    return (g + g.T).tocsr(), np.unique(b)


def boundary_chain(graph, vertices, start, end, avoid):
    """Boundary path start -> end that avoids vertex `avoid` (weighted by edge length)."""
    g = graph.tocoo()
    keep = (g.row != avoid) & (g.col != avoid)
    lengths = np.linalg.norm(vertices[g.row[keep]] - vertices[g.col[keep]], axis=1)
    w = sp.csr_matrix((lengths, (g.row[keep], g.col[keep])), shape=graph.shape)
    dist, pred = dijkstra(w, indices=start, return_predecessors=True)
    if not np.isfinite(dist[end]):
        return None
    path = [end]
    while path[-1] != start:
        path.append(int(pred[path[-1]]))
    return np.array(path[::-1])


def _surface_distance(vertices, faces, index, sources):
    """Shortest edge-path length from `sources` (positions in `index`) within the vertex set `index`."""
    local = np.full(len(vertices), -1)
    local[index] = np.arange(len(index))
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    edges = local[edges]
    edges = edges[(edges >= 0).all(axis=1)]
    lengths = np.linalg.norm(vertices[index[edges[:, 0]]] - vertices[index[edges[:, 1]]], axis=1)
    graph = sp.coo_matrix((lengths, (edges[:, 0], edges[:, 1])), shape=(len(index), len(index))).tocsr()
    dist = dijkstra(graph, directed=False, indices=sources, min_only=True)
    return np.where(np.isfinite(dist), dist, np.inf)


def build_eyelid(name, params, vertices, faces, landmarks, exclude=(), jaw_index=()):
    """An EyelidField for one aligned `eyelid` muscle on a face (`exclude`: vertices never moved)."""
    centre = np.asarray(params["centre"], dtype=np.float64)
    axis = np.asarray(params["axis"], dtype=np.float64)
    forward = np.asarray(params.get("forward", (0.0, 0.0, 1.0)), dtype=np.float64)
    axis = axis / np.linalg.norm(axis)
    up = np.cross(forward, axis)
    up /= np.linalg.norm(up)
    forward = np.cross(axis, up)
    frame = np.stack([axis, up, forward])
    graph, on_boundary = boundary_graph(faces, len(vertices))
    if len(on_boundary) == 0:
        raise FasError(f"muscle '{name}': the face has no openings, so there is no lid margin")
    bpos = vertices[on_boundary]
    inner_lm, outer_lm = params["corners"]
    snap = {}
    for key in (inner_lm, outer_lm, params["upper"], params["lower"]):
        if key not in landmarks:
            raise FasError(f"muscle '{name}': the face lacks landmark '{key}'")
        snap[key] = int(on_boundary[np.argmin(np.linalg.norm(bpos - vertices[landmarks[key]], axis=1))])
    width = np.linalg.norm(vertices[snap[inner_lm]] - vertices[snap[outer_lm]])
    for key in snap:
        if np.linalg.norm(vertices[snap[key]] - vertices[landmarks[key]]) > 0.25 * width:
            raise FasError(f"muscle '{name}': landmark '{key}' is not on a mesh opening (no lid margin there)")
    upper = boundary_chain(graph, vertices, snap[inner_lm], snap[outer_lm], snap[params["lower"]])
    lower = boundary_chain(graph, vertices, snap[inner_lm], snap[outer_lm], snap[params["upper"]])
    if upper is None or lower is None or snap[params["upper"]] not in upper:
        raise FasError(f"muscle '{name}': no eye opening runs from '{inner_lm}' over '{params['upper']}' "
                       f"to '{outer_lm}'")
    s_all, phi_all, rho_all = _polar(vertices, centre, frame)
    order_u = np.argsort(s_all[upper], kind="stable")
    upper = upper[order_u]
    lower = lower[np.argsort(s_all[lower], kind="stable")]
    s_u, phi_u, rho_u = s_all[upper], phi_all[upper], rho_all[upper]
    if np.any(np.diff(s_u) <= 0) or np.any(np.diff(s_all[lower]) <= 0):
        raise FasError(f"muscle '{name}': the lid margins are not single-valued along the axis")
    lower_at_upper = _hat_matrix(s_u, s_all[lower])
    rho_mean = float(rho_u.mean())
    reach = float(params["reach"]) / rho_mean       # angular reach above the margin
    # lid vertices: above the upper margin, within reach, near the eye laterally and radially
    height = phi_all - np.interp(s_all, s_u, phi_u)
    lateral_pad = BLUR * reach * rho_mean
    rho_ref = np.interp(s_all, s_u, rho_u)
    # off the lid sphere (the fold under the brow, the nose side) the turn fades out with the
    # radial offset: C2 from RADIAL_START to RADIAL_END (fractions of the lid radius)
    offset = np.abs(rho_all - rho_ref) / rho_mean
    radial = 1.0 - smootherstep((offset - RADIAL_START) / (RADIAL_END - RADIAL_START))
    cand = ((height >= 0.0) & (height < 2.0 * reach) & (s_all > s_u[0] - lateral_pad) & (s_all < s_u[-1] + lateral_pad)
            & (radial > 0) & (phi_all < 0.5 * np.pi))
    cand[list(exclude)] = False
    cand[list(jaw_index)] = False
    cand[lower] = False
    cand[upper] = True
    index = np.flatnonzero(cand)
    h = np.clip(height[index], 0.0, None)
    h[np.isin(index, upper)] = 0.0
    # the fade runs along the skin: graph distance from the upper margin over the lid region's
    # edges (a fold under the brow counts its full depth, so the stretch spreads over it)
    along = _surface_distance(vertices, faces, index, np.flatnonzero(np.isin(index, upper)))
    fade = (1.0 - smootherstep(along / float(params["reach"]))) * radial[index]
    fade[np.isin(index, upper)] = 1.0
    keep = fade > 0
    index, h, fade = index[keep], h[keep], fade[keep]
    xi = np.linspace(-1.0, 1.0, QUADRATURE)
    s_q = s_all[index][:, None] + BLUR * (h * rho_mean)[:, None] * xi[None, :]
    hats = _hat_matrix(s_q.ravel(), s_u) + _corner_mirror(s_q.ravel(), np.repeat(h, QUADRATURE), s_u, reach)
    rows = np.repeat(np.arange(len(index)), QUADRATURE)
    gather = sp.csr_matrix((np.repeat(fade, QUADRATURE) / QUADRATURE, (rows, np.arange(len(rows)))),
                           shape=(len(index), len(rows)))
    weights = sp.csr_matrix(gather @ hats)
    if weights.shape[0] * weights.shape[1] <= DENSE_LIMIT:
        weights = weights.toarray()  # small: a dense product has less overhead per frame
    _, phi_target, _ = _polar(lower_at_upper @ vertices[lower], centre, frame)
    closure = np.clip(phi_u - phi_target, 0.0, None)
    profile = closure / closure.max() if closure.max() > 0 else closure
    direction = params.get("direction", "close")
    raise_turn = np.radians(float(params.get("degrees", 0.0))) * (weights @ profile)
    raise_limit = RAISE_SAFETY * reach / FADE_SLOPE
    return EyelidField(name, direction, index, centre, frame, upper, lower, weights,
                       np.asarray(raise_turn).ravel(), raise_limit, frame[1:].T.copy(), frame[1:] @ centre,
                       frame @ centre)


def turn_lid(positions, field: EyelidField, a: float) -> None:
    """Apply one eyelid at activation `a` to `positions` (N, 3) in place (a few vectorised steps)."""
    if a == 0.0 or len(field.index) == 0:
        return
    frame = field.frame
    yz = positions[field.index] @ field.plane - field.centre_yz     # (k, 2): up, forward from the centre
    if field.direction == "close":
        c = min(a, 1.0)
        upper = positions[field.upper] @ frame.T - field.centre_local
        lower = positions[field.lower] @ frame.T - field.centre_local
        order = np.argsort(lower[:, 0])
        lower = lower[order]
        # the target of each upper margin vertex: the point of the lower margin polyline at its
        # current lateral position s (the muscles before may have moved either margin)
        ty = np.interp(upper[:, 0], lower[:, 0], lower[:, 1])
        tz = np.interp(upper[:, 0], lower[:, 0], lower[:, 2])
        gap = np.clip(np.arctan2(upper[:, 1], upper[:, 2]) - np.arctan2(ty, tz), 0.0, None)
        grow = np.hypot(ty, tz) - np.hypot(upper[:, 1], upper[:, 2])
        spread = field.weights @ np.column_stack([gap, grow])
        turn = -c * spread[:, 0]
        radius = np.hypot(yz[:, 0], yz[:, 1])
        scale = 1.0 + c * spread[:, 1] / np.where(radius > 0, radius, 1.0)
    else:
        peak = float(field.raise_turn.max()) if len(field.raise_turn) else 0.0
        turn = field.raise_turn * (min(a, field.raise_limit / peak) if peak > 0 else 0.0)
        scale = 1.0
    cos, sin = np.cos(turn) * scale, np.sin(turn) * scale
    y, z = yz[:, 0], yz[:, 1]
    step = np.column_stack([cos * y + sin * z - y, cos * z - sin * y - z])  # turn from forward toward up
    positions[field.index] += step @ field.plane.T
