"""Wrinkle lines in the shading: where a frame compresses the skin, fine lines run across the
compression, drawn by tilting the vertex normals only (the mesh keeps its shape, so no crease).

Each skin vertex gets two directions in its rest tangent plane, up the face (d1) and round it
(d2 = n x d1), and for each the 1-ring neighbours best aligned with -d and +d. A frame measures the
skin's stretch along each direction as |p(a) - p(b)| / |rest(a) - rest(b)|; compression c =
S((1 - stretch) / FULL_AT) (S the smoothstep) raises a height field c A lambda / (2 pi)
cos(2 pi phi / lambda) with phi the rest coordinate along that direction (height for d1, the arc
round the head's vertical axis for d2), so its lines stay on the skin as it moves. The normal
tilts by its slope, c A sin(2 pi phi / lambda) along the direction's current chord. At rest
(stretch 1) every offset is exactly 0. Brows raised (frontalis) give the forehead's horizontal
lines, AU4 the vertical lines between the brows, AU9 the lines across the nose's root, AU6 and the
eye sphincter lines at the eye corners; only where skin forms lines (ZONES: the forehead, between
the brows, the nose, the eye corners; the cheeks and the chin bunch instead). Pure numpy; `Wrinkles(face).offsets(vertices)`: offsets for the normals of `Wrinkles.index`.
"""
from __future__ import annotations

import numpy as np

WAVELENGTH = 0.8  # rig units between two lines (about 9 mm on the default head)
AMPLITUDE = 0.4    # the lines' slope at full compression
BREAK, BREAK_DEPTH = 2.7, 0.6  # along a line its depth falls by up to this share, every BREAK units
FULL_AT = 0.25     # compression (1 - stretch) at which the lines are fully formed
MIN_SAMPLES = 3.0  # fewer rest edges per wavelength than this and the lines fade out (they would alias)
NO_LINES = ("hair", "brow", "lash", "teeth", "tongue", "mouth_inner", "nostril", "eyeball", "iris", "pupil", "cornea",
            "sclera", "socket")  # parts (Face.parts name prefixes) that never wrinkle


