"""HID report descriptors -> report layouts (parsed by hid-tools), and input reports -> ControlEvents.

The layout keeps only what we read: variable (non-array) input fields of the Generic Desktop axes
(X Y Z Rx Ry Rz Slider Dial Wheel), Simulation throttle/rudder, and the Button page.
"""
from __future__ import annotations

import logging
from collections import Counter
from dataclasses import dataclass

from fas_control.events import ABS, BUTTON, REL, ControlEvent

GENERIC_DESKTOP, SIMULATION, BUTTON_PAGE = 0x01, 0x02, 0x09
AXIS_NAMES = {
    (GENERIC_DESKTOP, 0x30): "x", (GENERIC_DESKTOP, 0x31): "y", (GENERIC_DESKTOP, 0x32): "z",
    (GENERIC_DESKTOP, 0x33): "rx", (GENERIC_DESKTOP, 0x34): "ry", (GENERIC_DESKTOP, 0x35): "rz",
    (GENERIC_DESKTOP, 0x36): "slider", (GENERIC_DESKTOP, 0x37): "dial", (GENERIC_DESKTOP, 0x38): "wheel",
    (SIMULATION, 0xBA): "rudder", (SIMULATION, 0xBB): "throttle",
}
_RELATIVE, _NULL_STATE = 0x04, 0x40  # main-item flag bits


class DescriptorError(ValueError):
    """The report descriptor could not be parsed."""


@dataclass(frozen=True)
class HidField:
    """One control in an input report: where its bits are and how to read them."""

    control: str
    kind: str  # abs | rel | button
    bit_offset: int  # from the start of the report as read (report id byte included)
    bit_size: int
    logical_min: int
    logical_max: int
    has_null_state: bool = False

    @property
    def signed(self) -> bool:
        return self.logical_min < 0


@dataclass(frozen=True)
class HidReport:
    report_id: int | None  # None: the device does not number its reports
    size: int  # bytes as read, report id byte included
    fields: tuple[HidField, ...]


@dataclass(frozen=True)
class HidLayout:
    reports: dict  # report id (or None) -> HidReport

    @property
    def numbered(self) -> bool:
        return None not in self.reports

    @property
    def max_report_size(self) -> int:
        return max((r.size for r in self.reports.values()), default=0)

    def controls(self) -> list[HidField]:
        return [f for r in self.reports.values() for f in r.fields]

    def describe(self) -> str:
        """One line: the controls and their logical ranges, e.g. `x 0..1023, button1`."""
        parts = [f.control if f.kind == BUTTON else f"{f.control} {f.logical_min}..{f.logical_max}"
                 + (" rel" if f.kind == REL else "") for f in self.controls()]
        return ", ".join(parts) or "no axes or buttons"


def parse_descriptor(data: bytes) -> HidLayout:
    """Report descriptor bytes -> the layout of every input report; DescriptorError if malformed."""
    import hidtools.hid

    logging.getLogger("hidtools").setLevel(logging.ERROR)
    try:
        rdesc = hidtools.hid.ReportDescriptor.from_bytes(bytes(data))
        hid_reports = list(rdesc.input_reports.values())
        seen: Counter = Counter()
        reports = {}
        for rep in hid_reports:
            fields = []
            for f in rep.fields:
                field = _field(f, seen)
                if field is not None:
                    fields.append(field)
            rid = rep.report_ID if rep.report_ID >= 0 else None
            reports[rid] = HidReport(rid, int(rep.size), tuple(fields))
    except DescriptorError:
        raise
    except Exception as exc:  # hid-tools raises many kinds on malformed input
        raise DescriptorError(f"bad HID report descriptor ({type(exc).__name__}: {exc})") from None
    if not reports:
        raise DescriptorError("HID report descriptor has no input reports")
    return HidLayout(reports)


