"""Reader for the Waters geoface data: faceline.dat, index.dat, muscle.dat (docs/model.md)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ...errors import FasError
from ..face import Face
from ..rig_types import Muscle, PointRef

TRIANGLE_MARKER = 1000


def _tokens(path: Path) -> list[str]:
    try:
        return path.read_text(encoding="ascii", errors="replace").split()
    except FileNotFoundError:
        raise FasError(f"geoface file not found: {path}") from None
    except OSError as exc:
        raise FasError(f"cannot read {path}: {exc.strerror}") from None


def _count_and_numbers(path: Path, per_item: int, kind):
    tokens = _tokens(path)
    try:
        count = int(tokens[0])
        values = np.array([kind(t) for t in tokens[1:1 + per_item * count]])
    except (IndexError, ValueError) as exc:
        raise FasError(f"{path}: not a geoface file ({exc})") from None
    if len(values) != per_item * count:
        raise FasError(f"{path}: header says {count} entries but the file holds {len(values) // per_item}")
    return values.reshape(count, per_item)


def read_half_face(folder) -> tuple[np.ndarray, np.ndarray]:
    """The half face as stored: vertices (n, 3) and geoface triangles (m, 3), zero-based, clockwise."""
    folder = Path(folder)
    vertices = _count_and_numbers(folder / "faceline.dat", 3, float)
    polygons = _count_and_numbers(folder / "index.dat", 4, int)
    marker = polygons[:, 0] == TRIANGLE_MARKER
    idx = polygons - 1
    tris = []
    for is_tri, (p1, p2, p3, p4) in zip(marker, idx):
        tris.extend([(p2, p3, p4)] if is_tri else [(p1, p2, p3), (p1, p3, p4)])
    tris = np.array(tris, dtype=np.int64)
    if tris.min() < 0 or tris.max() >= len(vertices):
        raise FasError(f"{folder / 'index.dat'}: vertex index out of range 1-{len(vertices)}")
    return vertices, tris


def geoface_triangles(folder) -> np.ndarray:
    """Triangles (T, 3, 3) exactly as geoface builds them: each half polygon then its mirror (x -> -x, corners 0/1 swapped)."""
    vertices, tris = read_half_face(folder)
    half = vertices[tris]
    mirror = half[:, [1, 0, 2]] * np.array([-1.0, 1.0, 1.0])
    return np.stack([half, mirror], axis=1).reshape(-1, 3, 3)


def load_waters_face(folder, landmarks: dict[str, int] | None = None) -> Face:
    """The whole Waters face: half plus mirror, midline vertices merged, outward winding.

    Vertex i < n is faceline.dat's vertex i; the mirror copies of the off-midline vertices follow.
    """
    folder = Path(folder)
    vertices, tris = read_half_face(folder)
    off_mid = np.flatnonzero(vertices[:, 0] != 0.0)
    mirror_index = np.arange(len(vertices))
    mirror_index[off_mid] = len(vertices) + np.arange(len(off_mid))
    mirrored = vertices[off_mid] * np.array([-1.0, 1.0, 1.0])
    all_vertices = np.vstack([vertices, mirrored])
    mirror_tris = mirror_index[tris][:, [1, 0, 2]]
    faces = np.stack([tris, mirror_tris], axis=1).reshape(-1, 3)
    faces = faces[:, [0, 2, 1]]  # geoface winds clockwise seen from the front: flip to outward
    return Face("waters", all_vertices, faces, landmarks or {}, source_dir=folder)


def read_muscles(path) -> list[Muscle]:
    """The linear muscles of a muscle.dat: name, head xyz, tail xyz, fs, fe, zone, clamp (unused)."""
    path = Path(path)
    tokens = _tokens(path)
    try:
        count = int(tokens[0])
    except (IndexError, ValueError):
        raise FasError(f"{path}: not a geoface muscle file (no muscle count)") from None
    muscles, pos = [], 1
    for k in range(count):
        block = tokens[pos:pos + 11]
        pos += 11
        try:
            name, numbers = block[0], [float(t) for t in block[1:11]]
        except (IndexError, ValueError):
            raise FasError(f"{path}: muscle #{k + 1}: expected a name and 10 numbers") from None
        if len(numbers) != 10:
            raise FasError(f"{path}: muscle #{k + 1} ('{name}'): expected 10 numbers")
        head, tail = np.array(numbers[0:3]), np.array(numbers[3:6])
        fs, fe, zone = numbers[6:9]
        if not (0 < zone < 90 and fe > fs >= 0):
            raise FasError(f"{path}: muscle '{name}': need 0 <= fs < fe and 0 < zone < 90")
        side = "right" if name.startswith(("L_", "Left_")) else "left" if name.startswith(("R_", "Right_")) else "centre"
        params = dict(head=PointRef(None, head), tail=PointRef(None, tail), fall_start=fs, fall_end=fe, zone=zone)
        muscles.append(Muscle(name, "linear", side, params, line=0))
    return muscles
