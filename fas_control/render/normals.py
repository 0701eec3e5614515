"""Per-frame vertex normals from a precomputed vertex-corner incidence matrix (no trimesh rebuild)."""
from __future__ import annotations

import numpy as np
import scipy.sparse


def corner_incidence(faces: np.ndarray, n_vertices: int) -> scipy.sparse.csr_matrix:
    """Sparse (n_vertices, 3 * n_faces) matrix: entry (v, k * n_faces + f) is 1 where corner k of face f is v."""
    faces = np.asarray(faces, dtype=np.int64)
    n_corners = faces.size
    return scipy.sparse.csr_matrix(
        (np.ones(n_corners), (faces.T.ravel(), np.arange(n_corners))), shape=(n_vertices, n_corners))


def face_incidence(faces: np.ndarray, n_vertices: int) -> scipy.sparse.csr_matrix:
    """Sparse (n_vertices, n_faces) matrix: 1 where the vertex is a corner of the face."""
    faces = np.asarray(faces, dtype=np.int64)
    return scipy.sparse.csr_matrix(
        (np.ones(faces.size), (faces.ravel(), np.repeat(np.arange(len(faces)), 3))),
        shape=(n_vertices, len(faces)))


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.einsum("ij,ij->i", a, b)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    # np.cross is about twice as slow for (M, 3) inputs
    return np.stack([a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1],
                     a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2],
                     a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]], axis=1)


def _normalize(vectors: np.ndarray) -> np.ndarray:
    length = np.sqrt(_dot(vectors, vectors))[:, None]
    return np.divide(vectors, length, out=np.zeros_like(vectors), where=length > 0)


def triangle_edges(vertices: np.ndarray, corner_indices) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Edge vectors e0 = p1 - p0, e1 = p2 - p1, e2 = p0 - p2, each (M, 3)."""
    p0, p1, p2 = (np.take(vertices, index, axis=0) for index in corner_indices)
    return p1 - p0, p2 - p1, p0 - p2


def corner_angles(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Interior angle (M, 3) of every triangle at each of its corners."""
    e0, e1, e2 = triangle_edges(vertices, np.asarray(faces).T)
    double_area = np.sqrt(_dot(c := _cross(e0, e1), c))
    # corner k lies between edge k and the reversed edge k-1; |a x b| is 2 * area at every corner
    return np.arctan2(double_area[:, None], -np.stack([_dot(e0, e2), _dot(e1, e0), _dot(e2, e1)], axis=1))


class VertexNormals:
    """Vertex normals for a fixed topology: `normals = VertexNormals(faces, n)(vertices)`.

    weighting="angle" (trimesh's `vertex_normals`) weights each face normal by the corner angle;
    "area" sums the raw cross products (area-weighted, about a third cheaper).
    """

    def __init__(self, faces: np.ndarray, n_vertices: int, weighting: str = "angle"):
        if weighting not in ("angle", "area"):
            raise ValueError(f"weighting must be 'angle' or 'area', not {weighting!r}")
        self.faces = np.asarray(faces, dtype=np.int64)
        self.n_vertices = int(n_vertices)
        self.weighting = weighting
        self._corner_indices = [np.ascontiguousarray(column) for column in self.faces.T]
        self._corners = None  # corner_incidence, made on the first angle-weighted call
        self.vertex_faces = face_incidence(self.faces, self.n_vertices)
        self._work: tuple | None = None  # float32 buffers of area_sums, made on first use

    def area_sums(self, vertices: np.ndarray) -> np.ndarray:
        """Area-weighted vertex normals, not normalised: (N, 3) float32, for a shader that normalises.

        The renderer's per-frame path: float32, column-wise gathers into preallocated buffers and
        no normalisation, about 3x cheaper than `__call__` (the direction matches its "area" weighting).
        """
        if np.shape(vertices) != (self.n_vertices, 3):
            raise ValueError(f"vertices must have shape ({self.n_vertices}, 3), not {np.shape(vertices)}")
        if self._work is None:
            n_faces = len(self.faces)
            self._work = (np.empty((3, self.n_vertices), np.float32),
                          *(np.empty((3, n_faces), np.float32) for _ in range(3)),
                          np.empty((n_faces, 3), np.float32), self.vertex_faces.astype(np.float32))
        xyz, p0, e1, e2, cross, vertex_faces = self._work
        np.copyto(xyz, np.asarray(vertices).T, casting="same_kind")
        i0, i1, i2 = self._corner_indices
        np.take(xyz, i0, axis=1, out=p0)
        np.take(xyz, i1, axis=1, out=e1)
        np.take(xyz, i2, axis=1, out=e2)
        e1 -= p0  # p1 - p0
        e2 -= p0  # p2 - p0
        (ax, ay, az), (bx, by, bz) = e1, e2
        np.multiply(ay, bz, out=cross[:, 0])
        cross[:, 0] -= az * by
        np.multiply(az, bx, out=cross[:, 1])
        cross[:, 1] -= ax * bz
        np.multiply(ax, by, out=cross[:, 2])
        cross[:, 2] -= ay * bx
        return vertex_faces @ cross

    def __call__(self, vertices: np.ndarray) -> np.ndarray:
        """Unit normals (N, 3) float64 for `vertices` (N, 3); zero where a vertex has no area."""
        vertices = np.asarray(vertices, dtype=np.float64)
        if vertices.shape != (self.n_vertices, 3):
            raise ValueError(f"vertices must have shape ({self.n_vertices}, 3), not {vertices.shape}")
        e0, e1, e2 = triangle_edges(vertices, self._corner_indices)
        cross = _cross(e0, e1)
        if self.weighting == "area":
            return _normalize(self.vertex_faces @ cross)
        double_area = np.sqrt(_dot(cross, cross))
        unit = cross / np.where(double_area > 0, double_area, 1.0)[:, None]
        cosine_terms = [-_dot(e0, e2), -_dot(e1, e0), -_dot(e2, e1)]
        per_corner = np.concatenate([np.arctan2(double_area, c)[:, None] * unit for c in cosine_terms])
        if self._corners is None:
            self._corners = corner_incidence(self.faces, self.n_vertices)
        return _normalize(self._corners @ per_corner)
