"""Print every event of one input device (time, device, control, raw, value) until stopped, then its bad-input counters."""
from __future__ import annotations

import logging
import os
import queue
import signal
import sys
import threading
import time
from urllib.parse import quote

from fas_control.devices import open_device
from fas_control.errors import FasError


def add_arguments(parser) -> None:
    parser.add_argument("spec", help="device spec, e.g. serial:/dev/ttyACM0?protocol=text, hid:16c0:27d9, sim:hid")
    parser.add_argument("--profile", help="device profile: show friendly control names")
    parser.add_argument("--seconds", type=float, help="stop after this many seconds (default: until Ctrl-C)")
    parser.add_argument("--alias", default="dev", help="device name shown in each line (default: dev)")


def with_profile(spec: str, profile: str | None) -> str:
    """The spec with `profile=NAME` added to its options."""
    if not profile:
        return spec
    return f"{spec}{'&' if '?' in spec else '?'}profile={quote(profile, safe='')}"


def format_event(event, t0_ns: int, names: dict | None = None) -> str:
    """One monitor line: seconds since start, device, control (friendly name), raw, value, kind."""
    control = event.control
    if names and control in names:
        control = f"{control} ({names[control]})"
    return f"{(event.t_ns - t0_ns) / 1e9:10.6f}  {event.device:<8} {control:<22} {event.raw!s:>8}  " \
           f"{event.value:+.4f}  {event.kind}"


def format_counters(counters: dict) -> str:
    return " ".join(f"{k}={v}" for k, v in sorted(counters.items())) or "none"


def _friendly_names(profile_name: str | None) -> dict:
    if not profile_name:
        return {}
    from fas_control.devices.profiles import load_profile

    return {c.id: name for name, c in load_profile(profile_name).controls.items()}


def run(args) -> int:
    if args.seconds is not None and args.seconds <= 0:
        raise FasError(f"--seconds {args.seconds}: must be positive")
    logging.basicConfig(level=logging.WARNING, format="# warning: %(message)s")  # bad-input lines, rate-limited
    names = _friendly_names(args.profile)
    reader = open_device(with_profile(args.spec, args.profile), args.alias)
    events: queue.SimpleQueue = queue.SimpleQueue()
    stop = threading.Event()
    if threading.current_thread() is threading.main_thread():
        previous = signal.signal(signal.SIGTERM, lambda *_: stop.set())
    else:
        previous = None
    t0 = time.monotonic_ns()
    deadline = None if args.seconds is None else time.monotonic() + args.seconds
    out = sys.stdout
    last_state = None
    reader.start(events.put)
    try:
        while not stop.is_set() and (deadline is None or time.monotonic() < deadline):
            try:
                event = events.get(timeout=0.1)
            except queue.Empty:
                event = None
            lines = []
            while event is not None:
                lines.append(format_event(event, t0, names))
                try:
                    event = events.get_nowait()
                except queue.Empty:
                    event = None
            status = reader.status()
            if (status.state, status.detail) != last_state:
                last_state = (status.state, status.detail)
                lines.append(f"# {status.alias}: {status.state} {status.detail}".rstrip())
            if lines:
                out.write("\n".join(lines) + "\n")
                out.flush()
    except KeyboardInterrupt:
        pass
    except BrokenPipeError:  # `fas-control monitor ... | head`: the reader of our output left
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    finally:
        reader.stop()
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
    status = reader.status()
    print(f"# {status.alias}: {status.events} events; bad input: {format_counters(status.counters)}")
    return 0
