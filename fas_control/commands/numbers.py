"""argparse types for command-line numbers: a bad value is one `error: argument --fps: ...` line."""
from __future__ import annotations

import argparse
import math


def _number(text: str, kind, what: str):
    try:
        value = kind(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not {what}") from None
    if isinstance(value, float) and not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return value


def ranged(kind, lo, hi, what: str, lo_open: bool = False):
    """A type function: `kind(text)` within lo..hi (above lo when lo_open), else a one-line error."""
    def parse(text: str):
        value = _number(text, kind, "an integer" if kind is int else "a number")
        if (value <= lo if lo_open else value < lo) or (hi is not None and value > hi):
            low = f"above {lo:g}" if lo_open else f"at least {lo:g}"
            raise argparse.ArgumentTypeError(f"{text}: {what} must be {low}" + (f" and at most {hi:,}" if hi else ""))
        return value
    parse.__name__ = what  # argparse names the type in its messages
    return parse


fps = ranged(float, 0, 1000, "a frame rate", lo_open=True)
pixels = ranged(int, 8, 8192, "a size in pixels")
port = ranged(int, 0, 65535, "a TCP port (0: any free one)")
seconds = ranged(float, 0, None, "a time in seconds")
speed = ranged(float, 0, 1000, "a speed factor", lo_open=True)
resolution = ranged(int, 100, 4_000_000, "a vertex count")
