"""Expression Editor operations on a library file: record, set (modify), delete; each validates, then saves atomically.

They take plain values (no user interface), so the command line and the live loop's
"store current faders as AU n" button call the same functions.
"""
from __future__ import annotations

from pathlib import Path
from typing import Iterable, Mapping

from ..errors import FasError
from .library import (AUEntry, AULibrary, check_au_number, default_au_name, library_with, load_library,
                      save_library, validate_entry)


def _load_or_new(library_path, rig: str | None, muscle_names) -> AULibrary:
    path = Path(library_path)
    if path.exists():
        return load_library(path, muscle_names)
    if rig is None:
        raise FasError(f"{path}: AU library not found (give rig= to start a new one)")
    return AULibrary(rig=rig, aus={}, path=path)


def _checked(entry: AUEntry, path, muscle_names) -> AUEntry:
    problems = validate_entry(entry, muscle_names)
    if problems:
        fld, message = problems[0]
        raise FasError(f"{path}: AU {entry.number}: {fld}: {message}; nothing written")
    return AUEntry(entry.number, entry.name.strip(),
                   {m: float(v) for m, v in sorted(entry.muscles.items()) if v != 0}, float(entry.jaw),
                   entry.unilateral)


def record_au(library_path, number: int, activations: Mapping[str, float], jaw: float = 0.0,
              name: str | None = None, muscle_names: Iterable[str] | None = None,
              rig: str | None = None) -> AUEntry:
    """Store the current muscle and jaw state as AU `number` (replacing it); returns the stored entry."""
    muscle_names = list(muscle_names) if muscle_names is not None else None
    number = check_au_number(number, str(library_path))
    library = _load_or_new(library_path, rig, muscle_names)
    old = library.aus.get(number)
    name = name if name is not None else (old.name if old else default_au_name(number))
    entry = _checked(AUEntry(number, name, dict(activations), jaw, old.unilateral if old else None),
                     library_path, muscle_names)
    save_library(library_with(library, {number: entry}), library_path, muscle_names)
    return entry


def set_au(library_path, number: int, muscles: Mapping[str, float] | None = None, jaw: float | None = None,
           name: str | None = None, muscle_names: Iterable[str] | None = None,
           rig: str | None = None, unilateral: str | None = None) -> AUEntry:
    """Modify AU `number`: change the given muscles (0 removes one), jaw, name, unilateral ("both" clears it).

    Creates the AU if absent."""
    muscle_names = list(muscle_names) if muscle_names is not None else None
    number = check_au_number(number, str(library_path))
    library = _load_or_new(library_path, rig, muscle_names)
    old = library.aus.get(number) or AUEntry(number, default_au_name(number), {}, 0.0)
    merged = {**old.muscles, **dict(muscles or {})}
    side = old.unilateral if unilateral is None else (None if unilateral == "both" else unilateral)
    entry = _checked(AUEntry(number, name if name is not None else old.name, merged,
                             old.jaw if jaw is None else jaw, side), library_path, muscle_names)
    save_library(library_with(library, {number: entry}), library_path, muscle_names)
    return entry


def delete_au(library_path, number: int, muscle_names: Iterable[str] | None = None) -> AUEntry:
    """Remove AU `number`; returns what was removed."""
    number = check_au_number(number, str(library_path))
    library = load_library(library_path, muscle_names)
    if number not in library.aus:
        raise FasError(f"{library_path}: AU {number} is not in the library; nothing written")
    removed = library.aus[number]
    save_library(library_with(library, {number: None}), library_path, muscle_names)
    return removed
