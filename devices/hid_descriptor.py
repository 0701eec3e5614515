"""HID report descriptors -> report layouts, and input reports -> ControlEvents (both pure).

The parser follows the HID 1.11 spec (section 6.2.2: short and long items, global state with
Push/Pop, local usages and usage ranges, extended 32-bit usages). The layout keeps only what we
read: variable (non-array) input fields of the Generic Desktop axes (X Y Z Rx Ry Rz Slider Dial
Wheel), Simulation rudder/throttle, the Consumer page's AC Pan (a mouse's horizontal wheel), and the
Button page.

Names are unique per report: `x`, `y`, a second `x` in the same report is `x2`, a second Button 1 in
another input item of the same report `button1_2`. When more than one report carries fields (composite
devices: two mice in one descriptor, a touchpad's touch and mouse reports) every name is qualified by its
report id, `r1.x`, `r2.button1`, so each field is reachable.
"""
from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, replace

from fas_control.events import ABS, BUTTON, REL, ControlEvent

GENERIC_DESKTOP, SIMULATION, BUTTON_PAGE, CONSUMER = 0x01, 0x02, 0x09, 0x0C
AXIS_NAMES = {
    (GENERIC_DESKTOP, 0x30): "x", (GENERIC_DESKTOP, 0x31): "y", (GENERIC_DESKTOP, 0x32): "z",
    (GENERIC_DESKTOP, 0x33): "rx", (GENERIC_DESKTOP, 0x34): "ry", (GENERIC_DESKTOP, 0x35): "rz",
    (GENERIC_DESKTOP, 0x36): "slider", (GENERIC_DESKTOP, 0x37): "dial", (GENERIC_DESKTOP, 0x38): "wheel",
    (SIMULATION, 0xBA): "rudder", (SIMULATION, 0xBB): "throttle", (CONSUMER, 0x238): "pan",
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


MAX_REPORT_BITS = 8 * 4096  # hidraw's own limit on a report is 4 KiB
MAX_USAGE_RANGE = 0x10000


class _Globals:
    """The global item state (copied by Push, restored by Pop)."""

    __slots__ = ("usage_page", "logical_min", "logical_max", "logical_max_unsigned", "report_size",
                 "report_count", "report_id")

    def __init__(self):
        self.usage_page, self.logical_min, self.logical_max, self.logical_max_unsigned = 0, 0, 0, 0
        self.report_size, self.report_count, self.report_id = 0, 0, None

    def copy(self) -> "_Globals":
        other = _Globals()
        for name in self.__slots__:
            setattr(other, name, getattr(self, name))
        return other


def _items(data: bytes):
    """Yield (byte offset, type, tag, size, unsigned value, signed value) for every short item."""
    i, n = 0, len(data)
    while i < n:
        prefix = data[i]
        if prefix == 0xFE:  # long item: [0xFE][data size][long tag][data]; none are defined, skip it
            if i + 2 >= n or i + 3 + data[i + 1] > n:
                raise DescriptorError(f"long item at byte {i} runs past the end")
            i += 3 + data[i + 1]
            continue
        size = (0, 1, 2, 4)[prefix & 3]
        if i + 1 + size > n:
            raise DescriptorError(f"item 0x{prefix:02x} at byte {i} runs past the end ({n} bytes)")
        raw = data[i + 1:i + 1 + size]
        yield i, (prefix >> 2) & 3, prefix >> 4, size, int.from_bytes(raw, "little"), \
            int.from_bytes(raw, "little", signed=True)
        i += 1 + size


def parse_descriptor(data: bytes) -> HidLayout:
    """Report descriptor bytes -> the layout of every input report; DescriptorError if malformed."""
    data = bytes(data)
    g, stack = _Globals(), []
    usages: list[int] = []
    usage_min: int | None = None
    depth = 0
    bits: dict = {}  # report id -> bits so far (the id byte included)
    fields: dict = {}
    seen: dict = {}  # report id -> Counter of names given so far

    def full_usage(size: int, value: int) -> int:
        return value if size == 4 else (g.usage_page << 16) | value

    for at, typ, tag, size, u, s in _items(data):
        if typ == 0:  # main
            if tag == 0x8:  # Input
                _add_input(g, u, usages, bits, fields, seen, at)
            elif tag == 0xA:  # Collection
                depth += 1
            elif tag == 0xC:  # End Collection
                depth -= 1
                if depth < 0:
                    raise DescriptorError(f"End Collection at byte {at} without a Collection")
            elif tag not in (0x9, 0xB):  # Output, Feature: not read
                raise DescriptorError(f"unknown main item tag 0x{tag:x} at byte {at}")
            usages, usage_min = [], None
        elif typ == 1:  # global
            if tag == 0x0:
                g.usage_page = u
            elif tag == 0x1:
                g.logical_min = s
            elif tag == 0x2:
                g.logical_max, g.logical_max_unsigned = s, u
            elif tag == 0x7:
                g.report_size = u
            elif tag == 0x8:
                if not 0 < u < 256:
                    raise DescriptorError(f"report id {u} at byte {at}: must be 1..255")
                g.report_id = u
            elif tag == 0x9:
                g.report_count = u
            elif tag == 0xA:  # Push
                stack.append(g.copy())
            elif tag == 0xB:  # Pop
                if not stack:
                    raise DescriptorError(f"Pop at byte {at} without a Push")
                g = stack.pop()
            elif tag > 0xB:
                raise DescriptorError(f"reserved global item tag 0x{tag:x} at byte {at}")
            # 0x3-0x6: physical range, unit exponent, unit: not needed to read values
        elif typ == 2:  # local
            if tag == 0x0:
                usages.append(full_usage(size, u))
            elif tag == 0x1:
                usage_min = full_usage(size, u)
            elif tag == 0x2:
                if usage_min is None:
                    raise DescriptorError(f"Usage Maximum at byte {at} without a Usage Minimum")
                usage_max = full_usage(size, u)
                if not 0 <= usage_max - usage_min < MAX_USAGE_RANGE:
                    raise DescriptorError(f"usage range at byte {at}: 0x{usage_min:x}..0x{usage_max:x}")
                usages.extend(range(usage_min, usage_max + 1))
                usage_min = None
            # designators, strings, delimiters: not needed
        else:
            raise DescriptorError(f"reserved item type at byte {at}")
    if sum(1 for found in fields.values() if found) > 1:  # composite: qualify every name by its report
        fields = {rid: [replace(f, control=f"r{rid}.{f.control}") for f in found] for rid, found in fields.items()}
    reports = {rid: HidReport(rid, (n + 7) // 8, tuple(fields[rid])) for rid, n in bits.items() if n > (8 if rid else 0)}
    if not reports:
        raise DescriptorError("HID report descriptor has no input reports")
    if None in reports and len(reports) > 1:
        raise DescriptorError("input items both with and without a report id")
    return HidLayout(reports)


def _add_input(g: _Globals, flags: int, usages: list[int], bits: dict, fields: dict, seen: dict, at: int):
    """One Input main item: advance its report's bit count and record the fields we read."""
    rid = g.report_id
    start = bits.setdefault(rid, 8 if rid is not None else 0)
    fields.setdefault(rid, [])
    total = g.report_size * g.report_count
    if start + total > MAX_REPORT_BITS:
        raise DescriptorError(f"input report {rid} longer than {MAX_REPORT_BITS // 8} bytes (item at byte {at})")
    bits[rid] = start + total
    if flags & 0x01 or not flags & 0x02 or not usages or not 0 < g.report_size <= 32:
        return  # constant (padding), array, no usage, or wider than we read
    lo = g.logical_min
    hi = g.logical_max if lo < 0 or g.logical_max >= 0 else g.logical_max_unsigned  # Linux reads it so too
    names = seen.setdefault(rid, Counter())
    for k in range(g.report_count):
        usage = usages[min(k, len(usages) - 1)]  # the last usage repeats for the remaining fields
        repeat = k >= len(usages)
        field = _field(usage, flags, start + k * g.report_size, g.report_size, lo, hi, names, repeat)
        if field is not None:
            fields[rid].append(field)


def _field(usage: int, flags: int, offset: int, size: int, lo: int, hi: int, seen: Counter,
           repeat: bool = False) -> HidField | None:
    """One variable input field -> HidField, or None for usages we do not read. `seen` counts the names
    given in this report; `repeat` marks the last usage repeated for the item's remaining fields."""
    page, number = usage >> 16, usage & 0xFFFF
    if page == BUTTON_PAGE and number > 0:
        base, kind = f"button{number}", BUTTON
        if repeat:
            return None  # a repeated last usage (fewer usages than fields): one button, once
        seen[base] += 1
        name = base if seen[base] == 1 else f"{base}_{seen[base]}"
    elif (page, number) in AXIS_NAMES:
        base = AXIS_NAMES[(page, number)]
        seen[base] += 1
        name = base if seen[base] == 1 else f"{base}{seen[base]}"
        kind = REL if flags & _RELATIVE else ABS
    else:
        return None
    if hi <= lo:
        return None
    return HidField(name, kind, offset, size, lo, hi, bool(flags & _NULL_STATE))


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
