"""MIDI learn: wait for the control the user moves, then write its binding into a mapping file."""
from __future__ import annotations

import os
import queue
import tempfile
import time
from pathlib import Path
from typing import Callable

import tomlkit

from fas_control.errors import ConfigErrors, FasError
from fas_control.events import BUTTON, REL, ControlEvent

from .config import parse_mapping, parse_target

DEFAULT_THRESHOLD = 0.1   # an abs control must move this far (normalised) from where it started


class MoveDetector:
    """Finds the first control that really moves: an abs control past `threshold` from its first
    value (so jitter on untouched controls is ignored), a button press, or an encoder step."""

    def __init__(self, threshold: float = DEFAULT_THRESHOLD):
        self.threshold = threshold
        self.first: dict[tuple[str, str], float] = {}

    def feed(self, event: ControlEvent) -> bool:
        """True when this event shows its control was moved on purpose."""
        if event.kind == REL:
            return event.value != 0
        if event.kind == BUTTON:
            return event.value >= 0.5
        start = self.first.setdefault((event.device, event.control), event.value)
        return abs(event.value - start) > self.threshold


def wait_for_control(reader, timeout_s: float, threshold: float = DEFAULT_THRESHOLD,
                     calibrate_s: float = 0.0, say: Callable[[str], None] | None = None
                     ) -> tuple[ControlEvent, tuple[float, float] | None]:
    """Start `reader`, return the first deliberately moved control's event (and, with calibrate_s,
    the raw min/max seen on it during that many further seconds); stops the reader. While waiting, `say`
    gets the device's state and reason whenever they change (a missing port, the list of ports)."""
    from fas_control.devices.base import StatusReporter

    events: queue.Queue[ControlEvent] = queue.Queue()
    detector = MoveDetector(threshold)
    seen: dict[tuple[str, str], tuple[float, float]] = {}   # raw min/max per control so far
    reporter = StatusReporter(say or (lambda line: None))
    reader.start(events.put)
    try:
        deadline = time.monotonic() + timeout_s
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                status = reader.status()
                if status.state != "connected":  # the box never came: say why, not "nothing moved"
                    raise FasError(f"learn: {reader.spec}: {status.state}"
                                   + (f": {status.detail}" if status.detail else "") + f" (waited {timeout_s:g} s)")
                raise FasError(f"learn: no control moved on {reader.spec} within {timeout_s:g} s")
            reporter.check([reader])
            try:
                event = events.get(timeout=min(left, 0.1))
            except queue.Empty:
                continue
            key = (event.device, event.control)
            lo, hi = seen.get(key, (float(event.raw), float(event.raw)))
            seen[key] = (min(lo, float(event.raw)), max(hi, float(event.raw)))
            if detector.feed(event):
                break
        if calibrate_s <= 0:
            return event, None
        lo, hi = seen[key]
        end = time.monotonic() + calibrate_s
        while (left := end - time.monotonic()) > 0:
            try:
                e = events.get(timeout=min(left, 0.1))
            except queue.Empty:
                continue
            if (e.device, e.control) == (event.device, event.control):
                lo, hi = min(lo, float(e.raw)), max(hi, float(e.raw))
        return event, (lo, hi)
    finally:
        reader.stop()


def _profile_names(profile: str | None) -> dict[str, str]:
    """control id -> friendly name, from a device profile (empty without one)."""
    if not profile:
        return {}
    from fas_control.devices.profiles import load_profile
    return {spec.id: name for name, spec in load_profile(profile).controls.items()}


def _spec_profile(spec: str) -> str | None:
    from fas_control.devices.base import parse_spec
    return parse_spec(spec)[2].get("profile") or None


def write_binding(mapping_path, alias: str, spec: str, control_id: str, target: str,
                  profile: str | None = None, raw_range: tuple[float, float] | None = None,
                  known=(None, None, None)) -> str:
    """Bind alias.control to target in the mapping file (created if missing), keeping its comments and
    layout; a control already bound (outside layers) gets the new target. `known` (muscles, AUs, emotions)
    are checked as `live` checks them. Returns the control as written."""
    parse_target(target)  # ValueError on a bad target, before touching anything
    path = Path(mapping_path)
    text = path.read_text(encoding="utf-8") if path.exists() else ""
    doc = tomlkit.parse(text)
    if "devices" not in doc:
        doc["devices"] = tomlkit.table()
    devices = doc["devices"]
    if alias not in devices:
        fields = f"spec = {tomlkit.string(spec).as_string()}"
        if profile and profile != _spec_profile(spec):
            fields += f", profile = {tomlkit.string(profile).as_string()}"
        devices.add(alias, tomlkit.parse(f"x = {{ {fields} }}")["x"])   # written as `alias = { spec = ... }`
        devices.add(tomlkit.nl())
    entry = devices[alias]
    profile = entry.get("profile") if hasattr(entry, "get") else None
    profile = profile or _spec_profile(entry.get("spec", spec) if hasattr(entry, "get") else spec)
    names = _profile_names(profile)
    ids = {name: cid for cid, name in names.items()}
    written = f"{alias}.{names.get(control_id, control_id)}"

    if "binding" not in doc:
        doc["binding"] = tomlkit.aot()
    table = None
    for binding in doc["binding"]:
        a, _, c = str(binding.get("control", "")).partition(".")
        if a == alias and ids.get(c, c) == control_id and "in_layer" not in binding:
            table = binding
            break
    if table is None:
        table = tomlkit.table()
        table.trivia.indent = "\n"   # a blank line before the new [[binding]]
        table["control"] = written
        table["target"] = target
        doc["binding"].append(table)
    else:
        table["target"] = target
    if raw_range is not None and raw_range[0] < raw_range[1]:
        if "input" in table:
            del table["input"]
        table["raw"] = [raw_range[0], raw_range[1]]
    new_text = tomlkit.dumps(doc)
    parse_mapping(new_text, path, *known)   # refuse to write a file that live would not load
    _atomic_write(path, new_text)
    return written


