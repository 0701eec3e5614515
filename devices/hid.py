"""HID inputs through hidapi: `hid:VID:PID[:SERIAL][?profile=NAME]`.

The device's report descriptor says where every axis and button sits in its reports, so no
device needs code of its own. On Linux the `hidraw` module of PyPI hidapi is preferred.
The device is found by VID:PID[:serial] (never by enumeration index), also after a replug.
"""
from __future__ import annotations

import glob
import os
import threading
import time

from fas_control.errors import FasError

from .base import DeviceReader, register_scheme
from .hid_descriptor import DescriptorError, HidReportDecoder, parse_descriptor
from .protocols import Backoff, ReaderSupport
from .serial import load_profile_or_fail

READ_SIZE = 1024  # bytes asked of each read: larger than any report, so over-long ones show as such


def default_hid_module():
    """hidapi's `hidraw` module (Linux), else its `hid` module; ImportError when neither."""
    try:
        import hidraw

        return hidraw
    except ImportError:
        import hid

        if not hasattr(hid, "device"):
            raise ImportError("the installed `hid` module is not hidapi's (pip install hidapi)")
        return hid


def backend_problem(hid_module=None) -> str | None:
    """Why HID input is unavailable, or None."""
    try:
        module = hid_module or default_hid_module()
    except ImportError as exc:
        return f"hidapi not installed ({exc})"
    if hid_module is None and getattr(module, "__name__", "") == "hidraw":
        nodes = glob.glob("/dev/hidraw*")
        if nodes and not any(os.access(n, os.R_OK | os.W_OK) for n in nodes):
            return f"no permission on {', '.join(sorted(nodes))} (udev rule: see docs/devices.md)"
    return None


def _text(value) -> str:
    return value.decode(errors="replace") if isinstance(value, bytes) else str(value or "")


def list_devices(hid_module=None) -> list[str]:
    """One line per HID device: its spec, name, and the axes/buttons its descriptor declares."""
    module = hid_module or default_hid_module()
    lines = []
    for info in module.enumerate(0, 0):
        sn = _text(info.get("serial_number"))
        spec = f"hid:{info['vendor_id']:04x}:{info['product_id']:04x}" + (f":{sn}" if sn else "")
        name = " ".join(p for p in (_text(info.get("manufacturer_string")), _text(info.get("product_string"))) if p)
        lines.append(f"{spec}  {name or '(no name)'}  [{_describe(module, info)}]  {_text(info.get('path'))}")
    return lines


def _describe(module, info) -> str:
    dev = module.device()
    try:
        dev.open_path(info["path"])
        return parse_descriptor(bytes(dev.get_report_descriptor())).describe()
    except (OSError, ValueError, DescriptorError, AttributeError) as exc:
        return f"cannot read descriptor: {exc}"
    finally:
        try:
            dev.close()
        except Exception:
            pass


def parse_hid_target(spec: str, target: str):
    """`16c0:05dc[:SERIAL]` -> (vid, pid, serial or None)."""
    parts = target.split(":", 2)
    try:
        if len(parts) < 2:
            raise ValueError
        return int(parts[0], 16), int(parts[1], 16), (parts[2] if len(parts) == 3 and parts[2] else None)
    except ValueError:
        raise FasError(f"device spec {spec!r}: expected hid:VID:PID[:SERIAL] with hex ids, got {target!r}") from None


class HidReader(ReaderSupport, DeviceReader):
    """Reads input reports of one HID device and decodes them with its own descriptor."""

    def __init__(self, spec: str, alias: str | None, vid: int, pid: int, serial_number: str | None = None,
                 profile=None, hid_module=None, read_timeout_ms: int = 50):
        super().__init__(spec, alias)
        self._init_support()
        self.vid, self.pid, self.serial_number = vid, pid, serial_number
        self.read_timeout_ms = read_timeout_ms
        self.hid_module = hid_module
        self.layout = None
        self.connects = 0
        ranges = {c.id: getattr(c, "range", None) for c in profile.controls.values()} if profile else {}
        self._bipolar = frozenset(k for k, v in ranges.items() if v == "bipolar")
        self._unipolar = frozenset(k for k, v in ranges.items() if v == "unipolar")

    def _where(self) -> str:
        return f"{self.vid:04x}:{self.pid:04x}" + (f":{self.serial_number}" if self.serial_number else "")

    def _candidates(self, module) -> list:
        """Enumerated interfaces with our VID:PID (and serial number, when given)."""
        try:
            found = module.enumerate(self.vid, self.pid)
        except OSError:
            return []
        return [info for info in found
                if self.serial_number is None or _text(info.get("serial_number")) == self.serial_number]

    def _open(self, module):
        """(device, info, layout) of the first interface whose descriptor has axes or buttons."""
        problems = []
        for info in self._candidates(module):
            dev = module.device()
            try:
                dev.open_path(info["path"])
                layout = parse_descriptor(bytes(dev.get_report_descriptor()))
            except (OSError, ValueError) as exc:  # DescriptorError is a ValueError
                _close(dev)
                problems.append(str(exc))
                continue
            if layout.controls():
                return dev, info, layout
            _close(dev)
            problems.append("no axes or buttons in its descriptor")
        raise LookupError("; ".join(problems) or "not present")

    def _lost(self, detail: str) -> None:
        self._set_state("lost" if self.connects else "retrying", f"{self._where()}: {detail}")

    def _run(self, stop: threading.Event) -> None:
        try:
            module = self.hid_module or default_hid_module()
        except ImportError as exc:
            self._set_state("lost", f"hidapi not installed ({exc})")
            return
        backoff = Backoff()
        while not stop.is_set():
            try:
                dev, info, self.layout = self._open(module)
            except LookupError as exc:
                self._lost(str(exc.args[0]))
                stop.wait(backoff.next())
                continue
            decoder = HidReportDecoder(self.alias, self.layout, self._bipolar, self._unipolar, on_bad=self._on_bad)
            self.connects += 1
            backoff.reset()
            self._set_state("connected", f"{self._where()} {_text(info.get('path'))}")
            try:
                self._read_loop(dev, decoder, stop)
            except (OSError, ValueError) as exc:
                self._set_state("lost", f"{self._where()}: {exc}")
            finally:
                _close(dev)

    def _read_loop(self, dev, decoder: HidReportDecoder, stop: threading.Event) -> None:
        feed, deliver, timeout = decoder.feed, self._deliver, self.read_timeout_ms
        while not stop.is_set():
            data = dev.read(READ_SIZE, timeout)
            t_ns = time.monotonic_ns()
            if data:
                for event in feed(bytes(data), t_ns):
                    deliver(event)


def _close(dev) -> None:
    try:
        dev.close()
    except Exception:
        pass


def open_hid(target: str, options: dict, spec: str = "", alias: str | None = None, hid_module=None) -> HidReader:
    """The `hid:` scheme factory."""
    profile = load_profile_or_fail(options["profile"], "hid") if options.get("profile") else None
    if not target and profile is not None and profile.match:
        target = profile.match
    vid, pid, serial_number = parse_hid_target(spec, target)
    return HidReader(spec, alias, vid, pid, serial_number, profile=profile, hid_module=hid_module)


register_scheme("hid", open_hid)
