"""The Face: a triangle mesh with named landmark vertices."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


@dataclass
class Face:
    """A face mesh: vertices (N, 3) float64, faces (M, 3) int64 wound outward, landmarks name -> vertex index.

    `parts` optionally maps a part name (e.g. "eye_left", "teeth_upper") to an int array of face
    indices for the renderer and the deformer; `eyeballs` optionally maps "left"/"right" to an
    eyeball (centre (3,), radius) the lids lie on; `source_dir` is the folder the face was read from;
    `part_weights` optionally gives a part a smooth per-vertex weight (0..1, N) that the renderer
    colours by instead of the part's triangles (a hairline that follows its curve, not the grid).
    """

    name: str
    vertices: np.ndarray
    faces: np.ndarray
    landmarks: dict[str, int] = field(default_factory=dict)
    parts: dict[str, np.ndarray] = field(default_factory=dict)
    source_dir: Path | None = None
    eyeballs: dict[str, tuple[np.ndarray, float]] = field(default_factory=dict)
    part_weights: dict[str, np.ndarray] = field(default_factory=dict)

    def __post_init__(self):
        self.vertices = np.ascontiguousarray(self.vertices, dtype=np.float64)
        self.faces = np.ascontiguousarray(self.faces, dtype=np.int64)
        self.landmarks = {str(k): int(v) for k, v in self.landmarks.items()}
        self.parts = {str(k): np.asarray(v, dtype=np.int64) for k, v in self.parts.items()}
        self.eyeballs = {str(k): (np.asarray(c, dtype=np.float64).reshape(3), float(r))
                         for k, (c, r) in self.eyeballs.items()}
        self.part_weights = {str(k): np.asarray(w, dtype=np.float64).reshape(len(self.vertices))
                             for k, w in self.part_weights.items()}

    @property
    def n_vertices(self) -> int:
        return len(self.vertices)

    def landmark_position(self, name: str) -> np.ndarray:
        """Rest position of a landmark vertex."""
        return self.vertices[self.landmarks[name]]

    def part_vertices(self, name: str) -> np.ndarray:
        """Sorted unique vertex indices of the triangles of part `name` (empty if the face lacks it)."""
        part = self.parts.get(name)
        if part is None or len(part) == 0:
            return np.zeros(0, dtype=np.int64)
        return np.unique(self.faces[part])

    def transformed(self, rotation: np.ndarray, translation: np.ndarray, scale: float = 1.0) -> "Face":
        """The same face moved by the similarity x -> scale * R x + t."""
        rotation, translation = np.asarray(rotation), np.asarray(translation)
        vertices = scale * self.vertices @ rotation.T + translation
        eyeballs = {k: (scale * rotation @ c + translation, scale * r) for k, (c, r) in self.eyeballs.items()}
        return Face(self.name, vertices, self.faces.copy(), dict(self.landmarks),
                    dict(self.parts), self.source_dir, eyeballs, dict(self.part_weights))
