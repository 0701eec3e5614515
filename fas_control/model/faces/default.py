"""The default face: a human face generated from smooth analytic shapes (no external asset).

The surface is a map P(u, v) from a parameter rectangle: u is the horizontal arc length from the
midline (+u = the subject's left = +x), v the arc length along the midline profile (v = y on the
front of the face). A base shape (a midline profile, horizontal Euler-spiral cross-sections that
wrap the sides back) carries smooth feature heights along +z (brows, eyes, nose, cheeks, lips,
chin). The grid in (u, v) is piecewise uniform with every landmark on a grid node, so landmarks
sit at the same analytic positions at every resolution. Eye and mouth openings are seams: along
the seam row the vertices between the corners are doubled, the upper copies moved to the upper
lid/lip edge curve and the lower copies to the lower one, and the rows nearby are warped to follow.
`Face.parts` names the triangles of the lips and of each eye's lids.
"""
from __future__ import annotations

import numpy as np
from scipy.special import fresnel

from ...errors import FasError
from ..face import Face

DEFAULT_RESOLUTION = 30_000
MIN_RESOLUTION = 200
MAX_RESOLUTION = 2_000_000  # about 1 GB to build and deform; far beyond that a typo would exhaust memory

# Parameter rectangle (face units; the front of the face is about 10 wide and 13 tall).
U_HALF = 6.6
V_BOTTOM, V_TOP = -7.4, 9.6
FRONT_Z = 8.5  # z of the base surface on the midline of the front

# Eye openings (per side, in |u|): corners on the seam row, almond lid curves.
EYE_ROW = 2.4
EYE_INNER_U, EYE_OUTER_U = 1.0, 3.0
EYE_CENTER_U = 0.5 * (EYE_INNER_U + EYE_OUTER_U)
EYE_UPPER_HEIGHT, EYE_LOWER_HEIGHT = 0.42, 0.3
EYE_TILT = 0.05  # the outer corner sits this much above the row, the inner one below
EYE_BAND = 1.0  # rows within this distance of the seam follow the lid curves

# Mouth opening: a slit between the corners, lips nearly touching at rest.
MOUTH_ROW = -2.2
MOUTH_CORNER_U = 1.55
MOUTH_GAP = 0.05
MOUTH_BAND = 0.3

# Landmark parameter positions: (u, v, which seam copy: "upper" | "lower" | None).
BROW_ROW = 3.5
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


