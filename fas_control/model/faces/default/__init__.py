"""The default face: a human head generated from smooth analytic shapes (no external asset).

The skin is one map P(c, v) (`shape.py`) sampled on a graded grid (`grid.py`): c runs round the
head from the front midline (c = the horizontal arc length on the face), v up the front midline
profile (v = y on the face) from the bottom of the neck to the crown. Every landmark sits on a
grid node, so landmarks have the same analytic positions at every resolution. The eye and mouth
openings are seams: along the seam row the vertices between the corners are doubled, the upper
copies moved to the upper lid/lip edge and the lower copies to the lower one. Behind the lips a
sealed cavity with teeth and a tongue (`mouth.py`) joins the skin; the eyeballs are recorded in
`Face.eyeballs` (the renderer draws them). `Face.parts` names lips, lids, lashes, brows, hair,
nostrils, the cavity, the teeth and the tongue.
"""
from __future__ import annotations

import numpy as np

from ....errors import FasError
from ...face import Face
from . import grid, mouth
from .shape import (BROW_ROW, C_FACE, EYE_CENTER_U, EYE_INNER_U, EYE_OUTER_U, EYE_ROW, EYEBALL_RADIUS,
                    MOUTH_CORNER_U, MOUTH_ROW, base_surface, brow_shape, eye_lower_offset, eye_tilt, eye_upper_offset,
                    hair_colour_weight, hair_weight, lid_sphere, lower_lip_border, mouth_half_gap, nostril_shape,
                    surface_point, upper_lip_border)

DEFAULT_RESOLUTION = 30_000
MIN_RESOLUTION = 200
MAX_RESOLUTION = 2_000_000  # about 1 GB to build and deform; far beyond that a typo would exhaust memory

# Landmark parameter positions: (|c|, v, which seam copy: "upper" | "lower" | None).
_SIDED = {
    "brow_inner": (EYE_INNER_U, BROW_ROW, None),
    "brow_mid": (EYE_CENTER_U, BROW_ROW, None),
    "brow_outer": (3.3, BROW_ROW, None),
    "eye_inner_corner": (EYE_INNER_U, None, None),
    "eye_outer_corner": (EYE_OUTER_U, None, None),
    "eye_center": (EYE_CENTER_U, None, "upper"),
    "upper_lid": (EYE_CENTER_U, None, "upper"),
    "lower_lid": (EYE_CENTER_U, None, "lower"),
    "nose_ala": (0.7, -0.5, None),
    "cheek": (EYE_CENTER_U, 0.6, None),
    "mouth_corner": (MOUTH_CORNER_U, MOUTH_ROW, None),
}
_CENTRE = {
    "forehead_center": (0.0, 5.2, None),
    "nose_bridge": (0.0, EYE_ROW, None),
    "nose_tip": (0.0, -0.1, None),
    "upper_lip_center": (0.0, MOUTH_ROW, "upper"),
    "lower_lip_center": (0.0, MOUTH_ROW, "lower"),
    "chin": (0.0, -4.1, None),
}


def _column_knots():
    side = [p[0] for p in _SIDED.values()] + [EYE_INNER_U, EYE_OUTER_U, MOUTH_CORNER_U, C_FACE]
    return [0.0] + side + [-s for s in side]


def _row_knots():
    rows = [EYE_ROW, MOUTH_ROW]
    return rows + [p[1] for p in list(_SIDED.values()) + list(_CENTRE.values()) if p[1] is not None]


def _landmark_v(au, row, copy):
    a = np.array(au)
    if row is None:  # on the eye's seam line
        base = EYE_ROW + float(eye_tilt(a))
        if copy == "upper":
            return base + float(eye_upper_offset(a))
        if copy == "lower":
            return base - float(eye_lower_offset(a))
        return base
    if row == MOUTH_ROW and copy is not None:
        g = float(mouth_half_gap(a))
        return row + (g if copy == "upper" else -g)
    return row


def landmark_parameters() -> dict[str, tuple[float, float]]:
    """(c, v) of every landmark (v after the seam offsets for lid/lip-edge landmarks)."""
    out = {}
    for base, (au, row, copy) in _SIDED.items():
        for side, sign in (("left", 1.0), ("right", -1.0)):
            out[f"{base}_{side}"] = (sign * au, _landmark_v(au, row, copy))
    for name, (au, row, copy) in _CENTRE.items():
        out[name] = (au, _landmark_v(au, row, copy))
    return out