def _field(f, seen: Counter) -> HidField | None:
    """A hid-tools field -> our HidField, or None for constants, arrays and usages we do not read."""
    if f.is_const or f.is_array or f.count != 1 or not 0 < f.size <= 32:
        return None
    page, usage = f.usage >> 16, f.usage & 0xFFFF
    flags = int(f.type)
    if page == BUTTON_PAGE and usage > 0:
        name, kind = f"button{usage}", BUTTON
    elif (page, usage) in AXIS_NAMES:
        base = AXIS_NAMES[(page, usage)]
        seen[base] += 1
        name = base if seen[base] == 1 else f"{base}{seen[base]}"
        kind = REL if flags & _RELATIVE else ABS
    else:
        return None
    lo, hi = int(f.logical_min), int(f.logical_max)
    if hi <= lo:
        return None
    return HidField(name, kind, int(f.start), int(f.size), lo, hi, bool(flags & _NULL_STATE))


def build_report(report: HidReport, values: dict[str, int]) -> bytes:
    """Pack logical values into report bytes (the inverse of decoding; used by the simulated box)."""
    bits = 0
    for f in report.fields:
        v = int(values.get(f.control, 0))
        bits |= (v & ((1 << f.bit_size) - 1)) << f.bit_offset
    if report.report_id is not None:
        bits = (bits & ~0xFF) | report.report_id
    return bits.to_bytes(report.size, "little")


class HidReportDecoder:
    """Input reports -> ControlEvents on change; bad reports are counted in `counters`.

    `bipolar`/`unipolar` override the range of named axes (by default an axis is -1..1
    when its logical minimum is negative, else 0..1).
    """

    def __init__(self, device: str, layout: HidLayout, bipolar=frozenset(), unipolar=frozenset(), on_bad=None):
        self.device, self.layout = device, layout
        self.counters: Counter = Counter()
        self._on_bad = on_bad
        self._last: dict[str, int] = {}
        self._plans = {rid: self._plan(rep, bipolar, unipolar) for rid, rep in layout.reports.items()}

    @staticmethod
    def _plan(rep: HidReport, bipolar, unipolar):
        plan = []
        for f in rep.fields:
            is_bipolar = f.control in bipolar or (f.signed and f.control not in unipolar)
            plan.append((f, (1 << f.bit_size) - 1, 1 << (f.bit_size - 1), is_bipolar,
                         float(f.logical_max - f.logical_min)))
        return rep.size, plan

    def _bad(self, kind: str, detail: str, n: int = 1) -> None:
        self.counters[kind] += n
        if self._on_bad is not None:
            self._on_bad(kind, detail, n)

    def reset(self) -> None:
        self._last.clear()

    def feed(self, report: bytes, t_ns: int) -> list[ControlEvent]:
        """One input report as read (report id byte first when numbered) -> events for what changed."""
        if not report:
            return []
        rid = report[0] if self.layout.numbered else None
        entry = self._plans.get(rid)
        if entry is None:
            self._bad("unknown_report_id", f"report id {rid} not in the descriptor")
            return []
        size, plan = entry
        if len(report) != size:
            self._bad("bad_report_length", f"report {rid}: {len(report)} bytes, {size} expected")
            return []
        bits = int.from_bytes(report, "little")
        out: list[ControlEvent] = []
        last = self._last
        for f, mask, sign_bit, is_bipolar, span in plan:
            v = (bits >> f.bit_offset) & mask
            if f.signed and v & sign_bit:
                v -= mask + 1
            if v < f.logical_min or v > f.logical_max:
                if not f.has_null_state:
                    self._bad("out_of_range", f"{f.control}={v} outside {f.logical_min}..{f.logical_max}")
                continue
            if f.kind == REL:
                if v:
                    out.append(ControlEvent(t_ns, self.device, f.control, v, float(v), REL))
                continue
            if last.get(f.control) == v:
                continue
            last[f.control] = v
            if f.kind == BUTTON:
                out.append(ControlEvent(t_ns, self.device, f.control, v, 1.0 if v else 0.0, BUTTON))
            else:
                x = (v - f.logical_min) / span
                out.append(ControlEvent(t_ns, self.device, f.control, v, 2.0 * x - 1.0 if is_bipolar else x, ABS))
        return out
