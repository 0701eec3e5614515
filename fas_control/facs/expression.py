"""FACS expression strings (`6+12`, `1+2+5B+26`, `R12A+R14A`) and intensity scales."""
from __future__ import annotations

import math
import re
from typing import Mapping

from ..errors import FasError
from .library import AU_MAX, AU_MIN

# FACS intensity letters -> 0..1. Same points as OpenFace's 1..5 divided by 5 (docs/facs.md).
FACS_LETTERS = {"A": 0.2, "B": 0.4, "C": 0.6, "D": 0.8, "E": 1.0}
FACS_LETTER_WORDS = {"A": "trace", "B": "slight", "C": "marked", "D": "severe", "E": "maximum"}
OPENFACE_MAX = 5.0

_TERM = re.compile(r"(?P<side>[LR]?)(?P<number>\d{1,2})(?P<letter>[A-Za-z]?)")


class ExpressionError(FasError):
    """A malformed FACS expression or intensity."""


def au_key(number: int, side: str = "") -> str:
    """The FaceState key of an AU: "12", "L12" or "R12"."""
    return f"{side}{int(number)}"


def split_key(key: str) -> tuple[str, int]:
    """("L"|"R"|"", number) of a key like "L12"; ExpressionError if malformed."""
    m = re.fullmatch(r"([LR]?)(\d{1,2})", str(key).strip())
    if not m or not AU_MIN <= int(m.group(2)) <= AU_MAX:
        raise ExpressionError(f"AU key {key!r}: expected 1..64 with an optional L/R prefix, e.g. 12, L12")
    return m.group(1), int(m.group(2))


def from_letter(letter: str) -> float:
    """A FACS intensity letter A..E as a number 0..1."""
    value = FACS_LETTERS.get(str(letter).strip().upper()) if len(str(letter).strip()) == 1 else None
    if value is None:
        raise ExpressionError(f"intensity {letter!r}: FACS letters are A..E ({', '.join(FACS_LETTER_WORDS.values())})")
    return value


def from_openface(value: float) -> float:
    """An OpenFace AU intensity 0..5 as 0..1."""
    if not _finite(value) or not 0.0 <= value <= OPENFACE_MAX:
        raise ExpressionError(f"OpenFace intensity {value!r} is outside 0..5")
    return float(value) / OPENFACE_MAX


def intensity(value, scale: str = "unit") -> float:
    """An AU intensity as 0..1: a number on `scale` ("unit" 0..1 or "openface" 0..5) or a letter A..E."""
    if isinstance(value, str):
        text = value.strip()
        if len(text) == 1 and text.isalpha():
            return from_letter(text)
        try:
            value = float(text)
        except ValueError:
            raise ExpressionError(f"intensity {value!r}: expected a number or a FACS letter A..E") from None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ExpressionError(f"intensity {value!r}: expected a number or a FACS letter A..E")
    if scale == "openface":
        return from_openface(value)
    if scale != "unit":
        raise ExpressionError(f"intensity scale {scale!r}: expected 'unit' or 'openface'")
    if not _finite(value) or not 0.0 <= value <= 1.0:
        raise ExpressionError(f"intensity {value!r} is outside 0..1")
    return float(value)


def _finite(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _parse_string(text: str, scale: str = "unit") -> dict[str, float]:
    stripped = text.strip()
    if stripped.startswith("{"):
        return _parse_inline_mapping(stripped, scale)
    if not stripped:
        raise ExpressionError("expression is empty (write e.g. 6+12)")
    result: dict[str, float] = {}
    offset = 0
    for raw in text.split("+"):
        term = raw.strip()
        at = offset + (len(raw) - len(raw.lstrip()))
        offset += len(raw) + 1
        if not term:
            raise ExpressionError(f"expression {text!r}: empty term at character {at} (write e.g. 6+12)")
        m = _TERM.fullmatch(term)
        if not m:
            raise ExpressionError(f"expression {text!r}: {term!r} at character {at} is not an AU "
                                  "(write [L|R]NUMBER[A-E], e.g. 12, R12A)")
        number = int(m.group("number"))
        if not AU_MIN <= number <= AU_MAX:
            raise ExpressionError(f"expression {text!r}: AU {number} at character {at} is outside {AU_MIN}..{AU_MAX}")
        letter = m.group("letter")
        if letter and letter.upper() not in FACS_LETTERS or (letter and letter.islower()):
            raise ExpressionError(f"expression {text!r}: intensity {letter!r} at character {at + len(term) - 1} "
                                  "is not a FACS letter A..E")
        key = au_key(number, m.group("side"))
        if key in result:
            raise ExpressionError(f"expression {text!r}: AU {key} appears twice")
        result[key] = FACS_LETTERS[letter] if letter else 1.0
    return result


def _parse_inline_mapping(text: str, scale: str = "unit") -> dict[str, float]:
    import json
    import tomllib

    try:
        return parse_expression(json.loads(text), scale)
    except ValueError:
        pass
    try:
        data = tomllib.loads(f"x = {text}")["x"]
    except tomllib.TOMLDecodeError:
        # Python-style {12: 0.8, 26: 0.3}: quote the keys, then read as TOML.
        quoted = re.sub(r"([{,]\s*)([LR]?\d+|[A-Za-z_]\w*)\s*:", r'\1"\2" =', text)
        quoted = re.sub(r":\s*'([^']*)'", r'= "\1"', quoted)
        try:
            data = tomllib.loads(f"x = {quoted}")["x"]
        except tomllib.TOMLDecodeError:
            raise ExpressionError(f"expression {text!r}: not a mapping like {{12: 0.8, 26: 0.3}}") from None
    return parse_expression(data, scale)


def parse_expression(expression, scale: str = "unit") -> dict[str, float]:
    """FACS text (`1+2+5B+26`) or a mapping ({12: 0.8, "L12": "B"}) -> {"12"|"L12"|"R12": 0..1}."""
    if isinstance(expression, str):
        return _parse_string(expression, scale)
    if not isinstance(expression, Mapping):
        raise ExpressionError(f"expression {expression!r}: expected text like 6+12 or a mapping {{12: 0.8}}")
    result: dict[str, float] = {}
    for key, value in expression.items():
        if isinstance(key, bool):
            raise ExpressionError(f"AU key {key!r}: expected an AU number")
        side, number = split_key(str(key))
        k = au_key(number, side)
        if k in result:
            raise ExpressionError(f"AU {k} appears twice")
        try:
            result[k] = intensity(value, scale)
        except ExpressionError as exc:
            raise ExpressionError(f"AU {k}: {exc}") from None
    return result


def format_expression(aus: Mapping[str, float]) -> str:
    """FACS text (`1+2+5B`) when every intensity is 1 or a letter's value, else a mapping `{12: 0.35}`."""
    letter_of = {v: k for k, v in FACS_LETTERS.items()}
    items = sorted(aus.items(), key=lambda kv: (split_key(kv[0])[1], split_key(kv[0])[0]))
    if all(v == 1.0 or v in letter_of for _, v in items):
        return "+".join(k if v == 1.0 else f"{k}{letter_of[v]}" for k, v in items)
    return "{" + ", ".join(f"{k}: {v:g}" for k, v in items) + "}"
