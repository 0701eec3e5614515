"""AU library files (`configs/au/<rig>.toml`): load with validation, write atomically with a backup."""
from __future__ import annotations

import math
import numbers
import os
import re
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Mapping

from ..configfile import key_lines, parse_toml, read_config_text
from ..errors import ConfigError, ConfigErrors, FasError

AU_MIN, AU_MAX = 1, 64
MUSCLE_MIN, MUSCLE_MAX = 0.0, 2.0
JAW_MIN, JAW_MAX = 0.0, 4.0

# FACS names of the AUs this project ships (issue 3); other numbers are named by the user.
FACS_NAMES = {
    1: "Inner Brow Raiser", 2: "Outer Brow Raiser", 4: "Brow Lowerer", 5: "Upper Lid Raiser", 6: "Cheek Raiser",
    7: "Lid Tightener", 9: "Nose Wrinkler", 10: "Upper Lip Raiser", 12: "Lip Corner Puller", 14: "Dimpler",
    15: "Lip Corner Depressor", 16: "Lower Lip Depressor", 17: "Chin Raiser", 20: "Lip Stretcher",
    23: "Lip Tightener", 24: "Lip Pressor", 25: "Lips Part",
    26: "Jaw Drop", 27: "Mouth Stretch", 43: "Eyes Closed", 45: "Blink", 46: "Wink",
}


@dataclass(frozen=True)
class AUEntry:
    """One AU at full intensity: muscle activations (0..2) and the jaw value (0..4).

    `unilateral` ("left"/"right") marks an AU that is one-sided by definition (46 wink): the
    unprefixed number then means that side only; `L`/`R` still pick a side."""

    number: int
    name: str
    muscles: dict[str, float] = field(default_factory=dict)
    jaw: float = 0.0
    unilateral: str | None = None


@dataclass
class AULibrary:
    """The AUs of one rig, keyed by AU number; `path` is where it was loaded from (or None)."""

    rig: str
    aus: dict[int, AUEntry] = field(default_factory=dict)
    path: Path | None = None
    description: str = ""

    def muscles_used(self) -> list[str]:
        """Every muscle name any AU uses, sorted."""
        return sorted({m for e in self.aus.values() for m in e.muscles})


def default_au_name(number: int) -> str:
    """The FACS name of a shipped AU, else `AU n`."""
    return FACS_NAMES.get(number, f"AU {number}")


def _is_number(value) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool) and math.isfinite(value)


def check_au_number(number, where: str = "AU") -> int:
    """The AU number as an int in 1..64, else FasError."""
    try:
        n = int(str(number).strip())
    except ValueError:
        raise FasError(f"{where}: AU number {number!r} is not a whole number") from None
    if not AU_MIN <= n <= AU_MAX:
        raise FasError(f"{where}: AU number {n} is outside {AU_MIN}..{AU_MAX}")
    return n


def validate_entry(entry: AUEntry, muscle_names: Iterable[str] | None = None) -> list[tuple[str, str]]:
    """Problems with one AU as (field, message) pairs; empty when it is valid."""
    problems: list[tuple[str, str]] = []
    if not (isinstance(entry.number, int) and AU_MIN <= entry.number <= AU_MAX):
        problems.append(("number", f"must be a whole number {AU_MIN}..{AU_MAX}, got {entry.number!r}"))
    if not isinstance(entry.name, str) or not entry.name.strip():
        problems.append(("name", "must be a non-empty string"))
    known = set(muscle_names) if muscle_names is not None else None
    for muscle, value in entry.muscles.items():
        if known is not None and muscle not in known:
            problems.append((f"muscles.{muscle}", f"unknown muscle (rig has: {', '.join(sorted(known))})"))
        elif not _is_number(value) or not MUSCLE_MIN <= value <= MUSCLE_MAX:
            problems.append((f"muscles.{muscle}", f"must be a number {MUSCLE_MIN}..{MUSCLE_MAX}, got {value!r}"))
    if not _is_number(entry.jaw) or not JAW_MIN <= entry.jaw <= JAW_MAX:
        problems.append(("jaw", f"must be a number {JAW_MIN}..{JAW_MAX}, got {entry.jaw!r}"))
    if entry.unilateral not in (None, "left", "right"):
        problems.append(("unilateral", f"must be \"left\" or \"right\", got {entry.unilateral!r}"))
    return problems


