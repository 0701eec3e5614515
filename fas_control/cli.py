"""`fas-control` command line: each subcommand is a module in fas_control.commands."""
from __future__ import annotations

import argparse
import importlib
import sys
import warnings

from .errors import FasError

# Subcommand name -> module under fas_control.commands exposing add_arguments(parser) and run(args).
COMMANDS = {
    "deform": "deform",
    "expression": "expression",
    "au": "au",
    "devices": "devices",
    "monitor": "monitor",
    "check": "check",
    "learn": "learn",
    "replay": "replay",
    "export": "export",
    "live": "live",
    "demo": "demo",
    "actuator": "actuator",
    "take": "take",
    "show": "show",
}


DESCRIPTION = ("Puppeteer a face with faders: fas-control maps MIDI, HID and serial controls to FACS action "
               "units on a muscle model of a face, shows it live and records every take so it replays "
               "exactly. New here? Run `fas-control demo`, then `fas-control devices`.")
RENDERING = ("deform", "expression", "live", "demo")  # offer --gl (replay and au add it themselves)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="fas-control", description=DESCRIPTION)
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    sub = parser.add_subparsers(dest="command", required=True)
    for name, module_name in COMMANDS.items():
        try:
            module = importlib.import_module(f"fas_control.commands.{module_name}")
        except ModuleNotFoundError as exc:
            if exc.name != f"fas_control.commands.{module_name}":
                raise
            continue
        p = sub.add_parser(name, help=(module.__doc__ or "").strip().splitlines()[0] if module.__doc__ else None)
        module.add_arguments(p)
        if name in RENDERING:
            from .render.gl import add_gl_argument

            add_gl_argument(p)
        p.set_defaults(_run=module.run)
    return parser


def _show_warning(message, category, filename, lineno, file=None, line=None):
    """Warnings for users as one line (their text already says where)."""
    print(f"fas-control: warning: {message}", file=file or sys.stderr)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    debug = "--debug" in argv
    if not debug:
        warnings.showwarning = _show_warning
    try:
        args = build_parser().parse_args(argv)
        if getattr(args, "gl", "auto") not in (None, "auto"):  # --gl: fix the platform before anything renders
            from .render.gl import choose_platform

            choose_platform(args.gl)
        return int(args._run(args) or 0)
    except FasError as exc:
        if debug:
            raise
        print(f"fas-control: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    except (OSError, ValueError) as exc:
        if debug:
            raise
        print(f"fas-control: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
