"""Bind the next control you move to a target, writing it into a mapping file (MIDI learn)."""
from __future__ import annotations

import sys

from fas_control.commands import numbers
from fas_control.mapping.learn import DEFAULT_THRESHOLD, learn
from fas_control.paths import writable_config


def add_arguments(parser) -> None:
    parser.add_argument("--device", required=True,
                        help="device spec (midi:nanoKONTROL2, sim:serial?script=sweep, ...) or an alias of the mapping")
    parser.add_argument("--mapping", required=True, help="mapping file to write the binding into (created if missing)")
    parser.add_argument("--target", required=True, help="AU12, L12, muscle:NAME, jaw, emotion:NAME or action:NAME")
    parser.add_argument("--alias", help="device alias to use in the mapping (default: the one with this spec)")
    parser.add_argument("--timeout", type=numbers.seconds, default=30.0, help="seconds to wait for a move (default 30)")
    parser.add_argument("--threshold", type=float, default=DEFAULT_THRESHOLD,
                        help=f"how far (0..1) a control must move to count, ignoring jitter (default {DEFAULT_THRESHOLD})")
    parser.add_argument("--calibrate", type=numbers.seconds, default=0.0, metavar="SECONDS",
                        help="after the move, record the control's raw min/max for SECONDS and write raw = [min, max]")


def run(args) -> int:
    mapping, note = writable_config(args.mapping)  # never into the install tree
    if note:
        print(f"learn: {note}", file=sys.stderr)
    print(learn(args.device, mapping, args.target, alias=args.alias, timeout_s=args.timeout,
                threshold=args.threshold, calibrate_s=args.calibrate,
                say=lambda line: print(f"learn: {line}", file=sys.stderr, flush=True),
                on_ready=lambda: print(f"move the control for {args.target} on {args.device} ...", flush=True)))
    return 0
