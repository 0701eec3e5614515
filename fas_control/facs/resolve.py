"""FaceState -> muscle activations + jaw: AU, emotion and direct contributions add, then each is limited.

Rule (docs/facs.md): every input is first limited to its own range (AU and emotion 0..1,
muscle 0..2, jaw 0..4). AU intensities u = state.aus + sum(emotion amount x preset intensity).
activations = u @ AU matrix + direct muscles, jaw = u @ AU jaw + direct jaw; then each muscle is
limited to [0, 2] and the jaw to [0, 4]. An `L`/`R` AU uses only the muscles on that side.
"""
from __future__ import annotations

import warnings
from typing import Iterable, Mapping

import numpy as np

from ..errors import FasError
from ..state import FaceState
from .expression import au_key
from .library import JAW_MAX, JAW_MIN, MUSCLE_MAX, MUSCLE_MIN, AULibrary

SIDES = ("left", "right", "centre")


def au_matrices(library: AULibrary, muscle_names: list[str], sides: Mapping[str, str] | None):
    """(keys, A (K, M), jaw (K,)): one row per AU key ("12", and "L12"/"R12" when sides are known)."""
    column = {m: i for i, m in enumerate(muscle_names)}
    unknown = sorted({m for e in library.aus.values() for m in e.muscles} - set(column))
    if unknown:
        raise FasError(f"AU library {library.path or library.rig}: muscles {', '.join(unknown)} "
                       f"are not in the face's rig ({len(muscle_names)} muscles)")
    if sides is not None:
        bad = {m: s for m, s in sides.items() if m in column and s not in SIDES}
        if bad:
            raise FasError(f"muscle sides must be left/right/centre, got {bad}")
    side_of = np.array([(sides or {}).get(m, "centre") for m in muscle_names])
    keys, rows, jaws = [], [], []
    for number, entry in library.aus.items():
        full = np.zeros(len(muscle_names))
        for m, v in entry.muscles.items():
            full[column[m]] = v
        keys.append(au_key(number))
        rows.append(full if entry.unilateral is None
                    else np.where(side_of == entry.unilateral, full, 0.0))
        jaws.append(entry.jaw if entry.unilateral is None else 0.0)
        if sides is not None:
            for prefix, side in (("L", "left"), ("R", "right")):
                keys.append(au_key(number, prefix))
                rows.append(np.where(side_of == side, full, 0.0))
                jaws.append(0.0)  # the jaw is a centre structure: a one-sided AU never moves it
    matrix = np.array(rows, dtype=float).reshape(len(keys), len(muscle_names))
    return keys, matrix, np.array(jaws, dtype=float)


class Resolver:
    """Precomputed AU and emotion matrices; `resolve(state)` is a few small matrix-vector products."""

    def __init__(self, library: AULibrary, muscle_names: Iterable[str], sides: Mapping[str, str] | None = None,
                 emotions: Mapping[str, Mapping[str, float]] | None = None):
        self.library = library
        self.muscle_names = list(muscle_names)
        self.sides = dict(sides) if sides is not None else None
        self.keys, self.au_matrix, self.au_jaw = au_matrices(library, self.muscle_names, self.sides)
        self.key_index = {k: i for i, k in enumerate(self.keys)}
        self.muscle_index = {m: i for i, m in enumerate(self.muscle_names)}
        self.emotion_names = list(emotions or {})
        self.emotion_index = {e: i for i, e in enumerate(self.emotion_names)}
        self.emotion_matrix = np.zeros((len(self.emotion_names), len(self.keys)))
        for i, name in enumerate(self.emotion_names):
            for key, value in emotions[name].items():
                if key in self.key_index:
                    self.emotion_matrix[i, self.key_index[key]] = value
        self._warned: set[tuple[str, str]] = set()

    def _warn_once(self, kind: str, name: str) -> None:
        if (kind, name) not in self._warned:
            self._warned.add((kind, name))
            warnings.warn(f"{kind} {name!r} is not in library '{self.library.rig}'; ignored", stacklevel=3)

    def _vector(self, values: Mapping[str, float], index: Mapping[str, int], size: int, top: float, kind: str):
        vec = np.zeros(size)
        for key, value in values.items():
            i = index.get(key)
            if i is None:
                self._warn_once(kind, key)
            else:
                vec[i] = value
        return np.clip(vec, 0.0, top, out=vec)

    def au_intensities(self, state: FaceState) -> np.ndarray:
        """The AU intensity vector (one entry per `keys`) after adding the emotions' AUs."""
        u = self._vector(state.aus, self.key_index, len(self.keys), 1.0, "AU")
        if state.emotions:
            amounts = self._vector(state.emotions, self.emotion_index, len(self.emotion_names), 1.0, "emotion")
            u = u + amounts @ self.emotion_matrix
        return u

    def resolve_array(self, state: FaceState) -> tuple[np.ndarray, float]:
        """(activations in `muscle_names` order, jaw), each limited to its range."""
        u = self.au_intensities(state)
        direct = self._vector(state.muscles, self.muscle_index, len(self.muscle_names), MUSCLE_MAX, "muscle")
        activations = np.clip(u @ self.au_matrix + direct, MUSCLE_MIN, MUSCLE_MAX)
        jaw = float(np.clip(u @ self.au_jaw + min(max(float(state.jaw), JAW_MIN), JAW_MAX), JAW_MIN, JAW_MAX))
        return activations, jaw

    def resolve(self, state: FaceState) -> tuple[dict[str, float], float]:
        """({muscle: activation 0..2} for every rig muscle, jaw 0..4)."""
        activations, jaw = self.resolve_array(state)
        return dict(zip(self.muscle_names, activations.tolist())), jaw


def resolve(state: FaceState, library: AULibrary, emotions: Mapping[str, Mapping[str, float]] | None = None,
            sides: Mapping[str, str] | None = None, muscle_names: Iterable[str] | None = None):
    """One-off resolution (builds a Resolver); without `sides`, L/R AU keys are rejected."""
    if muscle_names is None:
        names = set(library.muscles_used()) | set(state.muscles) | set(sides or {})
        muscle_names = sorted(names)
    if sides is None:
        one_sided = [k for k in state.aus
                     if k[:1] in "LR" or (k.isdigit() and getattr(library.aus.get(int(k)), "unilateral", None))]
        if one_sided:
            raise FasError(f"AU {', '.join(one_sided)}: one-sided AUs need the rig's muscle sides (pass sides=)")
    return Resolver(library, muscle_names, sides, emotions).resolve(state)
