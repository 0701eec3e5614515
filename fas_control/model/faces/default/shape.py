"""The skin of the default head as a smooth map P(c, v) of two parameters (pure numpy).

v is the arc length along the front midline profile (v = y on the front of the face), running
from the bottom of the neck, up the throat, under the chin, up the face and over the top of the
skull to the crown. A row (fixed v) is a loop around the head: from the front midline it follows
an Euler spiral (the face, c = arc length for |c| <= C_FACE) and then a two-piece Hermite curve
past the side of the head (the ear) to the back midline, where the two halves meet (c = +-C_BACK).
On top of that base shape go the feature heights: the face's along +z (brows, eyes, nose, lips,
chin, the eyelids on the eyeball sphere), the ears along +-x and the hair along the radius.
"""
from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline, PchipInterpolator
from scipy.special import fresnel

FRONT_Z = 8.5  # z of the base surface on the midline at v = 0
C_FACE = 5.4  # the face part of a row ends here (the features have faded out)
C_BACK = C_FACE + 13.8  # the back midline (c ~ arc length)
V_BOTTOM = -12.8  # bottom of the neck, front
V_POLE = 14.9  # the crown (the last row is this point)

# Eye openings (per side, in |u|): corners on the seam row, almond lid curves.
EYE_ROW = 2.4
EYE_INNER_U, EYE_OUTER_U = 1.0, 3.0
EYE_CENTER_U = 0.5 * (EYE_INNER_U + EYE_OUTER_U)
EYE_UPPER_HEIGHT, EYE_LOWER_HEIGHT = 0.38, 0.3
EYE_TILT = 0.05  # the outer corner sits this much above the row, the inner one below
EYE_BAND = 1.0  # rows within this distance of the seam follow the lid curves
EYEBALL_RADIUS = 1.15
LID_GAP = 0.05  # the lids lie this far outside the eyeball sphere
INNER_TAPER, INNER_TAPER_LOWER, INNER_TAPER_WIDTH = 0.7, 0.7, 0.8  # upper, lower amount; over this much t
LID_HUG_FADE = 0.25  # r2 (squared distance inside the lid sphere's silhouette) over which the hug fades in
IRIS_CENTRE_V = 2.47  # the iris (radius 0.2 x the eye width) centre: the upper lid crosses its top

# Mouth opening: a slit between the corners, lips nearly touching at rest.
MOUTH_ROW = -2.2
MOUTH_CORNER_U = 1.55
MOUTH_GAP = 0.06
MOUTH_BAND = 0.3

BROW_ROW = 3.5


def smoothstep(t):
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


def _inner_taper(t, amount):
    """1 over the outer eye, narrowing the opening toward the inner corner by `amount` (a tapered
    canthus): the margins leave the corner at a gentler slope, so a closing lid bends less there."""
    return 1.0 - amount * (1.0 - smoothstep((t + 1.0) / INNER_TAPER_WIDTH))


def eye_tilt(au):
    """Vertical offset of the eye's seam line: outer corner up, fading to 0 beyond the corners."""
    t = _eye_t(au)
    return EYE_TILT * np.clip(t, -1.0, 1.0) * (1.0 - smoothstep((np.abs(t) - 1.0) / 0.6))


def eye_upper_offset(au):
    """Height of the upper lid edge above the seam line (0 at and beyond the corners)."""
    t = _eye_t(au)
    return np.where(np.abs(t) < 1.0, EYE_UPPER_HEIGHT * (1.0 - t * t) * (1.0 - 0.22 * t) * _inner_taper(t, INNER_TAPER), 0.0)


def eye_lower_offset(au):
    """Depth of the lower lid edge below the seam line (0 at and beyond the corners)."""
    t = _eye_t(au)
    return np.where(np.abs(t) < 1.0, EYE_LOWER_HEIGHT * (1.0 - t * t) * (1.0 + 0.25 * t) * _inner_taper(t, INNER_TAPER_LOWER), 0.0)


