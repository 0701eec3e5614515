"""The `sim:` scheme: a simulated box driven by a named script, behind the real reader.

    sim:serial?protocol=text|cobs&script=demo[&rate=100&csv=1&min=..&max=..&profile=..]
    sim:hid?script=demo[&rate=125&profile=..]
    sim:midi?transport=inproc|jack&script=demo     (the MIDI twin, sim/midi_box.py)

The reader's start() starts the script and its stop() stops the box.
"""
from __future__ import annotations

from fas_control.devices.base import register_scheme
from fas_control.errors import FasError

from .scripts import get_script

KINDS = ("serial", "hid", "midi")


def _rate(options: dict, default: float, spec: str) -> float:
    try:
        rate = float(options.get("rate", default))
    except ValueError:
        raise FasError(f"device spec {spec!r}: rate={options['rate']!r}: expected a number (Hz)") from None
    if not 0 < rate <= 100_000:
        raise FasError(f"device spec {spec!r}: rate={rate}: expected 0 < rate <= 100000 Hz")
    return rate


def open_sim_serial(options: dict, spec: str, alias: str | None):
    from fas_control.devices.serial import open_serial

    from .serial_box import SerialBox

    protocol = options.get("protocol", "text")
    if protocol not in ("text", "cobs"):
        raise FasError(f"device spec {spec!r}: protocol {protocol!r}: expected text or cobs")
    script = get_script(options.get("script", "demo"))
    box = SerialBox(protocol, script, rate_hz=_rate(options, 100.0, spec), csv=options.get("csv") in ("1", "true"))
    reader_options = {k: v for k, v in options.items() if k in ("protocol", "min", "max", "fields", "profile", "baud")}
    try:
        reader = open_serial(box.path, reader_options, spec=spec, alias=alias)
    except Exception:
        box.close()
        raise
    reader.box = box
    reader.add_starter(box.start)
    reader.add_closer(box.stop)
    return reader


def open_sim_hid(options: dict, spec: str, alias: str | None):
    from fas_control.devices.hid import HidReader
    from fas_control.devices.serial import load_profile_or_fail

    from .hid_box import HidBox

    script = get_script(options.get("script", "demo"))
    profile = load_profile_or_fail(options["profile"], "hid") if options.get("profile") else None
    box = HidBox(script=script, rate_hz=_rate(options, 125.0, spec))
    reader = HidReader(spec, alias, box.vid, box.pid, box.serial_number, profile=profile, hid_module=box.bus)
    reader.box = box
    reader.add_starter(box.start)
    reader.add_closer(box.stop)
    return reader


def open_sim_midi(options: dict, spec: str, alias: str | None):
    """The MIDI twin (sim/midi_box.py) playing one of our named scripts on its first 8 controls."""
    try:
        from . import midi_box
    except ImportError as exc:
        raise FasError(f"device spec {spec!r}: the simulated MIDI box is not available ({exc})") from None
    from .scripts import BadReport

    named = get_script(options.get("script", "demo"))
    reader = midi_box.sim_reader({**options, "script": "none"}, spec=spec, alias=alias)
    box = reader.box
    if box.profile is not None:
        axes = [n for n, c in box.profile.controls.items() if c.kind == "abs"][:8]
        buttons = [n for n, c in box.profile.controls.items() if c.kind == "button"][:8]
    else:
        axes, buttons = [f"ch1.cc{n}" for n in range(8)], [f"ch1.note{36 + n}" for n in range(8)]
    script = named.build(axes, buttons)
    script = type(script)([item for item in script.items if not isinstance(item, BadReport)])
    reader.add_starter(lambda: box.play(script, loop=named.loop))
    return reader


def open_sim(target: str, options: dict, spec: str = "", alias: str | None = None):
    """The `sim:` scheme factory: sim:serial | sim:hid | sim:midi."""
    kind = target.strip().lower()
    if kind == "serial":
        return open_sim_serial(options, spec, alias)
    if kind == "hid":
        return open_sim_hid(options, spec, alias)
    if kind == "midi":
        return open_sim_midi(options, spec, alias)
    raise FasError(f"device spec {spec!r}: unknown simulated box {target!r} (one of {', '.join(KINDS)})")


register_scheme("sim", open_sim)
