"""Where config files live: the shipped ones (package data) and the user's own folder.

Shipped configs are read through importlib.resources: `fas_control/configs/` in an installed wheel, the
top-level `configs/` folder in a source checkout. The user's folder is `$FAS_CONTROL_CONFIGS`, else
`$XDG_CONFIG_HOME/fas-control` (`~/.config/fas-control`), with the same layout (`au/`, `rigs/`,
`mappings/`, `emotions.toml`). Reading looks there first; editing commands write there, never into the
install tree.
"""
from __future__ import annotations

import os
import shutil
from importlib import resources
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent
USER_CONFIGS_ENV = "FAS_CONTROL_CONFIGS"


def shipped_configs() -> Path:
    """The shipped configs folder: package data when installed, else the checkout's `configs/`."""
    packaged = resources.files("fas_control").joinpath("configs")
    if isinstance(packaged, Path) and packaged.is_dir():
        return packaged
    return REPO_ROOT / "configs"


def user_configs() -> Path:
    """The user's configs folder (it need not exist yet)."""
    if os.environ.get(USER_CONFIGS_ENV):
        return Path(os.environ[USER_CONFIGS_ENV]).expanduser()
    base = os.environ.get("XDG_CONFIG_HOME") or Path.home() / ".config"
    return Path(base) / "fas-control"


def config_path(*parts: str) -> Path:
    """A config file by its relative path: the user's copy if there is one, else the shipped file."""
    user = user_configs().joinpath(*parts)
    return user if user.exists() else shipped_configs().joinpath(*parts)


def configs_dir() -> Path:
    """The shipped configs folder (kept for callers that list it)."""
    return shipped_configs()


def in_install_tree(path: Path) -> bool:
    """Whether `path` lies inside the installed package (a wheel's files, which commands never edit)."""
    package = Path(__file__).resolve().parent
    shipped = shipped_configs().resolve()
    resolved = Path(path).resolve()
    installed = shipped.is_relative_to(package)  # package data, not a checkout's configs/
    return installed and resolved.is_relative_to(shipped)


def writable_config(path: Path, chosen_by_default: bool = False) -> tuple[Path, str | None]:
    """Where an editing command writes `path`: the path itself, or the user's copy (made from the shipped
    file first) when `path` is a shipped file that lies in the install tree or that the command picked by
    default (not named by the user). Returns (path, a line saying so or None)."""
    path = Path(path)
    shipped = shipped_configs().resolve()
    resolved = path.resolve()
    if not resolved.is_relative_to(shipped) or not (chosen_by_default or in_install_tree(path)):
        return path, None
    target = user_configs() / resolved.relative_to(shipped)
    if not target.exists():
        target.parent.mkdir(parents=True, exist_ok=True)
        if resolved.exists():
            shutil.copy2(resolved, target)
    return target, f"writing your copy {target} (the shipped file stays as installed; {USER_CONFIGS_ENV} moves it)"


def unused_path(path) -> tuple[Path, str | None]:
    """`path` if neither it nor its `.gz` exists, else the first free `NAME-2.EXT`, `NAME-3.EXT`, ...,
    with a line saying so (a take is never overwritten)."""
    path = Path(path)

    def taken(p: Path) -> bool:
        return p.exists() or p.with_name(p.name + ".gz").exists()

    if not taken(path):
        return path, None
    name, dot, ext = path.name.partition(".")
    n = 2
    while taken(candidate := path.with_name(f"{name}-{n}{dot}{ext}")):
        n += 1
    return candidate, f"{path} exists; recording to {candidate} instead"
