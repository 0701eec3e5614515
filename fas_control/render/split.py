"""Which part of the skin a frame must redraw: the triangles a deformation can reach, and the rest.

About half of the default head (the back of the skull, hair, neck, ears) never moves under any
muscle, the jaw or the lids. The renderer draws those triangles once, at rest, into its backdrop
(colour and depth) and per frame uploads, normals and draws only the triangles whose position or
shading can change. Pure numpy: `movable_vertices(deformer)` finds the vertices a rig can move,
`split_skin(faces, n, moving)` the triangles and vertices each frame needs.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .normals import VertexNormals

MAX_MOVING_SHARE = 0.8  # more of the skin than this moving: the split saves too little, draw it whole


@dataclass
class SkinSplit:
    """The skin cut into a per-frame mesh and a static rest drawn once (indices into the skin)."""

    moving: np.ndarray          # (N,) bool: vertices whose position may change
    fixed: np.ndarray           # indices of the other vertices (checked each frame: still at rest?)
    drawn: np.ndarray           # indices of the per-frame mesh's vertices (sorted)
    drawn_faces: np.ndarray     # (T, 3) the per-frame triangles, indices into `drawn`
    changing_faces: np.ndarray  # (C, 3) those whose shape can change, indices into `drawn`
    static_faces: np.ndarray    # (S, 3) triangles drawn once at rest, indices into the skin
    redrawn: np.ndarray         # (F,) bool over the skin's triangles: those drawn per frame (drawn_faces, in order)


def _any_corner(flags: np.ndarray) -> np.ndarray:
    """(F,) bool: a triangle with at least one flagged corner, from (F, 3) corner flags (faster than any(axis=1))."""
    return flags[:, 0] | flags[:, 1] | flags[:, 2]


def split_skin(faces: np.ndarray, n_vertices: int, moving) -> SkinSplit:
    """Split the skin for the vertices `moving` (bool mask or indices) may move: a triangle with a
    moving corner changes shape; a vertex of such a triangle changes its normal; a triangle with
    such a vertex changes its shading and is drawn every frame; the others are static."""
    faces = np.asarray(faces, dtype=np.int64)
    mask = np.zeros(n_vertices, dtype=bool)
    mask[np.asarray(moving)] = True
    changing = _any_corner(mask[faces])
    turning = np.zeros(n_vertices, dtype=bool)  # normal may change
    turning[faces[changing].ravel()] = True
    redrawn = _any_corner(turning[faces])
    in_drawn = np.zeros(n_vertices, dtype=bool)
    in_drawn[faces[redrawn].ravel()] = True
    drawn = np.flatnonzero(in_drawn)
    compact = np.full(n_vertices, -1, dtype=np.int64)
    compact[drawn] = np.arange(len(drawn))
    return SkinSplit(mask, np.flatnonzero(~mask), drawn, compact[faces[redrawn]], compact[faces[changing]],
                     faces[~redrawn], redrawn)


def movable_vertices(deformer) -> np.ndarray:
    """(N,) bool: the vertices some activation of `deformer`'s rig moves (each muscle alone at half
    and full range, the jaw at half and full range, everything at full range together); the
    renderer still checks every frame and grows the set if a frame moves another vertex."""
    from fas_control.model.deformer import JAW_RANGE, MUSCLE_RANGE

    rest = np.asarray(deformer.rest)
    n_muscles = len(deformer.muscle_names)
    top, jaw_top = MUSCLE_RANGE[1], JAW_RANGE[1]
    poses = [(np.full(n_muscles, top), jaw_top), (np.zeros(n_muscles), jaw_top / 2)]
    for i in range(n_muscles):
        for level in (top / 2, top):
            a = np.zeros(n_muscles)
            a[i] = level
            poses.append((a, 0.0))
    moved = np.zeros(len(rest), dtype=bool)
    for a, jaw in poses:
        moved |= np.any(deformer.deform_vector(a, jaw) != rest, axis=1)
    return moved


class SplitNormals:
    """Area-summed normals (not normalised, float32) of the per-frame mesh's vertices: the changing
    triangles' cross products each frame, plus the constant sum of the static-shape ones around them."""

    def __init__(self, split: SkinSplit, faces: np.ndarray, rest: np.ndarray):
        faces = np.asarray(faces, dtype=np.int64)
        n = len(rest)
        compact = np.full(n, -1, dtype=np.int64)
        compact[split.drawn] = np.arange(len(split.drawn))
        # the still triangles round a drawn vertex (only those add to its normal): their cross products, summed
        ring = compact[faces]
        ring_faces = faces[~_any_corner(split.moving[faces]) & _any_corner(ring >= 0)]
        p0, p1, p2 = (rest[ring_faces[:, k]] for k in range(3))
        cross = np.cross(p1 - p0, p2 - p0)
        corners = compact[ring_faces].ravel()
        keep = corners >= 0
        weights = np.repeat(cross, 3, axis=0)[keep]
        self.constant = np.ascontiguousarray(np.stack(
            [np.bincount(corners[keep], weights=weights[:, k], minlength=len(split.drawn)) for k in range(3)],
            axis=1), dtype=np.float32)
        self._changing = VertexNormals(split.changing_faces, len(split.drawn), weighting="area")

    def __call__(self, drawn_vertices: np.ndarray) -> np.ndarray:
        """(D, 3) float32 normals for the per-frame mesh's vertices (D, 3)."""
        out = self._changing.area_sums(drawn_vertices)
        out += self.constant
        return out
