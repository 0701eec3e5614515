"""List connected input devices (MIDI ports, HID devices with their axes, serial ports) and why a backend is unavailable."""
from __future__ import annotations

import importlib

BACKENDS = (("MIDI", "fas_control.devices.midi"), ("HID", "fas_control.devices.hid"), ("Serial", "fas_control.devices.serial"))


def add_arguments(parser) -> None:
    parser.add_argument("--backend", choices=[name.lower() for name, _ in BACKENDS],
                        help="list only this backend")


def backend_report(title: str, module_name: str) -> list[str]:
    """The lines for one backend: its devices, or why it is unavailable."""
    lines = [f"{title}:"]
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        return lines + [f"  unavailable: {module_name} cannot be imported ({exc})"]
    problem = module.backend_problem()
    if problem:
        lines.append(f"  unavailable: {problem}")
        return lines
    try:
        found = module.list_devices()
    except Exception as exc:  # a backend failing to enumerate must not hide the others
        return lines + [f"  unavailable: listing failed ({type(exc).__name__}: {exc})"]
    lines += [f"  {line}" for line in found] or ["  (none connected)"]
    return lines


def run(args) -> int:
    chosen = [(t, m) for t, m in BACKENDS if args.backend in (None, t.lower())]
    lines = []
    for title, module_name in chosen:
        lines += backend_report(title, module_name)
    if args.backend is None:
        from fas_control.sim.scripts import SCRIPTS

        lines += ["Simulated (always available):",
                  "  sim:serial?protocol=text|cobs&script=NAME   a six-pot microcontroller on a pty",
                  "  sim:hid?script=NAME                         an 8-slider, 8-button HID box",
                  "  sim:midi?transport=inproc|jack&script=NAME  a MIDI fader box",
                  f"  scripts: {', '.join(SCRIPTS)}"]
    print("\n".join(lines))
    return 0