def upper_lip_border(u):
    """v of the upper lip's vermilion border (the cupid's bow: two peaks and a dip)."""
    au = np.abs(u)
    border = 0.33 + 0.09 * _pair(u, 0.3, 0.13) - 0.075 * _gauss(au, 0.09)
    return MOUTH_ROW + border * (1.0 - 0.5 * (au / MOUTH_CORNER_U) ** 2)


def lower_lip_border(u):
    """v of the lower lip's lower vermilion edge."""
    t = np.clip(np.abs(u) / MOUTH_CORNER_U, 0.0, 1.0)
    return MOUTH_ROW - 0.5 * (1.0 - 0.55 * t * t)


def mouth_half_gap(au):
    """Half the lip gap at rest (0 at and beyond the corners)."""
    t = au / MOUTH_CORNER_U
    return np.where(t < 1.0, 0.5 * MOUTH_GAP * (1.0 - t * t), 0.0)


# ---------------------------------------------------------------- midline profiles

SKULL_V = 6.4  # above this the forehead profile eases over the skull to the crown
CROWN_CURVATURE = 0.08  # of the midline profile at the crown


def _forehead_angle(v):
    return 0.16 * smoothstep((v - 3.0) / 2.5) + 1.2 * smoothstep((v - 5.4) / 4.0)


def _profile_angle(v):
    """Lean of the front midline profile (radians, + = leaning back going up)."""
    a1 = _forehead_angle(SKULL_V)
    slope = (_forehead_angle(SKULL_V + 1e-5) - _forehead_angle(SKULL_V - 1e-5)) / 2e-5
    length = V_POLE - SKULL_V
    t = np.clip((v - SKULL_V) / length, 0.0, 1.0)  # a cubic in t: same angle and slope at SKULL_V, level at the crown
    skull = ((2 * t ** 3 - 3 * t ** 2 + 1) * a1 + (t ** 3 - 2 * t ** 2 + t) * length * slope
             + (3 * t ** 2 - 2 * t ** 3) * np.pi / 2 + (t ** 3 - t ** 2) * length * CROWN_CURVATURE)
    top = np.where(v < SKULL_V, _forehead_angle(v), skull)
    chin = 0.12 * smoothstep((-v - 2.6) / 1.6) + 1.25 * smoothstep((-v - 4.4) / 2.6)
    throat = 1.52 * smoothstep((-v - 8.6) / 2.4)  # under the chin the profile turns down the neck
    return top - chin + throat


def _front_table(n=30001):
    v = np.linspace(V_BOTTOM - 0.5, V_POLE, n)
    a = _profile_angle(v)
    dv = np.diff(v)
    y = np.concatenate([[0.0], np.cumsum(0.5 * (np.cos(a[1:]) + np.cos(a[:-1])) * dv)])
    z = np.concatenate([[0.0], np.cumsum(-0.5 * (np.sin(a[1:]) + np.sin(a[:-1])) * dv)])
    y0, z0 = np.interp(0.0, v, y), np.interp(0.0, v, z)
    return v, y - y0, z - z0 + FRONT_Z


_FRONT = _front_table()
CROWN = np.array([0.0, _FRONT[1][-1], _FRONT[2][-1]])


def _back_table(n=20001):
    """Back midline from the crown down to the bottom of the neck: (arc length, y, z)."""
    yp, zp = CROWN[1], CROWN[2]
    knots = np.array([
        [yp, zp], [yp - 0.5, zp - 2.5], [yp - 2.1, zp - 4.9], [3.4, zp - 6.0], [1.0, zp - 6.0],
        [-1.6, zp - 5.2], [-3.6, -3.9], [-5.6, -3.15], [-8.5, -2.95], [-11.5, -2.75], [-14.5, -2.55]])
    chord = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(knots, axis=0), axis=1))])
    spline = CubicSpline(chord, knots, bc_type=((1, [0.0, -1.0]), (2, [0.0, 0.0])))
    t = np.linspace(0.0, chord[-1], n)
    p = spline(t)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
    return s, p[:, 0], p[:, 1]


_BACK = _back_table()


