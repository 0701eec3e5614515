"""Emotion presets (`configs/emotions.toml`): named AU combinations after the EMFACS prototypes."""
from __future__ import annotations

import warnings
from pathlib import Path

from ..configfile import key_lines, parse_toml, read_config_text
from ..errors import ConfigError, ConfigErrors, FasError
from .expression import parse_expression, split_key
from .library import AULibrary


class MissingAUWarning(UserWarning):
    """An emotion preset uses an AU the library (the face's muscles) cannot produce."""


class Emotions(dict):
    """name -> {AU key: intensity}; `.missing` lists, per emotion, the AU keys dropped for lack of a library AU."""

    def __init__(self, presets=(), missing=None, path=None):
        super().__init__(presets)
        self.missing: dict[str, list[str]] = dict(missing or {})
        self.path = path


def lacking_aus(presets, library: AULibrary) -> dict[str, list[str]]:
    """Per preset, the AU keys ("14", "R14") whose AU number `library` has no entry for (empty lists left out)."""
    out = {}
    for name, aus in presets.items():
        lacking = [k for k in aus if split_key(k)[1] not in library.aus]
        if lacking:
            out[name] = lacking
    return out


def agreement_errors(emotions_path, library: AULibrary) -> list[ConfigError]:
    """One ConfigError per preset of the emotions file that uses an AU `library` lacks (at the preset's line)."""
    path = Path(emotions_path)
    text = read_config_text(path)
    lines = key_lines(text)
    errors = []
    for name, lacking in lacking_aus(load_emotions(path), library).items():
        errors.append(ConfigError(path, lines.line("emotion", name), f"emotion.{name}",
                                  f"uses AU {', '.join(lacking)}, which AU library {library.path or library.rig} "
                                  f"(rig '{library.rig}') lacks; every shipped library must have every preset AU"))
    return errors


def load_emotions(path, library: AULibrary | None = None) -> Emotions:
    """Read emotion presets; with a library, drop (and warn about) AUs it lacks and keep the rest."""
    path = Path(path)
    try:
        text = read_config_text(path)
    except FileNotFoundError:
        raise ConfigError(path, None, None, "emotions file not found") from None
    data = parse_toml(text, path)
    lines = key_lines(text)
    table = data.get("emotion")
    if not isinstance(table, dict) or not table:
        raise ConfigError(path, lines.line("emotion"), "emotion", "expected a table [emotion] of name = \"6+12\"")
    presets, missing, errors = {}, {}, []
    for name, expression in table.items():
        if isinstance(expression, dict) and "aus" in expression:
            expression = expression["aus"]
        try:
            aus = parse_expression(expression)
        except FasError as exc:   # collected: every bad preset is reported at once
            errors.append(ConfigError(path, lines.line("emotion", name),
                                      f"emotion.{name}", str(exc)))
            continue
        if library is not None:
            lacking = lacking_aus({name: aus}, library).get(name)
            if lacking:
                message = (f"{path}:{lines.line('emotion', name)}: emotion '{name}' "
                           f"uses AU {', '.join(lacking)}, which library '{library.rig}' cannot produce; "
                           "using the rest")
                warnings.warn(message, MissingAUWarning, stacklevel=2)
                missing[name] = lacking
                aus = {k: v for k, v in aus.items() if k not in lacking}
        presets[name] = aus
    if len(errors) == 1:
        raise errors[0]
    if errors:
        raise ConfigErrors(errors)
    return Emotions(presets, missing, path)
