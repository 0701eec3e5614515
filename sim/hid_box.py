"""A simulated HID slider box: 8 x 10-bit sliders and 8 buttons behind a fake hidapi module.

`FakeHidBus` stands in for the hidapi module (`enumerate`, `device()` with open/open_path/read/
get_report_descriptor/close), so the real `devices.hid.HidReader` reads it through its
`hid_module` injection point. The box builds its reports from a real report descriptor.
"""
from __future__ import annotations

import collections
import threading

import numpy as np

from fas_control.devices.hid_descriptor import build_report, parse_descriptor

from .gestures import Flood, Garbage
from .scripts import BadReport, ScriptedBox

SIM_VID, SIM_PID = 0x16C0, 0x27D9  # V-USB shared VID:PID for generic HID devices

# Generic Desktop / Joystick, report id 1: X Y Z Rx Ry Rz Slider Dial as 10-bit values (0..1023),
# then 8 buttons, then one constant byte of padding: 1 + 10 + 1 + 1 = 13 bytes per report.
SLIDER_BOX_DESCRIPTOR = bytes([
    0x05, 0x01,        # Usage Page (Generic Desktop)
    0x09, 0x04,        # Usage (Joystick)
    0xA1, 0x01,        # Collection (Application)
    0x85, 0x01,        #   Report ID (1)
    0xA1, 0x00,        #   Collection (Physical)
    0x09, 0x30, 0x09, 0x31, 0x09, 0x32,  # Usage (X) (Y) (Z)
    0x09, 0x33, 0x09, 0x34, 0x09, 0x35,  # Usage (Rx) (Ry) (Rz)
    0x09, 0x36, 0x09, 0x37,              # Usage (Slider) (Dial)
    0x15, 0x00,        #     Logical Minimum (0)
    0x26, 0xFF, 0x03,  #     Logical Maximum (1023)
    0x75, 0x0A,        #     Report Size (10)
    0x95, 0x08,        #     Report Count (8)
    0x81, 0x02,        #     Input (Data, Variable, Absolute)
    0xC0,              #   End Collection
    0x05, 0x09,        #   Usage Page (Button)
    0x19, 0x01,        #   Usage Minimum (1)
    0x29, 0x08,        #   Usage Maximum (8)
    0x15, 0x00,        #   Logical Minimum (0)
    0x25, 0x01,        #   Logical Maximum (1)
    0x75, 0x01,        #   Report Size (1)
    0x95, 0x08,        #   Report Count (8)
    0x81, 0x02,        #   Input (Data, Variable, Absolute)
    0x75, 0x08,        #   Report Size (8)
    0x95, 0x01,        #   Report Count (1)
    0x81, 0x03,        #   Input (Constant): padding
    0xC0,              # End Collection
])
AXES = ("x", "y", "z", "rx", "ry", "rz", "slider", "dial")


class _Handle:
    """One open of the device: its report queue."""

    def __init__(self):
        self.reports: collections.deque = collections.deque(maxlen=4096)
        self.cond = threading.Condition()
        self.closed = False

    def wake(self) -> None:
        with self.cond:
            self.cond.notify_all()


class _FakeDevice:
    """What `hidapi.device()` returns, served by a FakeHidBus."""

    def __init__(self, bus: "FakeHidBus"):
        self._bus, self._box, self._handle = bus, None, None

    def open(self, vendor_id=0, product_id=0, serial_number=None):
        for info in self._bus.enumerate(vendor_id, product_id):
            if serial_number is None or info["serial_number"] == serial_number:
                return self.open_path(info["path"])
        raise OSError("open failed")

    def open_path(self, path):
        box = self._bus.box_at(path)
        if box is None:
            raise OSError("open failed")
        self._box, self._handle = box, box.attach()

    def _check(self):
        if self._box is None:
            raise ValueError("not open")
        if self._handle.closed or not self._box.plugged:
            raise OSError("read error")

    def read(self, max_length, timeout_ms=0):
        self._check()
        h = self._handle
        with h.cond:
            if not h.reports:
                h.cond.wait(timeout_ms / 1000.0 if timeout_ms > 0 else None)
            self._check()
            return list(h.reports.popleft()[:max_length]) if h.reports else []

    def get_report_descriptor(self, max_length=4096):
        self._check()
        return list(self._box.descriptor[:max_length])

    def get_product_string(self):
        return self._box.product if self._box else ""

    def get_manufacturer_string(self):
        return "fas-control sim" if self._box else ""

    def get_serial_number_string(self):
        return self._box.serial_number if self._box else ""

    def set_nonblocking(self, value):
        return 0

    def close(self):
        if self._box is not None:
            self._box.detach(self._handle)
        self._box = self._handle = None


