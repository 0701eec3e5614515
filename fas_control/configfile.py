"""Reading our TOML config files: a syntax error names the file and the line."""
from __future__ import annotations

import math
import re
import tomllib
from pathlib import Path

from .errors import ConfigError

_NON_FINITE = re.compile(r"(?<![\w.\"'])[+-]?(?:nan|inf)(?![\w\"'])")
_STRINGS = re.compile(r"\"(?:[^\"\\]|\\.)*\"|'[^']*'")


def read_config_text(path) -> str:
    """A config file's text; bytes that are not UTF-8 give ConfigError naming the file, line and byte."""
    path = Path(path)
    data = path.read_bytes()
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        raise ConfigError(path, line, None, f"not UTF-8 text (byte {exc.start}: 0x{data[exc.start]:02x})") from None


def parse_toml(text: str, path) -> dict:
    """TOML text -> dict; a syntax error becomes ConfigError(path, line, None, "not valid TOML: ...").
    A nan or inf anywhere is refused (no config value may be a non-finite number), and so is
    nesting too deep to read."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        found = re.search(r"line (\d+)", str(exc))
        raise ConfigError(path, int(found.group(1)) if found else None, None, f"not valid TOML: {exc}") from None
    except RecursionError:
        raise ConfigError(path, None, None, "not valid TOML: nested too deeply to read") from None
    where = _non_finite_key(data)
    if where is not None:
        raise ConfigError(path, _non_finite_line(text), where, "must be a finite number (nan and inf are not allowed)")
    return data


def _non_finite_key(value, prefix: str = "") -> str | None:
    """The dotted key of the first nan/inf in a parsed document, else None (iterative: any depth)."""
    stack = [(prefix, value)]
    while stack:
        key, item = stack.pop()
        if isinstance(item, float) and not math.isfinite(item):
            return key or "value"
        if isinstance(item, dict):
            stack.extend((f"{key}.{k}" if key else str(k), v) for k, v in reversed(list(item.items())))
        elif isinstance(item, list):
            stack.extend((f"{key}[{i}]", v) for i, v in reversed(list(enumerate(item))))
    return None


def _non_finite_line(text: str) -> int | None:
    for number, line in enumerate(text.splitlines(), 1):
        code = _STRINGS.sub('""', line).split("#", 1)[0]
        if _NON_FINITE.search(code):
            return number
    return None
