"""Output paths given on the command line (--out, --render, --record, --video): only the last
missing folder level is created, and that is said; a deeper missing folder is an error (issue 15.7)."""
from __future__ import annotations

import logging
from pathlib import Path

from .errors import FasError

log = logging.getLogger("fas_control.outfiles")


def make_folder(folder) -> Path:
    """Create `folder` if missing, only when its own parent exists; says so. FasError otherwise."""
    folder = Path(folder)
    if folder.is_dir() or str(folder) in ("", "."):
        return folder
    if folder.exists():
        raise FasError(f"{folder}: exists and is not a folder")
    if not folder.parent.is_dir():
        raise FasError(f"{folder}: cannot create it: {folder.parent} does not exist "
                       f"(only the last folder of an output path is created)")
    try:
        folder.mkdir()
    except FileExistsError:
        return folder
    except OSError as exc:
        raise FasError(f"{folder}: cannot create the folder: {exc.strerror or exc}") from None
    log.warning("created folder %s", folder)
    return folder


def make_parent(path) -> Path:
    """make_folder for the folder a file goes into; returns the path."""
    path = Path(path)
    make_folder(path.parent)
    return path
