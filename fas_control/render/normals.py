"""Per-frame vertex normals from a precomputed vertex-corner incidence matrix (no trimesh rebuild)."""
from __future__ import annotations

import numpy as np
import scipy.sparse


def corner_incidence(faces: np.ndarray, n_vertices: int) -> scipy.sparse.csr_matrix:
    """Sparse (n_vertices, 3 * n_faces) matrix: entry (v, 3f + k) is 1 where corner k of face f is v."""
    faces = np.asarray(faces, dtype=np.int64)
    n_corners = faces.size
    return scipy.sparse.csr_matrix(
        (np.ones(n_corners), (faces.ravel(), np.arange(n_corners))), shape=(n_vertices, n_corners))


def face_normals(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit face normals (M, 3) and the raw cross products (twice the area vectors)."""
    tri = vertices[faces]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    length = np.linalg.norm(cross, axis=1, keepdims=True)
    return np.divide(cross, length, out=np.zeros_like(cross), where=length > 0), cross


def corner_angles(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Interior angle (M, 3) of every triangle at each of its corners."""
    tri = vertices[faces]
    to_next = np.roll(tri, -1, axis=1) - tri
    to_prev = np.roll(tri, 1, axis=1) - tri
    sine = np.linalg.norm(np.cross(to_next, to_prev), axis=2)
    cosine = np.einsum("mki,mki->mk", to_next, to_prev)
    return np.arctan2(sine, cosine)


def _normalize(vectors: np.ndarray) -> np.ndarray:
    length = np.linalg.norm(vectors, axis=1, keepdims=True)
    return np.divide(vectors, length, out=np.zeros_like(vectors), where=length > 0)


class VertexNormals:
    """Vertex normals for a fixed topology: `normals = VertexNormals(faces, n)(vertices)`.

    weighting="angle" (trimesh's `vertex_normals`) weights each face normal by the corner angle;
    "area" sums the raw cross products (cheaper, area-weighted).
    """

    def __init__(self, faces: np.ndarray, n_vertices: int, weighting: str = "angle"):
        if weighting not in ("angle", "area"):
            raise ValueError(f"weighting must be 'angle' or 'area', not {weighting!r}")
        self.faces = np.asarray(faces, dtype=np.int64)
        self.n_vertices = int(n_vertices)
        self.weighting = weighting
        self.corners = corner_incidence(self.faces, self.n_vertices)
        self.vertex_faces = scipy.sparse.csr_matrix(
            (np.ones(self.faces.size), (self.faces.ravel(), np.repeat(np.arange(len(self.faces)), 3))),
            shape=(self.n_vertices, len(self.faces)))

    def __call__(self, vertices: np.ndarray) -> np.ndarray:
        """Unit normals (N, 3) float64 for `vertices` (N, 3); zero where a vertex has no area."""
        vertices = np.asarray(vertices, dtype=np.float64)
        if vertices.shape != (self.n_vertices, 3):
            raise ValueError(f"vertices must have shape ({self.n_vertices}, 3), not {vertices.shape}")
        unit, cross = face_normals(vertices, self.faces)
        if self.weighting == "area":
            return _normalize(self.vertex_faces @ cross)
        weights = corner_angles(vertices, self.faces)
        per_corner = (weights[:, :, None] * unit[:, None, :]).reshape(-1, 3)
        return _normalize(self.corners @ per_corner)