def _atomic_write(path: Path, text: str) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent or ".", prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def resolve_device(device: str, mapping_path, alias: str | None) -> tuple[str, str, str | None]:
    """(alias, spec to open, profile) for `--device`: an alias of the mapping, or a device spec."""
    path = Path(mapping_path)
    table = tomlkit.parse(path.read_text(encoding="utf-8")).get("devices", {}) if path.exists() else {}
    entries = {name: (e if isinstance(e, str) else e.get("spec", ""), None if isinstance(e, str) else e.get("profile"))
               for name, e in table.items()}
    if ":" not in device:
        if device not in entries:
            raise FasError(f"learn: {device!r} is neither a device spec nor an alias in {path} "
                           f"(aliases: {', '.join(entries) or 'none'})")
        spec, profile = entries[device]
        return device, spec, profile
    if alias is None:
        alias = next((name for name, (spec, _) in entries.items() if spec == device), None)
    if alias is None:
        base = device.split(":", 1)[0]
        alias = base if base not in entries else next(f"{base}{i}" for i in range(2, 100) if f"{base}{i}" not in entries)
    if alias in entries and entries[alias][0] != device:
        if device.split(":", 1)[0].lower() == "sim":  # a simulated box stands in for the alias's real one
            spec, profile = entries[alias]
            return alias, device, profile or (_spec_profile(spec) if ":" in spec else None)
        raise FasError(f"learn: alias {alias!r} already names {entries[alias][0]!r} in {path}; pick another --alias "
                       f"(a sim: device may stand in for it)")
    spec, profile = entries.get(alias, (device, None))
    return alias, spec, profile


def mapping_names(mapping_path):
    """(muscles, AU numbers, emotions) that `live` will check the mapping against: its face's."""
    from .config import names_for_face

    path = Path(mapping_path)
    face = tomlkit.parse(path.read_text(encoding="utf-8")).get("face") if path.exists() else None
    return names_for_face(str(face) if isinstance(face, str) else "default")


def check_target(target: str, names) -> None:
    """FasError when `live` would refuse the target: an AU, muscle or emotion the face lacks."""
    probe = f'[devices]\nx = {{ spec = "sim:midi" }}\n[[binding]]\ncontrol = "x.ch1.cc0"\ntarget = "{target}"\n'
    try:
        parse_mapping(probe, "--target", *names)
    except ConfigErrors as exc:
        raise FasError(f"learn: --target {target}: {exc.errors[0].message}") from None


def learn(device: str, mapping_path, target: str, alias: str | None = None, timeout_s: float = 30.0,
          threshold: float = DEFAULT_THRESHOLD, calibrate_s: float = 0.0,
          open_device: Callable | None = None, say: Callable[[str], None] | None = None,
          on_ready: Callable[[], None] | None = None) -> str:
    """Wait for the next control moved on `device` and bind it to `target`; returns `bound A.C -> T`."""
    try:
        parse_target(target)
    except ValueError as exc:
        raise FasError(f"learn: --target: {exc}") from None
    if open_device is None:
        from fas_control.devices import open_device
    names = mapping_names(mapping_path)
    check_target(target, names)  # before waiting: live would refuse it
    alias, spec, profile = resolve_device(device, mapping_path, alias)
    open_spec = spec if not profile or "profile=" in spec else f"{spec}{'&' if '?' in spec else '?'}profile={profile}"
    reader = open_device(open_spec, alias)
    if on_ready is not None:  # the target and device are fine: ask for the move
        on_ready()
    event, raw_range = wait_for_control(reader, timeout_s, threshold, calibrate_s, say)
    written = write_binding(mapping_path, alias, spec, event.control, target, profile, raw_range, names)
    extra = f" (raw {raw_range[0]:g}..{raw_range[1]:g})" if raw_range else ""
    return f"bound {written} -> {target}{extra}"