def load_library(path, muscle_names: Iterable[str] | None = None) -> AULibrary:
    """Read and validate an AU library file; ConfigError (file:line: field: message), ConfigErrors for several."""
    path = Path(path)
    try:
        text = read_config_text(path)
    except FileNotFoundError:
        raise ConfigError(path, None, None, "AU library file not found") from None
    return parse_library(text, path, muscle_names)


def parse_library(text: str, path, muscle_names: Iterable[str] | None = None) -> AULibrary:
    """Parse library TOML text (`path` is only for messages)."""
    path = Path(path)
    data = parse_toml(text, path)
    lines = key_lines(text)
    rig = data.get("rig")
    if not isinstance(rig, str) or not rig:
        raise ConfigError(path, lines.line("rig"), "rig", "must name the rig (a non-empty string)")
    table = data.get("au", {})
    if not isinstance(table, dict):
        raise ConfigError(path, lines.line("au"), "au", "must be a table of AU numbers")
    muscle_names = list(muscle_names) if muscle_names is not None else None
    aus: dict[int, AUEntry] = {}
    errors: list[ConfigError] = []   # every problem in the file, reported at once
    for key, body in table.items():
        where = f"au.{key}"
        if not re.fullmatch(r"\d+", key) or not AU_MIN <= int(key) <= AU_MAX:
            errors.append(ConfigError(path, lines.line("au", key), where, f"AU number must be {AU_MIN}..{AU_MAX}"))
            continue
        if not isinstance(body, dict):
            errors.append(ConfigError(path, lines.line("au", key), where, "must be a table"))
            continue
        unknown = set(body) - {"name", "muscles", "jaw", "unilateral"}
        if unknown:
            k = sorted(unknown)[0]
            errors.append(ConfigError(path, lines.line("au", key, k), f"{where}.{k}",
                                      "unknown field (known: name, muscles, jaw, unilateral)"))
            continue
        muscles = body.get("muscles", {})
        if not isinstance(muscles, dict):
            errors.append(ConfigError(path, lines.line("au", key, "muscles"), f"{where}.muscles", "must be a table muscle = value"))
            continue
        entry = AUEntry(int(key), body.get("name", default_au_name(int(key))),
                        {str(m): v for m, v in muscles.items()}, body.get("jaw", 0.0), body.get("unilateral"))
        problems = validate_entry(entry, muscle_names)
        for fld, message in problems:
            errors.append(ConfigError(path, lines.line("au", key, *fld.split(".", 1)), f"{where}.{fld}", message))
        if problems:
            continue
        aus[entry.number] = AUEntry(entry.number, entry.name,
                                    {m: float(v) for m, v in entry.muscles.items()}, float(entry.jaw),
                                    entry.unilateral)
    if len(errors) == 1:
        raise errors[0]
    if errors:
        raise ConfigErrors(sorted(errors, key=lambda e: e.line or 0))
    return AULibrary(rig=rig, aus=dict(sorted(aus.items())), path=path,
                     description=str(data.get("description", "")))


