"""Calibrate actuators like VSA: `jog` one step by step to find its mechanical end points and write
min/max/default back into the file (comments kept); `sweep` it slowly inside its limits."""
from __future__ import annotations

import os
import select
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from fas_control.errors import FasError

JOG_KEYS = """keys: + / - step (] / [ ten steps), l = this is min, h = this is max, d = this is the default,
      w = write them to the file, q = quit (eases back to the default)"""


def add_arguments(p):
    sub = p.add_subparsers(dest="action", required=True)
    for name, text in (("jog", "move one actuator step by step from its default (keys or a fader)"),
                       ("sweep", "a slow test sweep of one actuator inside its limits")):
        q = sub.add_parser(name, help=text, description=text)
        q.add_argument("name", help="the actuator's name in the file")
        q.add_argument("--actuators", required=True, metavar="FILE", help="actuator file (configs/actuators/*.toml)")
        q.add_argument("--actuator-output", action="append", metavar="ALIAS=SPEC",
                       help="use this controller for an output of the file")
        if name == "jog":
            q.add_argument("--step", type=float, default=10.0, help="µs (or DMX levels) per step (default 10)")
            q.add_argument("--device", metavar="SPEC", help="jog with a fader of this device instead of keys")
            q.add_argument("--control", help="the fader's control id (with --device); spans the whole safe range")
        else:
            q.add_argument("--cycles", type=int, default=1, help="min -> max -> min sweeps (default 1)")
            q.add_argument("--period", type=float, default=6.0, help="seconds per sweep (default 6; the speed "
                           "limit may make it slower)")


def run(args):
    from fas_control.outputs.actuator_config import DMX_SCHEMES, SERVO_US, load_actuators, output_scheme

    config = load_actuators(args.actuators)
    for item in args.actuator_output or ():
        alias, sep, spec = item.partition("=")
        if not sep or alias not in config.outputs:
            raise FasError(f"--actuator-output {item!r}: expected ALIAS=SPEC, ALIAS one of {', '.join(config.outputs)}")
        config.outputs[alias] = spec
    index = next((i for i, a in enumerate(config.actuators) if a.name == args.name), None)
    if index is None:
        raise FasError(f"{args.actuators}: no actuator {args.name!r} (there are: "
                       f"{', '.join(a.name for a in config.actuators)})")
    actuator = config.actuators[index]
    if args.action == "sweep":
        return sweep(config, actuator, args)
    dmx = output_scheme(config.outputs[actuator.output]) in DMX_SCHEMES
    safe = (0.0, 65535.0 if actuator.hi > 255 else 255.0) if dmx else (float(SERVO_US[0]), float(SERVO_US[1]))
    return jog(config, actuator, index, safe, args)


def _bank(config, actuator):
    from fas_control.outputs.actuator_config import Source
    from fas_control.outputs.actuators import ActuatorBank

    actuator = replace(actuator, source=Source("jaw"))  # moved by hand here, not by the face
    one = replace(config, actuators=[actuator], outputs={actuator.output: config.outputs[actuator.output]})
    return ActuatorBank(one).open()


def sweep(config, actuator, args) -> int:
    """min -> max -> min, `cycles` times, then back to the default, all under the file's limits."""
    bank = _bank(config, actuator)
    period = 1.0 / config.rate_hz
    t0 = time.monotonic_ns()
    end = args.cycles * args.period
    print(f"sweep {actuator.name}: {actuator.lo:g}..{actuator.hi:g} in {args.period:g} s x {args.cycles}", file=sys.stderr)
    try:
        k = 0
        while True:
            t = k * period
            if t > end:
                break
            phase = (t % args.period) / args.period
            x = 1.0 - abs(2.0 * phase - 1.0)  # 0 -> 1 -> 0
            cos = 0.5 - 0.5 * np.cos(np.pi * x)
            bank.move_to(t0 + int(t * 1e9), [actuator.lo + cos * (actuator.hi - actuator.lo)])
            k += 1
            time.sleep(max(0.0, (t0 + k * period * 1e9 - time.monotonic_ns()) / 1e9))
        _home(bank, t0 + int(k * period * 1e9), period)
    finally:
        bank.close()
    return 0


def _home(bank, t_ns: int, period: float, timeout_s: float = 10.0) -> None:
    n = 0
    while not (bank.position == bank.limits.default).all() and n * period < timeout_s:
        bank.move_to(t_ns + int(n * period * 1e9), bank.limits.default)
        n += 1
        time.sleep(period)


