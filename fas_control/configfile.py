"""Reading our TOML config files: a syntax error names the file and the line."""
from __future__ import annotations

import re
import tomllib

from .errors import ConfigError


def parse_toml(text: str, path) -> dict:
    """TOML text -> dict; a syntax error becomes ConfigError(path, line, None, "not valid TOML: ...")."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        found = re.search(r"line (\d+)", str(exc))
        raise ConfigError(path, int(found.group(1)) if found else None, None, f"not valid TOML: {exc}") from None