def landmark_positions() -> dict[str, np.ndarray]:
    """Analytic 3D landmark positions (identical to the landmark vertices at any resolution)."""
    return {name: surface_point(np.array(u), np.array(v)) for name, (u, v) in landmark_parameters().items()}


def eyeballs() -> dict[str, tuple[np.ndarray, float]]:
    """The two eyeballs (centre, radius) the lids lie on."""
    centre, _ = lid_sphere()
    return {"left": (centre.copy(), EYEBALL_RADIUS), "right": (centre * [-1.0, 1.0, 1.0], EYEBALL_RADIUS)}


def _detail(resolution):
    """(teeth per side, tooth (n_lat, n_lon), tongue (n_lat, n_lon)) for a resolution: on coarse
    grids the cavity's walls are coarse chords, so only the front teeth fit inside them."""
    if resolution < 3_000:
        return 3, (3, 6), (5, 8)
    if resolution < 8_000:
        return 5, (3, 6), (5, 8)
    if resolution < 100_000:
        return 5, (5, 10), (8, 16)
    return 5, (8, 16), (14, 28)


def _spacing_for(target):
    """Grid spacing whose skin vertex count is closest to `target` (bisection on the spacing)."""
    lo, hi = 0.005, 2.0
    cols, rows = _column_knots(), _row_knots()
    for _ in range(40):
        mid = np.sqrt(lo * hi)
        if grid.count_for(mid, cols, rows) > target:
            lo = mid
        else:
            hi = mid
    return hi


def make_default_face(resolution: int | None = None) -> Face:
    """The default head with about `resolution` vertices in all (default 30,000)."""
    resolution = DEFAULT_RESOLUTION if resolution is None else int(resolution)
    if resolution < MIN_RESOLUTION:
        raise FasError(f"default face: resolution {resolution} is below the minimum {MIN_RESOLUTION}")
    if resolution > MAX_RESOLUTION:
        raise FasError(f"default face: resolution {resolution} is above the maximum {MAX_RESOLUTION:,}")
    per_side, teeth_detail, tongue_detail = _detail(resolution)
    inner = 4 * per_side * (teeth_detail[0] * teeth_detail[1] + 2) + tongue_detail[0] * tongue_detail[1] + 2
    spacing = _spacing_for(resolution - inner)
    cavity_count = len(mouth.CAVITY_RINGS) * 2 * 2 * MOUTH_CORNER_U / spacing  # rings x loop length
    spacing = _spacing_for(resolution - inner - cavity_count)
    cols, rows = grid.grid_axes(spacing, _column_knots(), _row_knots())
    params, quads, fan, seams = grid.build_grid(cols, rows)
    vertices = surface_point(params[:, 0], params[:, 1])
    skin = np.concatenate([grid.triangulate(vertices, quads), fan])
    n_quads = len(quads[0])

    # the mouth: cavity joined to the lip edges, teeth and tongue inside
    r, c, upper_ids, lower_ids = seams["mouth"]
    n_cols = len(cols)
    corner_cols = [int(np.flatnonzero(np.isclose(cols, s * MOUTH_CORNER_U))[0]) for s in (-1.0, 1.0)]
    corners = (r * n_cols + corner_cols[0], r * n_cols + corner_cols[1])
    line_y = float(0.5 * (vertices[corners[0], 1] + vertices[corners[1], 1]))
    cavity_v, cavity_f = mouth.cavity(upper_ids, lower_ids, corners, vertices, line_y)
    lip_centre = vertices[upper_ids[np.argmin(np.abs(cols[c]))]]
    front_z = float(lip_centre[2]) - mouth.TEETH_FRONT
    parts_v = [vertices, cavity_v]
    # the inner roll of the lips (the cavity's first ring of triangles) is lip, not cavity
    roll = np.isin(cavity_f, np.concatenate([upper_ids, lower_ids, corners])).any(axis=1)
    parts_f = {"skin": skin, "lip_roll": cavity_f[roll], "mouth_inner": cavity_f[~roll]}
    offset = len(vertices) + len(cavity_v)
    for name, (tv, tf) in (
        ("teeth_upper", mouth.teeth(front_z, line_y, True, *teeth_detail, per_side)[:2]),
        ("teeth_lower", mouth.teeth(front_z - mouth.LOWER_BEHIND, line_y, False, *teeth_detail, per_side)[:2]),
        ("tongue", mouth.tongue(front_z - mouth.LOWER_BEHIND, line_y, *tongue_detail)),
    ):
        parts_v.append(tv)
        parts_f[name] = tf + offset
        offset += len(tv)
    all_vertices = np.concatenate(parts_v)
    faces, parts, start = [], {}, 0
    for name, f in parts_f.items():
        faces.append(f)
        if name != "skin":
            parts[name] = start + np.arange(len(f))
        start += len(f)
    faces = np.concatenate(faces)

    landmarks = {}
    for name, (u, v) in landmark_parameters().items():
        d = np.abs(params[:, 0] - u) + np.abs(params[:, 1] - v)
        landmarks[name] = int(np.argmin(d))
    parts.update(_skin_parts(params, skin, seams["eye"], seams["mouth"], n_quads, n_cols))
    parts["lips"] = np.concatenate([parts["lips"], parts.pop("lip_roll")])
    # the hair's colour by its own smooth weight (the cap's), so the hairline follows its curve at any grid
    base = base_surface(params[:, 0], params[:, 1])
    hair = np.zeros(len(all_vertices))
    hair[:len(params)] = hair_colour_weight(params[:, 0], base[1], base[2]) * (1.0 - brow_shape(params[:, 0], params[:, 1]))
    return Face("default", all_vertices, faces, landmarks, parts=parts, eyeballs=eyeballs(),
                part_weights={"hair": hair})