def jog(config, actuator, index, safe, args) -> int:
    """Keys (stdin; raw mode on a terminal) or a fader move the actuator inside the safe range at its speed limit."""
    import dataclasses

    wide = dataclasses.replace(actuator, lo=safe[0], hi=safe[1])
    bank = _bank(config, wide)
    marks = {"min": actuator.lo, "max": actuator.hi, "default": actuator.default}
    target = actuator.default
    period = 1.0 / config.rate_hz
    reader = None
    if args.device:
        from fas_control.devices import open_device

        events = []
        reader = open_device(args.device, alias="jog")
        reader.start(events.append)
    print(f"jog {actuator.name} from {target:g} (safe range {safe[0]:g}..{safe[1]:g})\n{JOG_KEYS}", file=sys.stderr)
    keys = _Keys()
    t0 = time.monotonic_ns()
    k = 0
    try:
        while True:
            for key in keys.read():
                if key in "+=":
                    target += args.step
                elif key == "-":
                    target -= args.step
                elif key == "]":
                    target += 10 * args.step
                elif key == "[":
                    target -= 10 * args.step
                elif key in "lhd":
                    name = {"l": "min", "h": "max", "d": "default"}[key]
                    marks[name] = float(np.rint(bank.position[0]))
                    print(f"{name} = {marks[name]:g}", file=sys.stderr)
                elif key == "w":
                    write_limits(Path(args.actuators), index, marks, servo=safe[1] > 255 and safe[0] > 0)
                    print(f"wrote {marks} to {args.actuators}", file=sys.stderr)
                elif key == "q":
                    raise StopIteration
                target = float(np.clip(target, *safe))
                print(f"{actuator.name}: {target:g}", file=sys.stderr)
            if reader is not None and events:
                event = events[-1]
                if args.control is None or event.control == args.control:
                    target = safe[0] + float(np.clip(event.value, 0, 1)) * (safe[1] - safe[0])
                events.clear()
            if keys.eof and reader is None:
                break
            bank.move_to(t0 + int(k * period * 1e9), [target])
            k += 1
            time.sleep(max(0.0, (t0 + k * period * 1e9 - time.monotonic_ns()) / 1e9))
    except (StopIteration, KeyboardInterrupt):
        pass
    finally:
        keys.close()
        if reader is not None:
            reader.stop()
        bank.limits.default[:] = marks["default"]
        _home(bank, t0 + int(k * period * 1e9), period)
        bank.close()
    return 0


class _Keys:
    """Single keys from stdin: raw mode on a terminal, else the characters of what is piped in."""

    def __init__(self):
        self.fd = sys.stdin.fileno()
        self.eof = False
        self._saved = None
        self._piped: list[str] = []
        if os.isatty(self.fd):
            import termios
            import tty

            self._saved = termios.tcgetattr(self.fd)
            tty.setcbreak(self.fd)

    def read(self) -> str:
        """Keys typed since the last call; piped in, one key per call (a space waits one servo frame)."""
        if self._saved is None:
            if not self.eof and not self._piped:
                chunks = []
                while chunk := os.read(self.fd, 4096):
                    chunks.append(chunk)
                self._piped = list(b"".join(chunks).decode(errors="ignore"))
            if not self._piped:
                self.eof = True
                return ""
            key = self._piped.pop(0)
            return "" if key.isspace() else key
        out = ""
        while select.select([self.fd], [], [], 0)[0]:
            data = os.read(self.fd, 64).decode(errors="ignore")
            if not data:
                self.eof = True
                break
            out += "".join(c for c in data if not c.isspace())
        return out

    def close(self):
        if self._saved is not None:
            import termios

            termios.tcsetattr(self.fd, termios.TCSADRAIN, self._saved)


def write_limits(path: Path, index: int, marks: dict, servo: bool = True) -> None:
    """Store min/max/default of actuator `index` in the file, keeping its comments (tomlkit), atomically,
    the old file kept as .bak."""
    import shutil

    import tomlkit

    doc = tomlkit.parse(path.read_text(encoding="utf-8"))
    item = doc["actuator"][index]
    suffix = "_us" if "min_us" in item or servo else ""
    lo, hi, default = (int(round(marks[k])) for k in ("min", "max", "default"))
    if not lo < hi or not lo <= default <= hi:
        raise FasError(f"{path}: min {lo}, max {hi}, default {default} do not make a range; not written")
    for key, value in (("min", lo), ("max", hi), ("default", default)):
        item[key + suffix] = value
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(tomlkit.dumps(doc), encoding="utf-8")
    shutil.copy2(path, path.with_name(path.name + ".bak"))
    os.replace(tmp, path)