def _toml_string(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'


def _toml_key(k: str) -> str:
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else _toml_string(k)


def dumps_library(library: AULibrary, previous_text: str | None = None) -> str:
    """The library as TOML text, zero activations left out; with `previous_text`, its comments and layout are kept."""
    if previous_text is not None:
        try:
            return _update_text(library, previous_text)
        except Exception:  # an unreadable old file is replaced by fresh text
            pass
    out = ["# AU library: each AU at full intensity; muscles 0.0..2.0, jaw 0.0..4.0 (docs/facs.md).",
           f"rig = {_toml_string(library.rig)}"]
    if library.description:
        out.append(f"description = {_toml_string(library.description)}")
    for number, entry in sorted(library.aus.items()):
        muscles = ", ".join(f"{_toml_key(m)} = {float(v)!r}" for m, v in entry.muscles.items() if v != 0)
        out += ["", f"[au.{number}]", f"name = {_toml_string(entry.name)}",
                f"muscles = {{ {muscles} }}" if muscles else "muscles = {}",
                f"jaw = {float(entry.jaw)!r}"]
        if entry.unilateral:
            out.append(f"unilateral = {_toml_string(entry.unilateral)}")
    return "\n".join(out) + "\n"


def _update_text(library: AULibrary, previous_text: str) -> str:
    """Edit the previous file in place with tomlkit: unchanged AUs keep their text and comments."""
    import tomlkit

    doc = tomlkit.parse(previous_text)
    old = parse_library(previous_text, library.path or "library").aus
    if doc.get("rig") != library.rig:
        doc["rig"] = library.rig
    if "au" not in doc:
        doc["au"] = tomlkit.table(is_super_table=True)
    table = doc["au"]
    for key in [k for k in table.keys() if int(k) not in library.aus]:
        del table[key]
    for number, entry in library.aus.items():
        if old.get(number) == entry:
            continue
        body = table[str(number)] if str(number) in table else tomlkit.table()
        body["name"] = entry.name
        muscles = tomlkit.inline_table()
        muscles.update({m: float(v) for m, v in entry.muscles.items() if v != 0})
        body["muscles"] = muscles
        body["jaw"] = float(entry.jaw)
        if entry.unilateral:
            body["unilateral"] = entry.unilateral
        elif "unilateral" in body:
            del body["unilateral"]
        if str(number) not in table:
            table[str(number)] = body
    return tomlkit.dumps(doc)


def _write_file(fh, text: str) -> None:
    """Write and flush to disk (split out so tests can interrupt a save midway)."""
    fh.write(text.encode("utf-8"))
    fh.flush()
    os.fsync(fh.fileno())


def save_library(library: AULibrary, path=None, muscle_names: Iterable[str] | None = None) -> Path:
    """Validate, then write atomically: temp file in the same folder, fsync, old file kept as PATH.bak, rename."""
    path = Path(path if path is not None else library.path)
    for entry in library.aus.values():
        problems = validate_entry(entry, muscle_names)
        if problems:
            fld, message = problems[0]
            raise FasError(f"{path}: AU {entry.number}: {fld}: {message}; nothing written")
    previous = path.read_text(encoding="utf-8") if path.exists() else None
    text = dumps_library(library, previous)
    if parse_library(text, path, muscle_names).aus != library.aus:
        text = dumps_library(library)  # the in-place edit did not round-trip: write fresh text
    folder = path.parent if str(path.parent) else Path(".")
    folder.mkdir(parents=True, exist_ok=True)
    remove_stale_temporaries(folder, path.name)
    fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=folder)
    try:
        with os.fdopen(fd, "wb") as fh:
            _write_file(fh, text)
        if path.exists():
            bak_fd, bak_tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".baktmp", dir=folder)
            os.close(bak_fd)
            try:
                shutil.copy2(path, bak_tmp)
                os.replace(bak_tmp, path.with_name(path.name + ".bak"))
            except BaseException:
                Path(bak_tmp).unlink(missing_ok=True)
                raise
        os.replace(tmp_name, path)
    except BaseException:
        Path(tmp_name).unlink(missing_ok=True)
        raise
    try:
        dir_fd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(dir_fd)
        finally:
            os.close(dir_fd)
    except OSError:
        pass
    library.path = path
    return path


def library_with(library: AULibrary, entries: Mapping[int, AUEntry | None]) -> AULibrary:
    """A copy of the library with AUs replaced (entry) or removed (None)."""
    aus = dict(library.aus)
    for number, entry in entries.items():
        if entry is None:
            aus.pop(number, None)
        else:
            aus[number] = entry
    return AULibrary(library.rig, dict(sorted(aus.items())), library.path, library.description)


def remove_stale_temporaries(folder: Path, name: str, older_than_s: float = 60.0) -> None:
    """Remove the `.NAME.*.tmp` / `.baktmp` files a killed save left behind (a save in progress is
    younger than older_than_s and is kept)."""
    import time

    now = time.time()
    for pattern in (f".{name}.*.tmp", f".{name}.*.baktmp"):
        for stale in folder.glob(pattern):
            try:
                if now - stale.stat().st_mtime > older_than_s:
                    stale.unlink()
            except OSError:
                pass
