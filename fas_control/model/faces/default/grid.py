"""The skin's parameter grid: graded rows and columns, eye and mouth seams, the crown cap."""
from __future__ import annotations

import numpy as np

from .shape import (C_BACK, C_FACE, EYE_BAND, EYE_INNER_U, EYE_OUTER_U, EYE_ROW, MOUTH_BAND,
                    MOUTH_CORNER_U, MOUTH_ROW, V_BOTTOM, V_POLE, eye_lower_offset, eye_tilt,
                    eye_upper_offset, mouth_half_gap)

# (start, end, spacing factor): the face is fine, the sides, the neck and the crown coarser.
# The chin's front (-4.7 .. -3.4) is as fine as the face (was 1.4: the chin's ball folded 42 deg at
# rest at 8k, AU16 and disgust creased there); the crown 2.8 (was 2.4) gives the rows back, so every
# resolution keeps its vertex count and the rows above the chin stay where they were.
COLUMN_BANDS = ((0.0, 3.6, 1.0), (3.6, C_FACE, 1.35), (C_FACE, C_FACE + 7.0, 1.5), (C_FACE + 7.0, C_BACK, 2.6))
ROW_BANDS = ((V_BOTTOM, -6.0, 2.6), (-6.0, -4.7, 1.4), (-4.7, -3.4, 1.0), (-3.4, -2.9, 1.0), (-2.9, -1.6, 0.7), (-1.6, 4.2, 1.0),
             (4.2, 7.5, 1.4), (7.5, V_POLE, 2.8))
POLE_GAP = 0.5  # the last ring of rows stops this far (in v) short of the crown point


def _graded(bands, knots, spacing):
    """Sorted coordinates containing every knot, uniform (band factor x spacing) between knots."""
    ends = [b[0] for b in bands] + [bands[-1][1]]
    lo, hi = ends[0], ends[-1]
    points = np.unique(np.concatenate([ends, [k for k in knots if lo <= k <= hi]]))
    pieces = []
    for a, b in zip(points[:-1], points[1:]):
        factor = next(f for s, e, f in bands if s <= 0.5 * (a + b) <= e)
        n = max(1, int(round((b - a) / (factor * spacing))))
        pieces.append(np.linspace(a, b, n, endpoint=False))
    return np.concatenate(pieces + [points[-1:]])


def grid_axes(spacing, column_knots, row_knots):
    """Columns c (from -C_BACK, excluded, to +C_BACK: the back midline once) and rows v."""
    half = _graded(COLUMN_BANDS, [abs(k) for k in column_knots], spacing)
    cols = np.concatenate([-half[:0:-1], half])[1:]  # -C_BACK is the same column as +C_BACK
    rows = _graded(ROW_BANDS[:-1] + ((7.5, V_POLE - POLE_GAP, ROW_BANDS[-1][2]),), row_knots, spacing)
    return cols, rows


def count_for(spacing, column_knots, row_knots):
    """Vertex count of the skin grid for a spacing (before the seams' doubled vertices)."""
    cols, rows = grid_axes(spacing, column_knots, row_knots)
    return len(cols) * len(rows) + 1


def warped_rows(c, v):
    """v of every grid node after the eye and mouth rows bend to follow their openings (R, C)."""
    au = np.abs(c)[None, :]
    vv = v[:, None]
    seam_shift = eye_tilt(au)
    up = seam_shift + eye_upper_offset(au)
    lo = seam_shift - eye_lower_offset(au)
    de = vv - EYE_ROW
    fall = np.clip(1.0 - np.abs(de) / EYE_BAND, 0.0, 1.0)
    shift = np.where(de > 0, up, np.where(de < 0, lo, seam_shift)) * fall
    dm = vv - MOUTH_ROW
    fall_m = np.clip(1.0 - np.abs(dm) / MOUTH_BAND, 0.0, 1.0)
    g = mouth_half_gap(au)
    shift = shift + np.where(dm > 0, g, np.where(dm < 0, -g, 0.0)) * fall_m
    return vv + shift


def build_grid(cols, rows):
    """Grid nodes as (c, v) parameters (seam copies and the crown appended), the triangles'
    quads, the crown fan and, per seam, the (upper, lower) vertex ids between the corners."""
    n_rows, n_cols = len(rows), len(cols)
    vw = warped_rows(cols, rows)
    cc = np.broadcast_to(cols[None, :], vw.shape)
    params = [np.stack([cc.ravel(), vw.ravel()], axis=1)]
    index = np.arange(n_rows * n_cols).reshape(n_rows, n_cols)
    above, below = index.copy(), index.copy()  # vertex used by quads above / below a node
    ac = np.abs(cols)
    next_index = n_rows * n_cols
    seams = {}
    for name, row_v, inside, upper_offset, lower_offset in (
        ("eye", EYE_ROW, (ac > EYE_INNER_U) & (ac < EYE_OUTER_U),
         lambda a: eye_tilt(a) + eye_upper_offset(a), lambda a: eye_tilt(a) - eye_lower_offset(a)),
        ("mouth", MOUTH_ROW, ac < MOUTH_CORNER_U, mouth_half_gap, lambda a: -mouth_half_gap(a)),
    ):
        r = int(np.flatnonzero(np.isclose(rows, row_v))[0])
        c = np.flatnonzero(inside)
        upper_ids, lower_ids = index[r, c], next_index + np.arange(len(c))
        next_index += len(c)
        params[0][upper_ids, 1] = row_v + upper_offset(ac[c])
        params.append(np.stack([cols[c], row_v + lower_offset(ac[c])], axis=1))
        above[r, c], below[r, c] = upper_ids, lower_ids
        seams[name] = (r, c, upper_ids, lower_ids)
    pole = next_index
    params.append(np.array([[0.0, V_POLE]]))
    params = np.concatenate(params)
    right = np.roll(np.arange(n_cols), -1)  # the last column joins the first round the back
    bl, br = above[:-1, :].ravel(), above[:-1, right].ravel()
    tl, tr = below[1:, :].ravel(), below[1:, right].ravel()
    top = index[-1]
    fan = np.stack([top, top[right], np.full(n_cols, pole)], axis=1)
    return params, (bl, br, tl, tr), fan, seams


def triangulate(points, quads):
    """Split each quad along its shorter 3D diagonal; counter-clockwise seen from outside."""
    bl, br, tl, tr = quads
    d1 = np.linalg.norm(points[bl] - points[tr], axis=1)
    d2 = np.linalg.norm(points[br] - points[tl], axis=1)
    use_d1 = (d1 <= d2)[:, None]
    tri_a = np.where(use_d1, np.stack([bl, br, tr], 1), np.stack([bl, br, tl], 1))
    tri_b = np.where(use_d1, np.stack([bl, tr, tl], 1), np.stack([br, tr, tl], 1))
    return np.concatenate([tri_a, tri_b]).astype(np.int64)
