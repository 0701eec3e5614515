"""Edit an AU library: list, show, set, record, delete AUs, or render a contact sheet of them."""
from __future__ import annotations

import argparse
import re
import sys

from ..errors import FasError
from . import numbers
from ..facs.faces import face_kind, library_path_for, load_deformer
from ..facs.library import AUEntry, check_au_number, load_library
from ..paths import writable_config
from ..facs.sheet import SHEET_ZOOM


def add_arguments(parser: argparse.ArgumentParser) -> None:
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--library", metavar="FILE", help="AU library file (default: configs/au/<face>.toml)")
    common.add_argument("--face", metavar="SPEC", help="face spec: default, waters:DIR, ... (picks the library "
                        "and the muscle names to check against)")
    from ..render.gl import add_gl_argument

    add_gl_argument(common)  # used by `au sheet`
    sub = parser.add_subparsers(dest="au_command", required=True)
    sub.add_parser("list", parents=[common], help="one line per AU")
    p = sub.add_parser("show", parents=[common], help="everything about one AU")
    p.add_argument("number")
    for name, text in (("set", "change some muscles / jaw / name of AU N (creates it if absent)"),
                       ("record", "store the given muscle and jaw state as AU N (replaces it)")):
        p = sub.add_parser(name, parents=[common], help=text)
        p.add_argument("number")
        p.add_argument("values", nargs="*", metavar="NAME=VALUE",
                       help="muscle=0..2, jaw=0..4 or name=TEXT")
    p = sub.add_parser("delete", parents=[common], help="remove AU N")
    p.add_argument("number")
    p = sub.add_parser("sheet", parents=[common], help="render a labelled contact sheet, one face per AU")
    p.add_argument("--out", required=True, metavar="PNG")
    p.add_argument("--size", type=numbers.pixels, default=None, help="pixels per face (default 360)")
    p.add_argument("--resolution", type=numbers.resolution, default=None, help="mesh resolution for generated faces")
    from ..render.view import add_view_arguments

    add_view_arguments(p, zoom=SHEET_ZOOM)


def parse_assignments(values: list[str]) -> tuple[dict[str, float], float | None, str | None, str | None]:
    """NAME=VALUE words -> (muscles, jaw, name, unilateral), None where not given; FasError naming the bad word."""
    muscles: dict[str, float] = {}
    jaw, name, unilateral = None, None, None
    for i, word in enumerate(values, 1):
        m = re.fullmatch(r"\s*([^=\s]+)\s*=(.*)", word)
        if not m:
            raise FasError(f"argument {i} {word!r}: expected NAME=VALUE, e.g. zygomatic_major_left=1.2")
        key, raw = m.group(1), m.group(2).strip()
        if key == "name":
            name = raw
            continue
        if key == "unilateral":
            if raw not in ("left", "right", "both"):
                raise FasError(f"argument {i} {word!r}: unilateral must be left, right or both")
            unilateral = raw
            continue
        try:
            value = float(raw)
        except ValueError:
            raise FasError(f"argument {i} {word!r}: {raw!r} is not a number") from None
        if key == "jaw":
            jaw = value
        else:
            muscles[key] = value
    return muscles, jaw, name, unilateral


def _muscle_names(args, library_rig: str | None) -> list[str]:
    spec = args.face or (library_rig if library_rig == "default" else None)
    if spec is None:
        if library_rig is None:
            raise FasError("new library: give --face SPEC (its rig's muscle names are checked and stored)")
        raise FasError(f"library rig '{library_rig}': give --face SPEC so muscle names can be checked")
    _face, _rig, deformer = load_deformer(spec)
    return list(deformer.muscle_names)


def _rig_of(path, face_spec) -> str | None:
    if path.exists():
        return load_library(path).rig
    return face_kind(face_spec) if face_spec else None


def format_entry(entry: AUEntry) -> str:
    muscles = " ".join(f"{m}={v:g}" for m, v in entry.muscles.items())
    jaw = f" jaw={entry.jaw:g}" if entry.jaw else ""
    side = f" unilateral={entry.unilateral}" if entry.unilateral else ""
    return f"{entry.number:3d}  {entry.name:<22s} {muscles}{jaw}{side}".rstrip()


def run(args) -> int:
    from ..facs import editor

    path = library_path_for(args.library, args.face)
    command = args.au_command
    if command in ("set", "record", "delete"):  # the user's copy, never the install tree
        path, note = writable_config(path, chosen_by_default=args.library is None)
        if note:
            print(f"au: {note}", file=sys.stderr)
    if command == "list":
        library = load_library(path)
        print(f"# {path} (rig {library.rig}, {len(library.aus)} AUs)")
        for entry in library.aus.values():
            print(format_entry(entry))
        return 0
    if command == "show":
        number = check_au_number(args.number, str(path))
        library = load_library(path)
        if number not in library.aus:
            raise FasError(f"{path}: AU {number} is not in the library")
        entry = library.aus[number]
        print(f"AU {entry.number}: {entry.name}  (library {path}, rig {library.rig})")
        for m, v in entry.muscles.items():
            print(f"  {m:<28s} {v:g}")
        print(f"  {'jaw':<28s} {entry.jaw:g}")
        if entry.unilateral:
            print(f"  one-sided: unprefixed {entry.number} means the subject's {entry.unilateral} side")
        return 0
    if command in ("set", "record"):
        number = check_au_number(args.number, str(path))
        muscles, jaw, name, unilateral = parse_assignments(args.values)
        rig = _rig_of(path, args.face)
        names = _muscle_names(args, rig)
        if command == "set":
            entry = editor.set_au(path, number, muscles, jaw, name, muscle_names=names, rig=rig, unilateral=unilateral)
        else:
            if unilateral is not None:
                raise FasError("record stores a muscle state; use `au set N unilateral=...` for the side")
            entry = editor.record_au(path, number, muscles, jaw or 0.0, name, muscle_names=names, rig=rig)
        print(f"{path}: {command} AU {format_entry(entry).strip()}")
        return 0
    if command == "delete":
        removed = editor.delete_au(path, args.number)
        print(f"{path}: deleted AU {removed.number} ({removed.name})")
        return 0
    if command == "sheet":
        from ..facs.sheet import write_au_sheet

        from ..render.view import view_options

        out = write_au_sheet(args.face or "default", path, args.out, size=args.size, resolution=args.resolution,
                             **view_options(args))
        print(f"wrote {out}")
        return 0
    raise FasError(f"unknown au command {command!r}")
