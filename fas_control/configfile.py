"""Reading our TOML config files: a syntax error names the file and the line, and `KeyLines` says on
which line any table or key was written (tomllib keeps no positions), so every checker can report
`file:line: field: message` from one line finder."""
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


class KeyLines(dict):
    """(table path..., key) -> 1-based line of a TOML text. `[a.b]` is ("a", "b"); the i-th `[[name]]`
    is ("name", i); a key inside is the table's path plus the key; a top-level key is (key,)."""

    def __init__(self, text: str):
        super().__init__(_key_lines(text))

    def line(self, *path) -> int | None:
        """The line of `path`, else of its nearest enclosing table that has one, else None."""
        while path:
            if path in self:
                return self[path]
            path = path[:-1]
        return None


def key_lines(text: str) -> KeyLines:
    """The KeyLines of a TOML text."""
    return KeyLines(text)


def _key_lines(text: str) -> dict[tuple, int]:
    lines: dict[tuple, int] = {}
    section: tuple = ()
    counts: dict[str, int] = {}
    depth = 0
    for number, line in enumerate(text.splitlines(), 1):
        stripped = _strip_strings_and_comment(line).strip()
        if depth > 0:  # inside a multi-line array or inline table
            depth += stripped.count("[") + stripped.count("{") - stripped.count("]") - stripped.count("}")
            continue
        if not stripped:
            continue
        if stripped.startswith("["):
            header = _HEADER.match(line)
            names = tuple(part.strip('"').strip("'") for part in _HEADER_PART.findall(header.group(1) if header else ""))
            if stripped.startswith("[["):
                name = ".".join(names)
                index = counts.get(name, 0)
                counts[name] = index + 1
                section = (name, index)
            else:
                section = names
            lines.setdefault(section, number)
            continue
        match = re.match(r'\s*("[^"]*"|\'[^\']*\'|[A-Za-z0-9_\-]+)(?:\s*\.\s*("[^"]*"|[A-Za-z0-9_\-]+))*\s*=', line)
        if match:
            key = match.group(1).strip('"').strip("'")
            lines.setdefault(section + (key,), number)
            _, _, value = stripped.partition("=")
            depth = value.count("[") + value.count("{") - value.count("]") - value.count("}")
    return lines


_HEADER = re.compile(r'\s*\[\[?((?:"(?:\\.|[^"\\])*"|\'[^\']*\'|[^\]"\'])*)\]')  # [a."b c"] -> a."b c"
_HEADER_PART = re.compile(r'"(?:\\.|[^"\\])*"|\'[^\']*\'|[A-Za-z0-9_\-]+')  # one part of a [table.header]


def _strip_strings_and_comment(line: str) -> str:
    line = re.sub(r'"(?:\\.|[^"\\])*"|\'[^\']*\'', '""', line)
    return line.split("#", 1)[0]
