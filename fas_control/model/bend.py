"""Least-bend extension of a displacement field over a triangle mesh (pure numpy and scipy).

Given the displacement of some vertices (the fixed ones), the free vertices get the displacement
that bends the surface least: the sum over interior edges of w_e (dtheta_e)^2, dtheta_e the change
of the edge's bend angle linearised at rest and w_e = |e|^2 / (A1 + A2) the discrete-shells weight
(Grinspun et al. 2003), plus a small stretch term (the edges' linearised strain) and the uniform
cotangent Laplacian's smoothness, which fix the sliding that bending alone does not see. A shift
costs nothing; a turn costs a little (the Laplacian term is not rotation-invariant).
"""
from __future__ import annotations

import numpy as np

STRETCH = 0.01  # weight of the edges' linearised strain, against the bending
SMOOTH = 0.3    # weight of the cotangent Laplacian (smooth sliding), against the bending
STEP = 1e-6     # central-difference step of the bend angles' derivatives


def interior_edges(faces):
    """(E, 2) pairs of triangle indices that share an edge (edges used by exactly two triangles)."""
    faces = np.asarray(faces)
    edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    tri = np.tile(np.arange(len(faces)), 3)
    key = edges[:, 0].astype(np.int64) * (faces.max() + 1) + edges[:, 1]
    order = np.argsort(key, kind="stable")
    key, tri = key[order], tri[order]
    same = np.flatnonzero(key[1:] == key[:-1])
    # keep only edges with exactly two triangles (not three or more)
    single = np.ones(len(same), bool)
    single[1:] &= same[1:] != same[:-1] + 1
    single[:-1] &= same[:-1] + 1 != same[1:]
    same = same[single]
    return np.column_stack([tri[same], tri[same + 1]])


def diamonds(faces) -> np.ndarray:
    """(E, 4) vertices (a, b, c, d) of each interior edge: its ends a, b in the first triangle's
    winding (a, b, c) and the corners c, d opposite it in its two triangles."""
    faces = np.asarray(faces)
    pairs = interior_edges(faces)
    fa, fb = faces[pairs[:, 0]], faces[pairs[:, 1]]
    on_edge = (fa[:, :, None] == fb[:, None, :]).any(axis=2)
    rows = np.arange(len(fa))
    k = np.argmin(on_edge, axis=1)  # fa's corner off the edge
    d = fb[rows, np.argmin((fb[:, :, None] == fa[:, None, :]).any(axis=2), axis=1)]
    return np.column_stack([fa[rows, (k + 1) % 3], fa[rows, (k + 2) % 3], fa[rows, k], d])


def bend_angles(x: np.ndarray) -> np.ndarray:
    """Signed bend angle (radians) of each diamond x (E, 4, 3) across its edge: triangles (a, b, c), (b, a, d)."""
    a, b, c, d = x[:, 0], x[:, 1], x[:, 2], x[:, 3]
    n1, n2 = np.cross(b - a, c - a), np.cross(a - b, d - b)
    e = (b - a) / np.linalg.norm(b - a, axis=1, keepdims=True)
    return np.arctan2(np.einsum("ij,ij->i", np.cross(n1, n2), e), np.einsum("ij,ij->i", n1, n2))


def _area(p, q, r):
    return 0.5 * np.linalg.norm(np.cross(q - p, r - p), axis=1)


def bend_jacobian(points, faces):
    """(J, w): the sparse (E, 3N) derivative of the interior edges' bend angles by the vertex
    coordinates (central differences) and each edge's discrete-shells weight |e|^2 / (A1 + A2)."""
    from scipy.sparse import coo_matrix
    quads = diamonds(faces)
    x = np.asarray(points, dtype=np.float64)[quads]
    rows, cols, vals = [], [], []
    for k in range(4):
        for axis in range(3):
            plus, minus = x.copy(), x.copy()
            plus[:, k, axis] += STEP
            minus[:, k, axis] -= STEP
            rows.append(np.arange(len(quads)))
            cols.append(3 * quads[:, k] + axis)
            vals.append((bend_angles(plus) - bend_angles(minus)) / (2 * STEP))
    jac = coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                     shape=(len(quads), 3 * len(points))).tocsr()
    area = _area(x[:, 0], x[:, 1], x[:, 2]) + _area(x[:, 1], x[:, 0], x[:, 3])
    return jac, np.sum((x[:, 1] - x[:, 0]) ** 2, axis=1) / area