class FakeHidBus:
    """A stand-in for the hidapi module: the boxes plugged into it are what `enumerate` finds."""

    def __init__(self):
        self.boxes: list[HidBox] = []

    def enumerate(self, vendor_id=0, product_id=0):
        return [b.info() for b in list(self.boxes) if b.plugged
                and vendor_id in (0, b.vid) and product_id in (0, b.pid)]

    def device(self):
        return _FakeDevice(self)

    def box_at(self, path):
        path = path.decode() if isinstance(path, bytes) else path
        return next((b for b in self.boxes if b.plugged and b.path == path), None)


class HidBox(ScriptedBox):
    """The slider box: sends one input report per tick (or only on change when `on_change`)."""

    axis_names = list(AXES)
    button_names = [f"button{i}" for i in range(1, 9)]

    def __init__(self, bus: FakeHidBus | None = None, script="idle", rate_hz: float = 125.0,
                 vid: int = SIM_VID, pid: int = SIM_PID, serial_number: str = "SIM0001",
                 descriptor: bytes = SLIDER_BOX_DESCRIPTOR):
        super().__init__(script, rate_hz)
        self.bus = bus or FakeHidBus()
        self.vid, self.pid, self.serial_number, self.descriptor = vid, pid, serial_number, descriptor
        self.product = "Sim HID slider box"
        self.layout = parse_descriptor(descriptor)
        self.report = next(iter(self.layout.reports.values()))
        self.handles: list[_Handle] = []
        self.generation = 0
        self.plugged = False
        self.bus.boxes.append(self)
        self.replug()

    @property
    def path(self) -> str:
        return f"sim-hid-{id(self):x}-{self.generation}"

    def info(self) -> dict:
        return {"path": self.path.encode(), "vendor_id": self.vid, "product_id": self.pid,
                "serial_number": self.serial_number, "release_number": 0x100,
                "manufacturer_string": "fas-control sim", "product_string": self.product,
                "usage_page": 0x01, "usage": 0x04, "interface_number": 0}

    def attach(self) -> _Handle:
        handle = _Handle()
        with self._lock:
            self.handles.append(handle)
        return handle

    def detach(self, handle: _Handle) -> None:
        with self._lock:
            handle.closed = True
            self.handles = [h for h in self.handles if h is not handle]
        handle.wake()

    def replug(self) -> None:
        """Plug in again: a new device path (like a new hidraw node), same VID:PID and serial."""
        with self._lock:
            if not self.plugged:
                self.generation += 1
                self.plugged = True

    def unplug(self) -> None:
        """Pull the cable: open handles fail on their next read."""
        with self._lock:
            self.plugged = False
            handles, self.handles = self.handles, []
        for h in handles:
            h.closed = True
            h.wake()

    def close(self) -> None:
        self.unplug()
        if self in self.bus.boxes:
            self.bus.boxes.remove(self)

    def send_report(self, data: bytes) -> None:
        """Deliver raw report bytes to every open handle."""
        if not self.plugged:
            return
        for h in list(self.handles):
            with h.cond:
                h.reports.append(bytes(data))
                h.cond.notify()

    def build(self, axes_raw, buttons) -> bytes:
        values = dict(zip(AXES, (int(v) for v in axes_raw)))
        values.update({f"button{i + 1}": int(bool(b)) for i, b in enumerate(buttons)})
        return build_report(self.report, values)

    def send_state(self, axes: np.ndarray, buttons: np.ndarray) -> None:
        self.send_report(self.build(np.rint(axes * 1023).astype(int), buttons))

    def fault(self, action) -> None:
        """Inject a fault: "unplug", "replug", Garbage, Flood, BadReport("length" | "id")."""
        if action == "unplug":
            self.unplug()
        elif action == "replug":
            self.replug()
        elif isinstance(action, Garbage):
            rng = np.random.default_rng(action.seed)
            self.send_report(rng.integers(0, 256, action.nbytes, dtype=np.uint8).tobytes())
        elif isinstance(action, BadReport) and action.what == "id":
            self.send_report(bytes([7]) + bytes(self.report.size - 1))
        elif isinstance(action, BadReport):
            self.send_report(self.build([512] * 8, [0] * 8)[:-3])
        elif isinstance(action, Flood):
            k = AXES.index(action.control) if action.control in AXES else 0
            for i in range(action.count):
                axes = [512] * 8
                axes[k] = i % 1024
                self.send_report(self.build(axes, [0] * 8))
