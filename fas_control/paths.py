"""Where the shipped config files live."""
from __future__ import annotations

import os
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent


def configs_dir() -> Path:
    """The shipped `configs/` folder (override with FAS_CONTROL_CONFIGS)."""
    return Path(os.environ.get("FAS_CONTROL_CONFIGS", REPO_ROOT / "configs"))


def config_path(*parts: str) -> Path:
    return configs_dir().joinpath(*parts)
