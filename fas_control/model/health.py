"""Mesh health of a deformed face against its rest mesh: flipped triangles, new creases, crossings.

Pure functions used by bench/mesh_health.py and tests/test_mesh_health.py.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .bend import interior_edges  # noqa: F401  (re-exported: the crease check's edges)
from .deformer import skin_face_index, skin_faces
from .eyelid import boundary_chain, boundary_graph

CROSSING_TOL = 1e-3  # of the opening's width: margins that meet may touch within this

# (corner, corner, upper middle, lower middle) landmarks of each opening whose margins must not cross
OPENINGS = {
    "mouth": ("mouth_corner_right", "mouth_corner_left", "upper_lip_center", "lower_lip_center"),
    "eye_left": ("eye_inner_corner_left", "eye_outer_corner_left", "upper_lid_left", "lower_lid_left"),
    "eye_right": ("eye_inner_corner_right", "eye_outer_corner_right", "upper_lid_right", "lower_lid_right"),
}


def _normals(vertices, faces):
    p = vertices[faces]
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    area = np.linalg.norm(n, axis=1)
    return n / np.where(area > 0, area, 1.0)[:, None], area


@dataclass
class Health:
    flipped: int          # triangles whose normal reverses against rest
    crease: float         # worst growth of the dihedral angle over the skin's interior edges (degrees)
    crossings: int        # upper margin vertices below the lower margin (lips and lids)


class HealthCheck:
    """Precomputed rest normals, interior edges and opening margins of one face."""

    def __init__(self, face, up=(0.0, 1.0, 0.0), forward=(0.0, 0.0, 1.0), skip_faces=None):
        self.faces = np.asarray(face.faces)
        keep = np.ones(len(self.faces), bool)
        if skip_faces is not None:
            keep[skip_faces] = False
        self.keep = np.flatnonzero(keep)
        self.rest = np.asarray(face.vertices)
        self.rest_normals, area = _normals(self.rest, self.faces)
        self.keep = self.keep[area[self.keep] > 0]
        pairs = interior_edges(self.faces)
        # creases are measured on the skin: the mouth cavity, teeth and tongue are seen only
        # through the opening (their triangles still count for flips)
        skin_mask = np.zeros(len(self.faces), dtype=bool)
        skin_mask[skin_face_index(face)] = True
        pairs = pairs[keep[pairs].all(axis=1) & skin_mask[pairs].all(axis=1) & (area[pairs] > 0).all(axis=1)]
        self.pairs = pairs
        self.rest_dihedral = self._dihedral(self.rest_normals)
        up = np.asarray(up, float) / np.linalg.norm(up)
        lateral = np.cross(up, np.asarray(forward, float))
        self.plane = np.stack([lateral / np.linalg.norm(lateral), up], axis=1)
        skin = skin_faces(face)
        graph, on_boundary = boundary_graph(skin, len(self.rest))
        self.margins = {}
        if len(on_boundary):
            for name, (c0, c1, top, bottom) in OPENINGS.items():
                if not all(k in face.landmarks for k in (c0, c1, top, bottom)):
                    continue
                snap = {k: int(on_boundary[np.argmin(np.linalg.norm(self.rest[on_boundary]
                                                                     - face.vertices[face.landmarks[k]], axis=1))])
                        for k in (c0, c1, top, bottom)}
                upper = boundary_chain(graph, self.rest, snap[c0], snap[c1], snap[bottom])
                lower = boundary_chain(graph, self.rest, snap[c0], snap[c1], snap[top])
                if upper is not None and lower is not None and len(upper) > 2 and len(lower) > 2:
                    self.margins[name] = (upper[1:-1], lower, snap[c0], snap[c1])

    def _dihedral(self, normals):
        a, b = normals[self.pairs[:, 0]], normals[self.pairs[:, 1]]
        return np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", a, b), -1.0, 1.0)))

    def _gaps(self, vertices, upper, lower, c0, c1):
        """Height of each upper-margin vertex over the lower margin polyline (front plane), and `inside`."""
        pu, pl = vertices[upper] @ self.plane, vertices[lower] @ self.plane
        x0, x1 = sorted((vertices[c0] @ self.plane[:, 0], vertices[c1] @ self.plane[:, 0]))
        order = np.argsort(pl[:, 0])
        inside = (pu[:, 0] > x0) & (pu[:, 0] < x1)
        return pu[:, 1] - np.interp(pu[:, 0], pl[order, 0], pl[order, 1]), inside, x1 - x0

    def crossings(self, vertices) -> int:
        """Upper-margin vertices newly below the lower margin (front plane) by more than CROSSING_TOL
        of the opening's width, over all openings (lips that touch at rest may touch, not cross)."""
        count = 0
        for upper, lower, c0, c1 in self.margins.values():
            rest_gap, _, width = self._gaps(self.rest, upper, lower, c0, c1)
            gap, inside, _ = self._gaps(np.asarray(vertices), upper, lower, c0, c1)
            tol = CROSSING_TOL * width
            count += int(np.sum(inside & (gap < -tol) & (rest_gap >= -tol)))
        return count

    def check(self, vertices) -> Health:
        normals, area = _normals(np.asarray(vertices), self.faces)
        dots = np.einsum("ij,ij->i", normals[self.keep], self.rest_normals[self.keep])
        flipped = int(np.sum((dots < 0) & (area[self.keep] > 0)))
        change = self._dihedral(normals) - self.rest_dihedral  # a fold that flattens is no new crease
        return Health(flipped, float(change.max()) if len(change) else 0.0, self.crossings(vertices))