def front_point(v):
    """(y, z) of the front midline at profile arc length v."""
    pv, py, pz = _FRONT
    return np.interp(v, pv, py), np.interp(v, pv, pz)


def _back_arc_for(v):
    """Arc length (from the crown) of the back-midline point that closes row v."""
    s, y, _ = _BACK
    face_v = np.linspace(-3.6, 6.0, 25)
    face_y, _ = front_point(face_v)
    face_s = np.interp(-face_y, -y, s)  # the back y falls monotonically: face rows level
    neck_y = front_point(np.array([V_BOTTOM]))[0][0]
    knots_v = np.concatenate([[V_BOTTOM, -9.0], face_v, [10.5, V_POLE]])
    knots_s = np.concatenate([[np.interp(-neck_y, -y, s), np.interp(5.2, -y, s)], face_s,
                              [0.42 * face_s[-1], 0.0]])
    return PchipInterpolator(knots_v, knots_s)(v)


def back_point(v):
    """(y, z) of the back midline point of row v."""
    s, y, z = _BACK
    arc = _back_arc_for(v)
    return np.interp(arc, s, y), np.interp(arc, s, z)


# ---------------------------------------------------------------- rows

def _spiral_rate(v):
    """Euler-spiral rate c(v) of the face part of a row (turn angle = c u^2)."""
    jaw = smoothstep((-v - 1.0) / 4.5)
    top = smoothstep((v - 4.0) / 5.0)
    cheek = smoothstep((1.4 - v) / 1.6)  # below the eyes the face turns faster: rounder cheeks (the eyes keep their place)
    return 0.042 + 0.005 * cheek + 0.004 * jaw + 0.008 * top


def _row_width(v):
    """Half-width of the head at row v (the side point of the loop)."""
    knots = [(V_BOTTOM, 3.75), (-10.0, 3.65), (-7.5, 3.7), (-5.6, 3.85), (-4.0, 4.25), (-2.0, 4.85),
             (0.5, 5.35), (3.0, 5.5), (5.0, 5.5)]
    k = np.array(knots)
    low = PchipInterpolator(k[:, 0], k[:, 1], extrapolate=True)(np.minimum(v, 5.0))
    # above the temples the skull rounds off like an ellipse up to the crown (seen from the front)
    y, _ = front_point(v)
    y0 = float(front_point(np.array([5.0]))[0][0])
    t = np.clip((y - y0) / (CROWN[1] - y0), 0.0, 1.0)
    dome = 5.5 * np.sqrt(np.clip(1.0 - t ** 2.2, 0.0, 1.0))
    return np.where(v <= 5.0, low, np.minimum(dome, 5.5))


NECK_WIDEN, NECK_WIDEN_FROM, NECK_WIDEN_OVER = 0.3, 9.0, 2.0  # down the neck the face part widens back by 0.3 (v -9 .. -11)


def _face_scale(v):
    """Scale of the face part of a row: the jaw narrows to the chin, the crown closes the loops."""
    jaw = 0.2 * smoothstep((-v - 0.5) / 4.0) + 0.3 * smoothstep((-v - 3.0) / 4.4)
    neck = NECK_WIDEN * smoothstep((-v - NECK_WIDEN_FROM) / NECK_WIDEN_OVER)
    face = 1.0 - jaw + neck - 0.35 * smoothstep((v - 4.8) / 5.5)
    # over the skull the face part keeps to a share of the shrinking width
    share = np.clip(0.8 * _row_width(v) / (4.6 * face), 0.0, 1.0)
    return face * (1.0 - smoothstep((v - 8.0) / 2.0) * (1.0 - share))


def _hermite(p0, m0, p1, m1, t):
    t = t[..., None]
    t2, t3 = t * t, t * t * t
    return ((2 * t3 - 3 * t2 + 1) * p0 + (t3 - 2 * t2 + t) * m0
            + (-2 * t3 + 3 * t2) * p1 + (t3 - t2) * m1)