def _edges(faces):
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    return np.unique(np.sort(e, axis=1), axis=0)


def cotan_laplacian(points, faces):
    """The (N, N) cotangent Laplacian (w_ij = (cot a + cot b) / 2): zero on a linear field over a flat
    patch whatever its triangulation (the uniform one is not, where a grid's diagonals change direction)."""
    from scipy.sparse import csr_matrix, diags
    faces = np.asarray(faces)
    p = points[faces]
    rows, cols, vals = [], [], []
    for k in range(3):
        i, j, o = (k + 1) % 3, (k + 2) % 3, k  # edge (i, j) opposite corner o
        u, v = p[:, i] - p[:, o], p[:, j] - p[:, o]
        cot = np.einsum("ij,ij->i", u, v) / np.maximum(np.linalg.norm(np.cross(u, v), axis=1), 1e-300)
        rows += [faces[:, i], faces[:, j]]
        cols += [faces[:, j], faces[:, i]]
        vals += [0.5 * cot, 0.5 * cot]
    w = csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(len(points),) * 2)
    return (diags(np.asarray(w.sum(axis=1)).ravel()) - w).tocsr()


def _energy(points, faces):
    """The (3N, 3N) quadratic form of bending + STRETCH x strain + SMOOTH x cotangent Laplacian."""
    from scipy.sparse import csr_matrix, diags, identity, kron
    n = len(points)
    jac, weight = bend_jacobian(points, faces)
    edges = _edges(faces)
    vec = points[edges[:, 1]] - points[edges[:, 0]]
    grad = vec / np.sum(vec ** 2, axis=1, keepdims=True)  # strain = grad . (D_b - D_a)
    strain = csr_matrix((np.column_stack([grad, -grad]).ravel(),
                         (np.repeat(np.arange(len(edges)), 6),
                          np.column_stack([3 * edges[:, 1, None] + np.arange(3),
                                           3 * edges[:, 0, None] + np.arange(3)]).ravel())),
                        shape=(len(edges), 3 * n))
    laplacian = kron(cotan_laplacian(points, faces), identity(3)).tocsr()
    return (jac.T @ diags(weight) @ jac + STRETCH * (strain.T @ strain)
            + SMOOTH * (laplacian.T @ laplacian)).tocsr()


def least_bend(points, faces, free, fields, plane=None):
    """The least-bend displacement of the `free` vertices (bool (N,)) for each field (N, 3) of
    `fields`, whose other rows are the fixed vertices' displacements; with `plane` (3, 2) the free
    vertices move in that plane only. Returns one (free count, 3) array per field."""
    from scipy.sparse import csr_matrix, identity, kron
    from scipy.sparse.linalg import splu
    points = np.asarray(points, dtype=np.float64)
    free = np.asarray(free, dtype=bool)
    energy = _energy(points, np.asarray(faces))
    fr = (3 * np.flatnonzero(free)[:, None] + np.arange(3)).ravel()
    fx = (3 * np.flatnonzero(~free)[:, None] + np.arange(3)).ravel()
    basis = kron(identity(int(free.sum())), csr_matrix(np.eye(3) if plane is None else plane)).tocsr()
    solve = splu((basis.T @ energy[fr][:, fr] @ basis).tocsc()).solve
    couple = energy[fr][:, fx]
    return [(basis @ solve(-(basis.T @ (couple @ np.asarray(f, dtype=np.float64).ravel()[fx])))).reshape(-1, 3)
            for f in fields]