def _smoothstep(t):
    t = np.clip(t, 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def wrinkle_vertices(face) -> np.ndarray:
    """Vertex mask of the skin that can wrinkle: every vertex but those of NO_LINES parts."""
    faces = np.asarray(face.faces)
    mask = np.zeros(len(face.vertices), dtype=bool)
    mask[np.unique(faces)] = True
    for name, triangles in (getattr(face, "parts", None) or {}).items():
        if name.startswith(NO_LINES):
            mask[np.unique(faces[np.asarray(triangles, dtype=np.int64)])] = False
    return mask


# Where skin wrinkles (from the landmarks): (landmarks whose mean is the centre, outward shift of the
# centre in x per unit of its own x sign, radius, gain). Lines are full within 0.6 radius, none beyond
# it; the gain deepens them where the skin folds more than it is squeezed (the eye corners: AU6
# squeezes them about half as much as raised brows squeeze the forehead).
ZONES = (
    (("nose_bridge", "brow_inner_left", "brow_inner_right"), 0.0, 1.6, 1.0),  # between the brows, the nose's root
    (("eye_outer_corner_left",), 0.8, 1.2, 2.0), (("eye_outer_corner_right",), 0.8, 1.2, 2.0),  # crow's feet
    (("nose_bridge", "nose_tip"), 0.0, 1.5, 1.0),  # the nose's sides ("bunny lines", AU9)
)
FOREHEAD_FROM = ("brow_mid_left", "brow_mid_right")  # the forehead: above these by FOREHEAD_RISE, full 0.6 higher
FOREHEAD_RISE = 0.15


def wrinkle_weights(face, up=(0.0, 1.0, 0.0)) -> np.ndarray:
    """Per vertex, how much the skin there forms lines (0 none, 1 the forehead's; the forehead, between
    the brows, the nose, the eye corners); 1 everywhere on a face without those landmarks."""
    rest = np.asarray(face.vertices, dtype=np.float64)
    marks = getattr(face, "landmarks", None) or {}
    names = {n for zone in ZONES for n in zone[0]} | set(FOREHEAD_FROM)
    if not names <= set(marks):
        return np.ones(len(rest))
    at = {n: rest[marks[n]] for n in names}
    up = np.asarray(up, dtype=np.float64) / np.linalg.norm(up)
    brow = np.mean([at[n] @ up for n in FOREHEAD_FROM])
    weight = _smoothstep((rest @ up - brow - FOREHEAD_RISE) / 0.6)
    for landmarks, shift, radius, gain in ZONES:
        centre = np.mean([at[n] for n in landmarks], axis=0)
        centre[0] += shift * np.sign(centre[0])
        distance = np.linalg.norm(rest - centre, axis=1)
        weight = np.maximum(weight, gain * (1.0 - _smoothstep((distance - 0.6 * radius) / (0.4 * radius))))
    return weight


def _extreme_neighbours(rest, faces, index, direction):
    """For each vertex in `index`: its 1-ring neighbours best aligned with -direction and +direction."""
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    edges = np.unique(np.concatenate([edges, edges[:, ::-1]]), axis=0)
    position = np.full(len(rest), -1, dtype=np.int64)
    position[index] = np.arange(len(index))
    edges = edges[position[edges[:, 0]] >= 0]
    source = position[edges[:, 0]]
    edge = rest[edges[:, 1]] - rest[edges[:, 0]]
    along = np.einsum("ij,ij->i", edge, direction[source]) / np.maximum(np.linalg.norm(edge, axis=1), 1e-12)
    order = np.lexsort((along, source))
    source, target = source[order], edges[order, 1]
    starts = np.searchsorted(source, np.arange(len(index)))
    ends = np.searchsorted(source, np.arange(len(index)), side="right") - 1
    lonely = ends < starts  # no neighbour at all: both ends are the vertex itself
    low = np.where(lonely, index, target[np.minimum(starts, len(target) - 1)])
    high = np.where(lonely, index, target[np.maximum(ends, 0)])
    return low, high


class Wrinkles:
    """Normal offsets of the wrinkle lines for a face's skin (rest pose = no offsets)."""

    def __init__(self, face, up=(0.0, 1.0, 0.0), centre=None, wavelength: float = WAVELENGTH,
                 amplitude: float = AMPLITUDE):
        rest = np.asarray(face.vertices, dtype=np.float64)
        faces = np.asarray(face.faces, dtype=np.int64)
        zone = wrinkle_weights(face, up)
        self.index = np.flatnonzero(wrinkle_vertices(face) & (zone > 0))
        self.zone = zone[self.index]
        normals = np.zeros_like(rest)
        cross = np.cross(rest[faces[:, 1]] - rest[faces[:, 0]], rest[faces[:, 2]] - rest[faces[:, 0]])
        for k in range(3):
            np.add.at(normals, faces[:, k], cross)
        n = normals[self.index]
        n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
        up = np.asarray(up, dtype=np.float64) / np.linalg.norm(up)
        d1 = up - (n @ up)[:, None] * n
        flat = np.linalg.norm(d1, axis=1) < 1e-6  # the tangent plane is level: any direction in it
        d1[flat] = np.cross(n[flat], [1.0, 0.0, 0.0])
        d1 /= np.maximum(np.linalg.norm(d1, axis=1, keepdims=True), 1e-12)
        d2 = np.cross(n, d1)
        centre = rest.mean(axis=0) if centre is None else np.asarray(centre, dtype=np.float64)
        p = rest[self.index] - centre
        lateral = np.cross(up, [0.0, 0.0, 1.0]) if abs(up[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
        forward = np.cross(lateral, up)
        height = p @ up
        radius = np.linalg.norm(p - height[:, None] * up, axis=1).mean()
        arc = radius * np.arctan2(p @ lateral, p @ forward)
        self.ends = []  # per direction: (low, high, rest chord length, sin(2 pi phi / lambda))
        for direction, phase, along in ((d1, height, arc), (d2, arc, height)):
            low, high = _extreme_neighbours(rest, faces, self.index, direction)
            chord = np.linalg.norm(rest[high] - rest[low], axis=1)
            # lines of uneven depth: deeper and fainter every BREAK along their length, not stripes
            depth = 1.0 - BREAK_DEPTH * (0.5 + 0.5 * np.sin(2.0 * np.pi * along / BREAK + 0.7))
            wave = np.sin(2.0 * np.pi * phase / wavelength) * self.zone * depth
            self.ends.append((low, high, np.where(chord > 0, chord, 1.0), wave * (chord > 0)))
        spacing = float(np.median(np.concatenate([e[2] for e in self.ends]))) / 2.0
        self.amplitude = amplitude * float(_smoothstep((wavelength / max(spacing, 1e-12) - MIN_SAMPLES) / 2.0))

    def plan(self, which=None):
        """The arrays offsets() reads for the vertices self.index[which] (default all), made once per cut."""
        which = np.arange(len(self.index)) if which is None else np.asarray(which, dtype=np.int64)
        low = np.concatenate([e[0][which] for e in self.ends])
        high = np.concatenate([e[1][which] for e in self.ends])
        rest_chord = np.concatenate([e[2][which] for e in self.ends])
        wave = self.amplitude * np.concatenate([e[3][which] for e in self.ends])
        live = wave != 0.0
        return len(which), len(self.ends), low, high, rest_chord, wave, live.any()

    def offsets(self, vertices, plan=None) -> np.ndarray:
        """(k, 3) float32 offsets to add to the unit normals of the planned vertices (default: all of
        self.index) for a frame's `vertices`."""
        count, directions, low, high, rest_chord, wave, live = self.plan() if plan is None else plan
        if not live:
            return np.zeros((count, 3), np.float32)
        vertices = np.asarray(vertices)
        chord = np.take(vertices, high, axis=0)
        chord -= np.take(vertices, low, axis=0)
        length = np.sqrt(np.einsum("ij,ij->i", chord, chord))
        squeeze = _smoothstep((1.0 - length / rest_chord) * (1.0 / FULL_AT))
        chord *= (wave * squeeze / np.maximum(length, 1e-12))[:, None]
        return chord.reshape(directions, count, 3).sum(axis=0).astype(np.float32)


def add_wrinkles(normals: np.ndarray, rows: np.ndarray, offsets: np.ndarray) -> None:
    """normals[rows] += |normals[rows]| x offsets, in place (normals may be unnormalised area sums)."""
    if not len(rows):
        return
    n = np.take(normals, rows, axis=0)
    n += np.sqrt(np.einsum("ij,ij->i", n, n))[:, None] * offsets
    normals[rows] = n