def _back_curves(v, n=160):
    """Per row: the back part of the left half loop sampled densely, as (x, z) and arc fractions."""
    c = _spiral_rate(v)
    k = np.sqrt(2.0 * c / np.pi)
    scale = _face_scale(v)
    s, cc = fresnel(C_FACE * k)
    yf, zf = front_point(v)
    yb, zb = back_point(v)
    join = np.stack([cc / k * scale, zf - s / k * scale], axis=-1)
    heading = c * C_FACE ** 2
    tangent = np.stack([np.cos(heading), -np.sin(heading)], axis=-1)
    width = np.maximum(_row_width(v), join[:, 0] + 0.05)
    depth = zf - zb
    side = np.stack([width, zb + 0.47 * depth], axis=-1)
    back = np.stack([np.zeros_like(v), zb], axis=-1)
    m1 = 1.15 * np.linalg.norm(side - join, axis=-1)[:, None]
    m2 = 1.17 * np.linalg.norm(back - side, axis=-1)[:, None]
    t = np.linspace(0.0, 1.0, n)[None, :]
    down = np.array([0.0, -1.0])
    first = _hermite(join[:, None], (m1 * tangent)[:, None], side[:, None], (m1 * down)[:, None], t)
    second = _hermite(side[:, None], (m2 * down)[:, None], back[:, None], (m2 * [-1.0, 0.0])[:, None], t)
    curve = np.concatenate([first, second[:, 1:]], axis=1)
    seg = np.linalg.norm(np.diff(curve, axis=1), axis=-1)
    arc = np.concatenate([np.zeros((len(v), 1)), np.cumsum(seg, axis=1)], axis=1)
    return curve, arc / arc[:, -1:], yf, yb


