"""Turn command-line options into a running LiveSession: devices, outputs, signals."""
from __future__ import annotations

import signal
from contextlib import contextmanager

from fas_control.errors import FasError


def parse_device_args(items) -> dict[str, str]:
    """`ALIAS=SPEC` strings -> {alias: spec}."""
    devices = {}
    for item in items or ():
        alias, sep, spec = item.partition("=")
        if not sep or not alias or not spec:
            raise FasError(f"--device {item!r}: expected ALIAS=SPEC, e.g. faders=midi:nanoKONTROL2")
        devices[alias] = spec
    return devices


def device_specs(mapping, overrides: dict[str, str]) -> dict[str, str]:
    """The mapping's device table with --device overrides; a profile named in the mapping rides along."""
    specs = {}
    entries = getattr(mapping, "devices", {}) if mapping is not None else {}
    for alias, entry in entries.items():
        spec = overrides.get(alias, getattr(entry, "spec", entry))
        profile = getattr(entry, "profile", None)
        if profile and "profile=" not in spec:
            spec += ("&" if "?" in spec else "?") + f"profile={profile}"
        specs[alias] = spec
    for alias, spec in overrides.items():
        specs.setdefault(alias, spec)
    if not specs:
        raise FasError("no devices: give --device ALIAS=SPEC or list them in the mapping's [devices] table")
    return specs


def open_readers(specs: dict[str, str]) -> dict:
    from fas_control.devices import open_device

    readers = {}
    try:
        for alias, spec in specs.items():
            readers[alias] = open_device(spec, alias=alias)
    except BaseException:
        for reader in readers.values():
            reader.stop()
        raise
    return readers


@contextmanager
def stop_on_signals(stop_event):
    """Ctrl-C and SIGTERM set the stop event, so the loop ends cleanly and the log is closed."""
    previous = {}

    def handler(signum, frame):
        stop_event.set()

    for sig in (signal.SIGINT, signal.SIGTERM):
        try:
            previous[sig] = signal.signal(sig, handler)
        except ValueError:  # not the main thread
            pass
    try:
        yield
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)