LASH_INNER_GAP = 0.12  # share of the eye width from the inner corner with no lash line


def _skin_parts(params, skin, eye_seam, mouth_seam, n_quads, n_cols):
    """Triangle groups of the skin: lips, lids, lash lines, brows, nostrils, hair."""
    centroid = params[skin].mean(axis=1)
    u, v = centroid[:, 0], centroid[:, 1]
    au = np.abs(u)
    face = au < C_FACE
    taper = np.sqrt(np.clip(1.0 - (au / (MOUTH_CORNER_U + 0.05)) ** 2, 0.0, None))
    top = MOUTH_ROW + (upper_lip_border(u) - MOUTH_ROW) * taper
    bottom = MOUTH_ROW + (lower_lip_border(u) - MOUTH_ROW) * taper
    _, _, mouth_upper, mouth_lower = mouth_seam
    lips = face & (((v < top) & (v > bottom)) | np.isin(skin, np.concatenate([mouth_upper, mouth_lower])).any(axis=1))
    r, cols, upper_ids, lower_ids = eye_seam
    on_edge = np.isin(skin, np.concatenate([upper_ids, lower_ids])).any(axis=1)
    lids = face & ((np.hypot((au - EYE_CENTER_U) / 1.15, (v - EYE_ROW) / 0.6) < 1.0) | on_edge)
    left = u > 0
    brow = face & (brow_shape(u, v) > 0.5)
    deep = np.where(face, nostril_shape(u, v), 0.0)
    nostril = (deep > 0.35) | (deep >= 0.8 * deep.max())  # at least the deepest triangles at low resolution
    base = base_surface(u, v)
    hair = (hair_weight(u, base[1], base[2]) > 0.5) & ~brow
    # the lash line: the row of quads whose lower corners are the upper lid edge
    lash_cols = np.unique(np.concatenate([cols, cols - 1]))
    lash_quads = r * n_cols + lash_cols
    lash = np.concatenate([lash_quads, lash_quads + n_quads])
    lash_u = params[skin[lash]].mean(axis=1)[:, 0]
    # the lashes stop short of the inner corner (the caruncle's pink shows there, no dark lash)
    lash = lash[np.abs(lash_u) > EYE_INNER_U + LASH_INNER_GAP * (EYE_OUTER_U - EYE_INNER_U)]
    lash_u = params[skin[lash]].mean(axis=1)[:, 0]
    lash_left, lash_right = lash[lash_u > 0], lash[lash_u < 0]
    return {"lips": np.flatnonzero(lips), "eye_left": np.flatnonzero(lids & left),
            "eye_right": np.flatnonzero(lids & ~left), "lash_left": np.sort(lash_left),
            "lash_right": np.sort(lash_right), "brow_left": np.flatnonzero(brow & left),
            "brow_right": np.flatnonzero(brow & ~left), "nostril_left": np.flatnonzero(nostril & left),
            "nostril_right": np.flatnonzero(nostril & ~left), "hair": np.flatnonzero(hair)}