def base_surface(c, v):
    """Base shape point (x, y, z) at parameters (c, v) (arrays of one shape), before the features."""
    c = np.asarray(c, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    shape = np.broadcast(c, v).shape
    c, v = np.broadcast_to(c, shape).ravel(), np.broadcast_to(v, shape).ravel()
    x, y, z = np.zeros_like(c), np.zeros_like(c), np.zeros_like(c)
    ac = np.abs(c)
    face = ac <= C_FACE
    if face.any():
        vf = v[face]
        rate = _spiral_rate(vf)
        k = np.sqrt(2.0 * rate / np.pi)
        s, cc = fresnel(ac[face] * k)
        scale = _face_scale(vf)
        yf, zf = front_point(vf)
        x[face], y[face], z[face] = cc / k * scale, yf, zf - s / k * scale
    rest = ~face
    if rest.any():
        rows, inverse = np.unique(v[rest], return_inverse=True)
        curve, frac, yf, yb = _back_curves(rows)
        tau = np.clip((ac[rest] - C_FACE) / (C_BACK - C_FACE), 0.0, 1.0)
        n = frac.shape[1]
        offset = 2.0 * np.arange(len(rows))[:, None]
        flat_frac = (frac + offset).ravel()
        query = tau + offset[inverse, 0]
        x[rest] = np.interp(query, flat_frac, curve[..., 0].ravel())
        z[rest] = np.interp(query, flat_frac, curve[..., 1].ravel())
        y[rest] = yf[inverse] + (yb[inverse] - yf[inverse]) * smoothstep(tau)
        del n
    # over the skull the loops round off into ellipses between the front and back points
    dome = smoothstep((v - 7.8) / 2.0)
    if dome.any():
        top = dome > 0
        yf, zf = front_point(v[top])
        yb, zb = back_point(v[top])
        theta = np.pi * ac[top] / C_BACK
        ex = _row_width(v[top]) * np.sin(theta)
        ez = 0.5 * (zf + zb) + 0.5 * (zf - zb) * np.cos(theta)
        x[top] += dome[top] * (ex - x[top])
        z[top] += dome[top] * (ez - z[top])
    x = np.sign(c) * x
    return x.reshape(shape), y.reshape(shape), z.reshape(shape)


# ---------------------------------------------------------------- face features (along +z)

def lid_sphere():
    """Centre (x, y, z) and radius of the sphere the lids of the left eye lie on (eyeball + gap)."""
    cx, _, cz = base_surface(np.array([EYE_CENTER_U]), np.array([EYE_ROW]))
    radius = EYEBALL_RADIUS + LID_GAP
    return np.array([float(cx[0]), IRIS_CENTRE_V, float(cz[0]) - 0.05 - radius]), radius


_LID_CENTER, _LID_RADIUS = lid_sphere()


def brow_shape(u, v):
    """(inside, weight) of the eyebrow band: 1 in the brow, fading over its edge (both sides)."""
    au = np.abs(u)
    centre = 3.47 + 0.17 * np.exp(-(((au - 2.45) / 1.05) ** 2))
    half = 0.17 - 0.035 * np.clip(au - 1.0, 0.0, 2.6)
    across = np.abs(v - centre) / half
    along = smoothstep((au - 0.72) / 0.25) * (1.0 - smoothstep((au - 3.35) / 0.3))
    return along * (1.0 - smoothstep((across - 0.7) / 0.6))


def hair_line(alpha):
    """Height (y) of the hairline at the fraction alpha = |c| / C_BACK of the way round the head."""
    knots = np.array([[0.0, 7.2], [0.12, 7.3], [0.2, 6.9], [0.24, 6.2], [0.27, 5.2], [0.30, 2.6],
                      [0.315, 2.4], [0.33, 3.6], [0.38, 4.3], [0.46, 4.1], [0.56, 1.0],
                      [0.7, -2.2], [0.85, -3.6], [1.0, -3.9]])
    return PchipInterpolator(knots[:, 0], knots[:, 1])(alpha)


def hair_weight(c, y, z=None):
    """1 on the scalp (above the hairline), fading over 0.25 below it; 0 on the ears."""
    w = smoothstep((y - hair_line(np.abs(c) / C_BACK)) / 0.25 + 0.5)
    if z is not None:
        w = w * (1.0 - ear_mask(y, z))
    return w


HAIRLINE_SOFT = 0.55  # the hair's colour fades in over this height across the hairline (fine hairs thinning out)


def hair_colour_weight(c, y, z):
    """How much of the hair's colour a scalp point takes: 0.5 at the hairline, fading (C1) over
    HAIRLINE_SOFT across it; 0 on the ears."""
    alpha = np.abs(c) / C_BACK
    slope = (hair_line(alpha + 1e-4) - hair_line(alpha - 1e-4)) / (2e-4 * C_BACK)  # dy/dc of the hairline
    across = (y - hair_line(alpha)) / np.sqrt(1.0 + slope ** 2)  # ~ distance to it (the sideburn's edge is steep)
    return smoothstep(across / HAIRLINE_SOFT + 0.4) * (1.0 - ear_mask(y, z))


def feature_height(u, v, x, y, z):
    """Feature height (along +z) at face parameters (u, v) whose base point is (x, y, z)."""
    au = np.abs(u)
    ax = np.abs(x)
    h = np.zeros_like(u, dtype=np.float64)

    # forehead: frontal eminences, temples
    h += 0.16 * _bump(u, v, 1.5, 5.0, 1.0, 1.2)
    h -= 0.1 * _bump(u, v, 4.1, 3.4, 0.6, 1.0)

    # brow ridge: an arched ridge above each eye, joined by the glabella
    brow_line = 3.42 + 0.16 * _pair(u, 2.1, 0.9)
    ridge = _gauss(v - brow_line, 0.32) * smoothstep((3.9 - au) / 0.9) * (0.55 + 0.45 * smoothstep(au / 1.2))
    h += 0.36 * ridge
    h += 0.12 * _bump(u, v, 0.0, 3.2, 0.5, 0.4)
    # the eyebrows: a raised band of hair on the skin
    h += 0.05 * brow_shape(u, v)

    # eye socket: a broad hollow under the brow
    h -= 0.62 * _bump(u, v, EYE_CENTER_U - 0.05, EYE_ROW + 0.05, 0.85, 0.7)
    h -= 0.18 * _bump(u, v, 1.15, 2.2, 0.35, 0.45)

    # cheeks and cheekbones
    h += 0.32 * _bump(u, v, 2.3, 0.6, 0.9, 0.8)
    h += 0.22 * _bump(u, v, 3.3, 1.3, 0.6, 0.45)
    h += 0.40 * _bump(u, v, 4.25, 1.0, 0.6, 0.55)  # the zygomatic arch: the far cheek's outline in three-quarter view
    h += 0.16 * _bump(u, v, 4.1, -3.4, 0.7, 0.8)  # the angle of the jaw
    h -= 0.16 * _bump(u, v, 3.9, -1.1, 0.7, 0.6)  # the hollow of the cheek below the cheekbone
    h -= 0.12 * _bump(u, v, 3.4, -1.3, 0.7, 0.9)  # hollow under the cheekbone

    # lower face: the muzzle (maxilla and teeth) and the chin
    h += 0.42 * _bump(u, v, 0.0, -2.2, 1.7, 1.3)
    h += 0.85 * _bump(u, v, 0.0, -4.05, 0.9, 0.55)  # the chin, forward of the lips in profile
    h -= 0.16 * _bump(u, v, 0.0, -3.1, 0.9, 0.22)  # groove under the lower lip

    # nose: dorsum from the bridge to the tip, tip bulb, alae, columella
    t = np.clip((EYE_ROW + 0.1 - v) / (EYE_ROW + 0.1 + 0.1), 0.0, 1.0)  # 0 at bridge .. 1 at tip
    width = 0.34 + 0.17 * t
    dorsum = (0.24 + 1.1 * t ** 1.15) * _gauss(au, width)
    dorsum *= np.where(v > EYE_ROW + 0.1, _gauss(v - EYE_ROW - 0.1, 0.45), 1.0)
    dorsum *= np.where(v < -0.1, _gauss(v + 0.1, 0.28), 1.0)
    h += dorsum
    h += 0.42 * _bump(u, v, 0.0, -0.25, 0.32, 0.36)
    h += 0.42 * _bump(u, v, 0.62, -0.45, 0.26, 0.22)
    h -= 0.1 * _bump(u, v, 0.84, -0.3, 0.12, 0.3)  # alar crease
    h += 0.25 * _bump(u, v, 0.0, -0.55, 0.14, 0.2)  # columella
    h -= 0.34 * nostril_shape(u, v)  # the nostrils: deep recesses under the tip

    # philtrum: a groove between two ridges from the nose to the lip
    phil = smoothstep((v - MOUTH_ROW - 0.25) / 0.15) * smoothstep((-0.62 - v) / 0.2)
    h += phil * (0.05 * _pair(u, 0.21, 0.08) - 0.035 * _gauss(au, 0.1))

    # nasolabial fold: a soft groove from the ala past the mouth corner
    fold_u = 0.95 + 0.55 * np.clip((-0.4 - v) / 1.9, 0.0, 1.3)
    fold = _gauss(au - fold_u, 0.16) * smoothstep((-0.3 - v) / 0.4) * smoothstep((v + 3.0) / 0.5)
    h -= 0.07 * fold

    # lips: the upper with a cupid's bow border, the lower fuller; both roll in at the slit
    envelope = np.exp(-((au / 1.3) ** 4))
    border = upper_lip_border(u)
    above = (v - MOUTH_ROW) / np.maximum(border - MOUTH_ROW, 1e-3)  # 0 at the slit, 1 at the border
    h += 0.3 * envelope * np.exp(-((above - 0.5) / 0.6) ** 4)
    h += 0.3 * np.exp(-((au / 1.15) ** 2)) * _gauss(v - MOUTH_ROW - 0.45, 0.42)  # the body of the upper lip
    h += 0.22 * np.exp(-((au / 1.05) ** 2)) * _gauss(v - MOUTH_ROW + 0.5, 0.3)  # and of the lower lip
    h += 0.05 * envelope * _gauss(v - border, 0.04)  # the white roll of the border
    lower_mid = MOUTH_ROW - 0.24 * (1.0 - 0.4 * (au / MOUTH_CORNER_U) ** 2)
    h += 0.36 * np.exp(-((au / 1.22) ** 4)) * np.exp(-((v - lower_mid) / 0.27) ** 4)
    h -= 0.1 * _bump(u, v, MOUTH_CORNER_U + 0.08, MOUTH_ROW, 0.14, 0.16)  # corner dimple

    # fade every feature out toward the wrapped sides and the edges
    h *= 1.0 - smoothstep((au - 4.6) / 0.8)

    # eyelids: lie on a sphere around the eyeball, blended into the socket (the blend is the lid fold)
    cx, cy, cz = _LID_CENTER
    r2 = _LID_RADIUS ** 2 - (ax - cx) ** 2 - (y - cy) ** 2
    lid = np.where(r2 > 0, cz + np.sqrt(np.maximum(r2, 0.0)) - z, -10.0)
    near_eye = smoothstep((1.6 - np.hypot(au - EYE_CENTER_U, v - EYE_ROW)) / 0.3)
    h = h + near_eye * (_smooth_max(h, lid, 0.35) - h)
    # around the opening (the corners included) the skin lies on the lid sphere itself
    t = _eye_t(au)
    seam = EYE_ROW + eye_tilt(au)
    inside = np.abs(t) <= 1.0
    to_edge = np.where(v >= seam, v - seam - eye_upper_offset(au), seam - eye_lower_offset(au) - v)
    corner_u = np.where(t < 0, EYE_INNER_U, EYE_OUTER_U)
    to_corner = np.hypot(au - corner_u, v - seam)
    opening = np.where(inside, np.maximum(to_edge, 0.0), to_corner)
    # the hug fades (C1) to 0 at the sphere's silhouette (r2 = 0) instead of stopping there: a cut at
    # r2 = 0 left a 0.3-0.5 cliff in the skin beside the inner corner (a position jump at x ~ 0.8)
    hug = (1.0 - smoothstep(opening / 0.35)) * smoothstep(r2 / LID_HUG_FADE)
    h = h + hug * (lid - h)

    # lid margins: the edge rolls back onto the eyeball, a rim the thickness of the lid
    seam = EYE_ROW + eye_tilt(au)
    d_up = v - (seam + eye_upper_offset(au))
    d_lo = (seam - eye_lower_offset(au)) - v
    along = 1.0 - smoothstep((np.abs(_eye_t(au)) - 0.9) / 0.35)
    d = np.where(v >= seam, d_up, d_lo)
    h -= along * 0.085 * _gauss(np.maximum(d, 0.0), 0.1)
    # upper lid crease (the fold above the lid) and a faint line under the lower lid
    crease = 1.0 - smoothstep((np.abs(_eye_t(au)) - 0.7) / 0.45)
    h -= crease * (0.06 * _gauss(d_up - 0.3, 0.12) + 0.03 * _gauss(d_lo - 0.22, 0.14))
    return h


def nostril_shape(u, v):
    """Weight of the nostril recesses (1 at their deepest), both sides."""
    return _bump(u, v, 0.3, -0.6, 0.1, 0.065)


# ---------------------------------------------------------------- ears (along +-x)

EAR_CENTRE = np.array([1.45, 0.75])  # (y, z) of the left ear's centre
EAR_TILT = np.radians(14.0)  # the top of the ear leans back


def _ear_coords(y, z):
    dy, dz = y - EAR_CENTRE[0], z - EAR_CENTRE[1]
    cos, sin = np.cos(EAR_TILT), np.sin(EAR_TILT)
    return cos * dy + sin * dz, -sin * dy + cos * dz


def ear_mask(y, z):
    """1 on the ear and just round it, 0 elsewhere."""
    ey, ez = _ear_coords(y, z)
    return 1.0 - smoothstep((np.hypot(ey / 2.05, ez / 1.2) - 1.0) / 0.25)


def ear_height(y, z):
    """Outward height of the ear (both sides) at base height y and depth z: helix, antihelix, concha, lobe."""
    dy, dz = y - EAR_CENTRE[0], z - EAR_CENTRE[1]
    cos, sin = np.cos(EAR_TILT), np.sin(EAR_TILT)
    ey = cos * dy + sin * dz  # along the ear, up
    ez = -sin * dy + cos * dz  # across the ear, toward the face
    a_y, a_z = 2.05, 1.2
    rho = np.hypot(ey / a_y, ez / a_z)
    lobe = 1.0 - smoothstep((ey / a_y + 0.45) / 0.35)  # the soft lower part has no rim
    back = smoothstep((0.6 - ez / a_z) / 1.4)  # the ear stands out most at its back edge
    plate = (0.3 + 1.25 * back) * (1.0 - smoothstep((rho - 0.72) / 0.55))
    helix = 0.3 * _gauss(rho - 0.84, 0.16) * (1.0 - lobe) * smoothstep((0.75 - ez / a_z) / 0.5)
    antihelix = 0.16 * _gauss(rho - 0.55, 0.07) * (1.0 - lobe) * smoothstep((0.5 + ey / a_y) / 0.3)
    concha = 0.5 * np.exp(-((((ey + 0.25) / 0.62) ** 2 + ((ez - 0.1) / 0.42) ** 2) ** 1.5))
    tragus = 0.18 * _gauss(np.hypot((ey + 0.3) / 0.25, (ez - 0.62) / 0.14), 1.0)
    # behind the ear the skin dips into a groove: the shadowed gap between the ear and the head
    groove = 0.3 * _gauss(rho - 1.07, 0.12) * smoothstep((-ez / a_z - 0.1) / 0.4)
    return plate + helix + antihelix - concha * (0.5 + 0.5 * back) + tragus - groove


# ---------------------------------------------------------------- the whole skin

HEAD_CENTRE = np.array([0.0, 2.5, 1.0])
HAIR_THICKNESS = 0.34
HAIR_LOCK = 0.85  # width of a lock of hair (across the head, in x)
HAIR_LOCK_DEPTH = 0.12  # how much the locks' ridges vary the thickness


def surface_point(c, v):
    """3D point of the skin at parameters (c, v): the base shape plus every feature."""
    c = np.asarray(c, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    x, y, z = base_surface(c, v)
    z = z + np.where(np.abs(c) < C_FACE + 0.5, feature_height(c, v, x, y, z), 0.0)
    x = x + np.sign(x) * ear_height(y, z) * smoothstep((np.abs(c) - C_FACE - 0.5) / 0.5)
    p = np.stack([x, y, z], axis=-1)
    radial = p - HEAD_CENTRE
    radial /= np.maximum(np.linalg.norm(radial, axis=-1, keepdims=True), 1e-9)
    p = p + (hair_height(c, v, x) * hair_weight(c, y, z) * hair_taper(c, y))[..., None] * radial
    return p


HAIR_TAPER = 0.9  # the hair thins to the skin over this height above the hairline (no helmet's ledge)


def hair_taper(c, y):
    """0 at the hairline's foot rising (C1) to 1 HAIR_TAPER above it: the cut hair thins to the skin."""
    return smoothstep((y - hair_line(np.abs(c) / C_BACK)) / HAIR_TAPER + 0.15)


def hair_height(c, v, x):
    """Thickness of the hair over the scalp: a fuller top, thinner over the temples and the nape,
    combed into soft locks, ridges at fixed x (lateral) that run back over the top and down the back
    and wander a little as they go, so the cap is not a painted shell. (Ridges at fixed c, round
    the head, ran together into a pinched point at the crown.)"""
    alpha = np.abs(c) / C_BACK
    fullness = 0.55 + 0.45 * smoothstep((v - 5.0) / 4.0)  # the top stands higher than the sides
    phase = 2.0 * np.pi * np.asarray(x) / HAIR_LOCK + 1.3 * np.sin(0.45 * v + 3.0 * alpha)
    locks = 0.5 * np.cos(phase) * (1.0 - smoothstep((np.abs(x) - 2.5) / 2.0))  # fading out down the sides
    return HAIR_THICKNESS * fullness * (1.0 + HAIR_LOCK_DEPTH * locks)
