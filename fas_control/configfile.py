"""Reading our TOML config files: a syntax error names the file and the line, and `KeyLines` says on
which line any table or key was written (tomllib keeps no positions), so every checker can report
`file:line: field: message` from one line finder."""
from __future__ import annotations

import math
import re
import tomllib
from pathlib import Path

from .errors import ConfigError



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
    found = _non_finite_key(data)
    if found is not None:
        where, keys = found
        raise ConfigError(path, KeyLines(text).line(*keys), where, "must be a finite number (nan and inf are not allowed)")
    return data


def _non_finite_key(value) -> tuple[str, tuple] | None:
    """(dotted key, path) of the first nan/inf in a parsed document, else None (iterative: any depth)."""
    stack = [("", (), value)]
    while stack:
        key, keys, item = stack.pop()
        if isinstance(item, float) and not math.isfinite(item):
            return key or "value", keys
        if isinstance(item, dict):
            stack.extend((f"{key}.{k}" if key else str(k), keys + (k,), v) for k, v in reversed(list(item.items())))
        elif isinstance(item, list):
            stack.extend((f"{key}[{i}]", keys + (i,), v) for i, v in reversed(list(enumerate(item))))
    return None


class KeyLines(dict):
    """path -> 1-based line of a TOML text, for every table, key and array element. A path is the
    keys (and array indices) that index the value in tomllib's dict: `[a.b]` is ("a", "b"); the i-th
    `[[name]]` is ("name", i) and `[name.sub]` under it is ("name", i, "sub"); a dotted key `x.y = 1`
    in `[t]` is ("t", "x", "y"); keys of inline tables and elements of arrays extend their value's
    path: `p = [{ q = 1 }]` gives ("p", 0) and ("p", 0, "q"). A table defined only through its parts
    has the line where it first appears."""

    def __init__(self, text: str):
        super().__init__()
        _Scanner(text, self).document()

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


_BARE_KEY = re.compile(r"[A-Za-z0-9_\-]+")
_BASIC = re.compile(r'"(?:[^"\\\n]|\\.)*"')
_LITERAL = re.compile(r"'[^'\n]*'")
_MULTILINE_BASIC = re.compile(r'"""(?:[^"\\]|\\.|"{1,2}(?!"))*"{3,5}', re.DOTALL)
_MULTILINE_LITERAL = re.compile(r"'''(?:[^']|'{1,2}(?!'))*'{3,5}", re.DOTALL)
_SCALAR = re.compile(r"[^,\]}#\n]*")  # numbers, booleans, dates (which may hold a space)


class _Scanner:
    """One pass over a TOML text noting the line where each path starts. It reads valid TOML (the text
    has been through tomllib first) and never raises: what it cannot read, it skips to the line's end."""

    def __init__(self, text: str, out: dict):
        self.text, self.pos, self.number, self.out = text, 0, 1, out
        self.arrays: dict[tuple, int] = {}  # path of an array of tables -> how many [[...]] so far

    def document(self):
        section: tuple = ()
        while self.pos < len(self.text):
            self.blank()
            try:
                if self.text.startswith("[", self.pos):
                    section = self.header()
                elif self.pos < len(self.text) and self.text[self.pos] not in "\n#":
                    self.key_value(section)
            except (AttributeError, ValueError, IndexError, RecursionError, tomllib.TOMLDecodeError):
                pass  # text tomllib rejects: tomllib reports the error itself; the finder just skips the line
            self.end_of_line()

    def header(self) -> tuple:
        line = self.number
        double = self.text.startswith("[[", self.pos)
        self.pos += 2 if double else 1
        self.blank()
        names = self.key()
        path: tuple = ()
        for name in names[:-1]:  # a name that is an array of tables means its latest element
            path += (name,)
            self.note(path, line)
            if path in self.arrays:
                path += (self.arrays[path] - 1,)
        path += (names[-1],)
        self.note(path, line)
        if double:
            index = self.arrays.get(path, 0)
            self.arrays[path] = index + 1
            path += (index,)
            self.note(path, line)
        self.pos = self.text.index("]", self.pos) + (2 if double else 1)
        return path

    def key_value(self, table: tuple):
        line, path = self.number, table
        for name in self.key():
            path += (name,)
            self.note(path, line)
        if not self.text.startswith("=", self.pos):
            raise ValueError("no = after a key")
        self.pos += 1
        self.blank()
        self.value(path)

    def value(self, path: tuple):
        text, pos = self.text, self.pos
        if text.startswith(("{", "["), pos):
            close = "}" if text[pos] == "{" else "]"
            self.pos += 1
            index = 0
            while True:
                self.blank(newlines=True)
                if self.text.startswith(close, self.pos):
                    self.pos += 1
                    return
                if close == "}":
                    self.key_value(path)
                else:
                    self.note(path + (index,), self.number)
                    self.value(path + (index,))
                    index += 1
                self.blank(newlines=True)
                if self.text.startswith(",", self.pos):
                    self.pos += 1
                elif not self.text.startswith(close, self.pos):
                    raise ValueError(f"no {close} after an item")
        elif text.startswith('"""', pos):
            self.advance(_MULTILINE_BASIC.match(text, pos).end())
        elif text.startswith("'''", pos):
            self.advance(_MULTILINE_LITERAL.match(text, pos).end())
        elif text.startswith('"', pos):
            self.pos = _BASIC.match(text, pos).end()
        elif text.startswith("'", pos):
            self.pos = _LITERAL.match(text, pos).end()
        else:
            self.pos = _SCALAR.match(text, pos).end()

    def key(self) -> list[str]:
        """A (dotted) key's parts, unquoted; leaves the position after it and the blanks that follow."""
        parts = []
        while True:
            text, pos = self.text, self.pos
            if text.startswith('"', pos):
                raw = _BASIC.match(text, pos).group()
                parts.append(tomllib.loads(f"k = {raw}")["k"])
            elif text.startswith("'", pos):
                raw = _LITERAL.match(text, pos).group()
                parts.append(raw[1:-1])
            else:
                raw = _BARE_KEY.match(text, pos).group()
                parts.append(raw)
            self.pos += len(raw)
            self.blank()
            if not self.text.startswith(".", self.pos):
                return parts
            self.pos += 1
            self.blank()

    def note(self, path: tuple, line: int):
        self.out.setdefault(path, line)

    def advance(self, end: int):
        self.number += self.text.count("\n", self.pos, end)
        self.pos = end

    def blank(self, newlines: bool = False):
        """Skip spaces and tabs; with `newlines`, line breaks and comments too."""
        text = self.text
        while self.pos < len(text):
            char = text[self.pos]
            if char in " \t\r":
                self.pos += 1
            elif newlines and char == "\n":
                self.pos += 1
                self.number += 1
            elif newlines and char == "#":
                end = text.find("\n", self.pos)
                self.pos = len(text) if end < 0 else end
            else:
                return

    def end_of_line(self):
        """Skip the rest of the line (a comment, or what could not be read) and its line break."""
        end = self.text.find("\n", self.pos)
        self.pos = len(self.text) if end < 0 else end + 1
        if end >= 0:
            self.number += 1