def _smoothstep(t):
    t = np.clip(t, 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def _gauss(d, sigma):
    return np.exp(-0.5 * (d / sigma) ** 2)


def _bump(u, v, cu, cv, su, sv):
    """A Gaussian bump at (cu, cv) and its mirror image at (-cu, cv): smooth across the midline."""
    across = _gauss(u - cu, su) + (_gauss(u + cu, su) if cu else 0.0)
    return across * _gauss(v - cv, sv)


def _pair(u, cu, su):
    return _gauss(u - cu, su) + _gauss(u + cu, su)


def _smooth_max(a, b, k):
    """Polynomial smooth maximum of a and b with blend width k."""
    h = np.clip(0.5 + 0.5 * (b - a) / k, 0.0, 1.0)
    return a + (b - a) * h + k * h * (1.0 - h)


# ---------------------------------------------------------------- opening curves (in |u|)

def _eye_t(au):
    return (au - EYE_CENTER_U) / (0.5 * (EYE_OUTER_U - EYE_INNER_U))


def eye_tilt(au):
    """Vertical offset of the eye's seam line: outer corner up, fading to 0 beyond the corners."""
    t = _eye_t(au)
    return EYE_TILT * np.clip(t, -1.0, 1.0) * (1.0 - _smoothstep((np.abs(t) - 1.0) / 0.6))


def eye_upper_offset(au):
    """Height of the upper lid edge above the seam line (0 at and beyond the corners)."""
    t = _eye_t(au)
    return np.where(np.abs(t) < 1.0, EYE_UPPER_HEIGHT * (1.0 - t * t) * (1.0 - 0.22 * t), 0.0)


def eye_lower_offset(au):
    """Depth of the lower lid edge below the seam line (0 at and beyond the corners)."""
    t = _eye_t(au)
    return np.where(np.abs(t) < 1.0, EYE_LOWER_HEIGHT * (1.0 - t * t) * (1.0 + 0.25 * t), 0.0)


def upper_lip_border(u):
    """v of the upper lip's vermilion border (the cupid's bow)."""
    au = np.abs(u)
    border = 0.32 + 0.05 * _pair(u, 0.3, 0.12) - 0.05 * _gauss(au, 0.1)
    return MOUTH_ROW + border * (1.0 - 0.45 * (au / MOUTH_CORNER_U) ** 2)


def lower_lip_border(u):
    """v of the lower lip's lower vermilion edge."""
    t = np.clip(np.abs(u) / MOUTH_CORNER_U, 0.0, 1.0)
    return MOUTH_ROW - 0.46 * (1.0 - 0.5 * t * t)


def mouth_half_gap(au):
    """Half the lip gap at rest (0 at and beyond the corners)."""
    t = au / MOUTH_CORNER_U
    return np.where(t < 1.0, 0.5 * MOUTH_GAP * (1.0 - t * t), 0.0)


# ---------------------------------------------------------------- base shape

def _profile_angle(v):
    """Lean of the midline profile (radians, + = leaning back going up)."""
    top = 0.16 * _smoothstep((v - 3.0) / 2.5) + 1.2 * _smoothstep((v - 5.4) / 4.0)
    bottom = 0.12 * _smoothstep((-v - 2.6) / 1.6) + 1.25 * _smoothstep((-v - 4.4) / 2.6)
    return top - bottom


def _profile_table(n=20001):
    v = np.linspace(V_BOTTOM - 0.5, V_TOP + 0.5, n)
    a = _profile_angle(v)
    dv = np.diff(v)
    y = np.concatenate([[0.0], np.cumsum(0.5 * (np.cos(a[1:]) + np.cos(a[:-1])) * dv)])
    z = np.concatenate([[0.0], np.cumsum(-0.5 * (np.sin(a[1:]) + np.sin(a[:-1])) * dv)])
    y0, z0 = np.interp(0.0, v, y), np.interp(0.0, v, z)
    return v, y - y0, z - z0 + FRONT_Z


_PROFILE = _profile_table()


def _spiral_rate(v):
    """Euler-spiral rate c(v) of the horizontal cross-section (turn angle = c u^2)."""
    jaw = _smoothstep((-v - 1.0) / 4.5)
    top = _smoothstep((v - 4.0) / 5.0)
    return 0.042 + 0.004 * jaw + 0.008 * top


def _width_scale(v):
    """Scale of the cross-section: the jaw narrows to the chin, the head rounds off at the top."""
    jaw = 0.2 * _smoothstep((-v - 0.5) / 4.0) + 0.37 * _smoothstep((-v - 3.0) / 4.4)
    return 1.0 - jaw - 0.6 * _smoothstep((v - 4.8) / 4.8)


def base_surface(u, v):
    """Base shape point (x, y, z) at parameters (u, v), before the feature heights."""
    pv, py, pz = _PROFILE
    y = np.interp(v, pv, py)
    zm = np.interp(v, pv, pz)
    c = _spiral_rate(v)
    k = np.sqrt(2.0 * c / np.pi)
    s, cc = fresnel(np.abs(u) * k)
    scale = _width_scale(v)
    x = np.sign(u) * cc / k * scale
    z = zm - s / k * scale
    return x, y, z


# ---------------------------------------------------------------- features

def _lid_sphere():
    """Centre (x, y, z) and radius of the sphere the lids of the left eye lie on."""
    cx, cy, cz = base_surface(np.array(EYE_CENTER_U), np.array(EYE_ROW))
    radius = 1.2
    return np.array([float(cx), float(cy), float(cz) - 0.05 - radius]), radius


_LID_CENTER, _LID_RADIUS = _lid_sphere()


def feature_height(u, v, x, y, z):
    """Feature height (along +z) at parameters (u, v) whose base point is (x, y, z)."""
    au = np.abs(u)
    ax = np.abs(x)
    h = np.zeros_like(u, dtype=np.float64)

    # forehead: frontal eminences, temples
    h += 0.16 * _bump(u, v, 1.5, 5.0, 1.0, 1.2)
    h -= 0.1 * _bump(u, v, 4.1, 3.4, 0.6, 1.0)

    # brow ridge: an arched ridge above each eye, joined by the glabella
    brow_line = 3.42 + 0.16 * _pair(u, 2.1, 0.9)
    ridge = _gauss(v - brow_line, 0.32) * _smoothstep((3.9 - au) / 0.9) * (0.55 + 0.45 * _smoothstep(au / 1.2))
    h += 0.36 * ridge
    h += 0.12 * _bump(u, v, 0.0, 3.2, 0.5, 0.4)

    # eye socket: a broad hollow under the brow
    h -= 0.62 * _bump(u, v, EYE_CENTER_U - 0.05, EYE_ROW + 0.05, 0.85, 0.7)
    h -= 0.18 * _bump(u, v, 1.15, 2.2, 0.35, 0.45)

    # cheeks and cheekbones
    h += 0.32 * _bump(u, v, 2.3, 0.6, 0.9, 0.8)
    h += 0.22 * _bump(u, v, 3.3, 1.3, 0.6, 0.45)
    h -= 0.12 * _bump(u, v, 3.4, -1.3, 0.7, 0.9)  # hollow under the cheekbone

    # lower face: the muzzle (maxilla and teeth) and the chin
    h += 0.42 * _bump(u, v, 0.0, -2.2, 1.7, 1.3)
    h += 0.62 * _bump(u, v, 0.0, -4.05, 0.85, 0.55)
    h -= 0.16 * _bump(u, v, 0.0, -3.1, 0.9, 0.22)  # groove under the lower lip

    # nose: dorsum from the bridge to the tip, tip bulb, alae, columella
    t = np.clip((EYE_ROW + 0.1 - v) / (EYE_ROW + 0.1 + 0.1), 0.0, 1.0)  # 0 at bridge .. 1 at tip
    width = 0.28 + 0.22 * t
    dorsum = (0.22 + 1.0 * t ** 1.15) * _gauss(au, width)
    dorsum *= np.where(v > EYE_ROW + 0.1, _gauss(v - EYE_ROW - 0.1, 0.45), 1.0)
    dorsum *= np.where(v < -0.1, _gauss(v + 0.1, 0.28), 1.0)
    h += dorsum
    h += 0.36 * _bump(u, v, 0.0, -0.2, 0.3, 0.28)
    h += 0.42 * _bump(u, v, 0.62, -0.45, 0.26, 0.22)
    h -= 0.1 * _bump(u, v, 0.84, -0.3, 0.12, 0.3)  # alar crease
    h += 0.25 * _bump(u, v, 0.0, -0.55, 0.14, 0.2)  # columella
    h -= 0.14 * _bump(u, v, 0.3, -0.6, 0.1, 0.07)  # nostril

    # philtrum: a shallow groove between two ridges from the nose to the lip
    phil = _smoothstep((v - MOUTH_ROW - 0.3) / 0.15) * _smoothstep((-0.65 - v) / 0.2)
    h += phil * (0.025 * _pair(u, 0.2, 0.1) - 0.02 * _gauss(au, 0.1))

    # nasolabial fold: a soft groove from the ala past the mouth corner
    fold_u = 0.95 + 0.55 * np.clip((-0.4 - v) / 1.9, 0.0, 1.3)
    fold = _gauss(au - fold_u, 0.16) * _smoothstep((-0.3 - v) / 0.4) * _smoothstep((v + 3.0) / 0.5)
    h -= 0.07 * fold

    # lips: the upper with a cupid's bow border, the lower fuller; both roll in at the slit
    envelope = np.exp(-((au / 1.28) ** 4))
    border = upper_lip_border(u)
    above = (v - MOUTH_ROW) / np.maximum(border - MOUTH_ROW, 1e-3)  # 0 at the slit, 1 at the border
    h += 0.42 * envelope * np.exp(-((above - 0.5) / 0.55) ** 4)
    h += 0.04 * envelope * _gauss(v - border, 0.04)  # the white roll of the border
    lower_mid = MOUTH_ROW - 0.22 * (1.0 - 0.4 * (au / MOUTH_CORNER_U) ** 2)
    h += 0.5 * np.exp(-((au / 1.2) ** 4)) * np.exp(-((v - lower_mid) / 0.25) ** 4)
    h -= 0.1 * _bump(u, v, MOUTH_CORNER_U + 0.08, MOUTH_ROW, 0.14, 0.16)  # corner dimple

    # fade every feature out toward the wrapped sides and the edges
    h *= 1.0 - _smoothstep((au - 4.2) / 1.2)

    # eyelids: lie on a sphere around the eyeball, blended into the socket (the blend is the lid fold)
    cx, cy, cz = _LID_CENTER
    r2 = _LID_RADIUS ** 2 - (ax - cx) ** 2 - (y - cy) ** 2
    lid = np.where(r2 > 0, cz + np.sqrt(np.maximum(r2, 0.0)) - z, -10.0)
    near_eye = _smoothstep((1.6 - np.hypot(au - EYE_CENTER_U, v - EYE_ROW)) / 0.3)
    h = h + near_eye * (_smooth_max(h, lid, 0.12) - h)

    # lid rims curl back into the opening
    seam = EYE_ROW + eye_tilt(au)
    d_up = v - (seam + eye_upper_offset(au))
    d_lo = (seam - eye_lower_offset(au)) - v
    along = 1.0 - _smoothstep((np.abs(_eye_t(au)) - 0.9) / 0.35)
    d = np.where(v >= seam, d_up, d_lo)
    h -= along * 0.07 * _gauss(np.maximum(d, 0.0), 0.07)
    # upper lid crease (the fold above the lid) and a faint line under the lower lid
    crease = 1.0 - _smoothstep((np.abs(_eye_t(au)) - 0.7) / 0.45)
    h -= crease * (0.07 * _gauss(d_up - 0.27, 0.06) + 0.025 * _gauss(d_lo - 0.22, 0.07))
    return h


def surface_point(u, v):
    """3D point of the face at parameters (u, v): the base shape plus the feature height."""
    u = np.asarray(u, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    x, y, z = base_surface(u, v)
    return np.stack([x, y, z + feature_height(u, v, x, y, z)], axis=-1)


# ---------------------------------------------------------------- grid

def _piecewise_uniform(knots, spacing):
    """Sorted coordinates containing every knot, uniformly spaced between neighbouring knots."""
    knots = np.unique(np.asarray(knots, dtype=np.float64))
    counts = np.maximum(1, np.round(np.diff(knots) / spacing).astype(int))
    pieces = [np.linspace(a, b, n, endpoint=False) for a, b, n in zip(knots[:-1], knots[1:], counts)]
    return np.concatenate(pieces + [knots[-1:]])


def _grid_axes(spacing):
    """Grid columns (u) and rows (v) with every landmark and opening corner on a node."""
    side_u = [p[0] for p in _SIDED.values()] + [EYE_INNER_U, EYE_OUTER_U, MOUTH_CORNER_U, U_HALF]
    u = _piecewise_uniform([0.0] + side_u + [-s for s in side_u], spacing)
    rows = [V_BOTTOM, V_TOP, EYE_ROW, MOUTH_ROW]
    rows += [p[1] for p in list(_SIDED.values()) + list(_CENTRE.values()) if p[1] is not None]
    return u, _piecewise_uniform(rows, spacing)


def _spacing_for(resolution):
    area = 2.0 * U_HALF * (V_TOP - V_BOTTOM)
    return float(np.sqrt(area / resolution))


def _warped_rows(u, v):
    """v of every grid node after the eye and mouth rows bend to follow their openings (R, C)."""
    au = np.abs(u)[None, :]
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


def _build_grid(spacing):
    """Grid nodes as (u, v) parameters (seam copies appended) and the quads' corner indices."""
    u, v = _grid_axes(spacing)
    n_rows, n_cols = len(v), len(u)
    vw = _warped_rows(u, v)
    uu = np.broadcast_to(u[None, :], vw.shape)
    params = [np.stack([uu.ravel(), vw.ravel()], axis=1)]
    index = np.arange(n_rows * n_cols).reshape(n_rows, n_cols)
    above, below = index.copy(), index.copy()  # vertex used by quads above / below a node
    au = np.abs(u)
    next_index = n_rows * n_cols
    for row_v, cols, upper_offset, lower_offset in (
        (EYE_ROW, (au > EYE_INNER_U) & (au < EYE_OUTER_U),
         lambda a: eye_tilt(a) + eye_upper_offset(a), lambda a: eye_tilt(a) - eye_lower_offset(a)),
        (MOUTH_ROW, au < MOUTH_CORNER_U, mouth_half_gap, lambda a: -mouth_half_gap(a)),
    ):
        r = int(np.flatnonzero(np.isclose(v, row_v))[0])
        c = np.flatnonzero(cols)
        upper_ids, lower_ids = index[r, c], next_index + np.arange(len(c))
        next_index += len(c)
        params[0][upper_ids, 1] = row_v + upper_offset(au[c])
        params.append(np.stack([u[c], row_v + lower_offset(au[c])], axis=1))
        above[r, c], below[r, c] = upper_ids, lower_ids
    params = np.concatenate(params)
    bl, br = above[:-1, :-1].ravel(), above[:-1, 1:].ravel()
    tl, tr = below[1:, :-1].ravel(), below[1:, 1:].ravel()
    return params, (bl, br, tl, tr)


def _triangulate(points, quads):
    """Split each quad along its shorter 3D diagonal; counter-clockwise seen from the front."""
    bl, br, tl, tr = quads
    d1 = np.linalg.norm(points[bl] - points[tr], axis=1)
    d2 = np.linalg.norm(points[br] - points[tl], axis=1)
    use_d1 = (d1 <= d2)[:, None]
    tri_a = np.where(use_d1, np.stack([bl, br, tr], 1), np.stack([bl, br, tl], 1))
    tri_b = np.where(use_d1, np.stack([bl, tr, tl], 1), np.stack([br, tr, tl], 1))
    return np.concatenate([tri_a, tri_b]).astype(np.int64)


def landmark_parameters() -> dict[str, tuple[float, float]]:
    """(u, v) of every landmark (v after the seam offsets for lid/lip-edge landmarks)."""
    out = {}
    for base, (au, row, copy) in _SIDED.items():
        for side, sign in (("left", 1.0), ("right", -1.0)):
            out[f"{base}_{side}"] = (sign * au, _landmark_v(au, row, copy))
    for name, (au, row, copy) in _CENTRE.items():
        out[name] = (au, _landmark_v(au, row, copy))
    return out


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


def landmark_positions() -> dict[str, np.ndarray]:
    """Analytic 3D landmark positions (identical to the landmark vertices at any resolution)."""
    return {name: surface_point(np.array(u), np.array(v)) for name, (u, v) in landmark_parameters().items()}


def make_default_face(resolution: int | None = None) -> Face:
    """The default face with about `resolution` vertices (default 30,000)."""
    resolution = DEFAULT_RESOLUTION if resolution is None else int(resolution)
    if resolution < MIN_RESOLUTION:
        raise FasError(f"default face: resolution {resolution} is below the minimum {MIN_RESOLUTION}")
    if resolution > MAX_RESOLUTION:
        raise FasError(f"default face: resolution {resolution} is above the maximum {MAX_RESOLUTION:,}")
    params, quads = _build_grid(_spacing_for(resolution))
    vertices = surface_point(params[:, 0], params[:, 1])
    faces = _triangulate(vertices, quads)
    landmarks = {}
    for name, (u, v) in landmark_parameters().items():
        d = np.abs(params[:, 0] - u) + np.abs(params[:, 1] - v)
        landmarks[name] = int(np.argmin(d))
    return Face("default", vertices, faces, landmarks, parts=_parts(params, faces))


def _parts(params, faces):
    """Face-index groups for the renderer: lips and each eye's lids."""
    centroid = params[faces].mean(axis=1)
    au, v = np.abs(centroid[:, 0]), centroid[:, 1]
    u = centroid[:, 0]
    taper = np.sqrt(np.clip(1.0 - (au / (MOUTH_CORNER_U + 0.05)) ** 2, 0.0, None))
    top = MOUTH_ROW + (upper_lip_border(u) - MOUTH_ROW) * taper
    bottom = MOUTH_ROW + (lower_lip_border(u) - MOUTH_ROW) * taper
    lips = (v < top) & (v > bottom)
    lids = np.hypot((au - EYE_CENTER_U) / 1.15, (v - EYE_ROW) / 0.6) < 1.0
    side = centroid[:, 0] > 0
    return {"lips": np.flatnonzero(lips), "eye_left": np.flatnonzero(lids & side),
            "eye_right": np.flatnonzero(lids & ~side)}
