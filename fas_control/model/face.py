"""The Face: a triangle mesh with named landmark vertices."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


@dataclass
class Face:
    """A face mesh: vertices (N, 3) float64, faces (M, 3) int64 wound outward, landmarks name -> vertex index.

    `parts` optionally maps a part name (e.g. "eye_left") to an int array of face indices for the
    renderer; `source_dir` is the folder the face was read from, if any.
    """

    name: str
    vertices: np.ndarray
    faces: np.ndarray
    landmarks: dict[str, int] = field(default_factory=dict)
    parts: dict[str, np.ndarray] = field(default_factory=dict)
    source_dir: Path | None = None

    def __post_init__(self):
        self.vertices = np.ascontiguousarray(self.vertices, dtype=np.float64)
        self.faces = np.ascontiguousarray(self.faces, dtype=np.int64)
        self.landmarks = {str(k): int(v) for k, v in self.landmarks.items()}

    @property
    def n_vertices(self) -> int:
        return len(self.vertices)

    def landmark_position(self, name: str) -> np.ndarray:
        """Rest position of a landmark vertex."""
        return self.vertices[self.landmarks[name]]

    def transformed(self, rotation: np.ndarray, translation: np.ndarray, scale: float = 1.0) -> "Face":
        """The same face moved by the similarity x -> scale * R x + t."""
        vertices = scale * self.vertices @ np.asarray(rotation).T + np.asarray(translation)
        return Face(self.name, vertices, self.faces.copy(), dict(self.landmarks),
                    dict(self.parts), self.source_dir)
