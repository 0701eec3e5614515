"""MIDI input: `midi:PORT_SUBSTRING[?profile=..&channel=..&api=jack|alsa|inproc&cc14=..&nrpn=..&pb=..]`.

Ports are opened through python-rtmidi (the backend mido uses) so that the arrival time is taken in the
rtmidi callback; `inproc` is an in-process bus for the simulated box (sim/midi_box.py). The decoder
(`MidiDecoder`) is a pure state machine, bytes -> ControlEvent, that the reader and the fuzz tests share.
Control ids and the decoding rules are described in docs/midi.md.
"""
from __future__ import annotations

import logging
import os
import sys
import threading
import time
from dataclasses import dataclass
from typing import Callable, Iterable

import mido
import mido.ports

from fas_control.errors import FasError
from fas_control.events import ABS, BUTTON, REL, ControlEvent

from .base import DeviceReader, register_scheme
from .profiles import MIDI_ID, Profile, load_profile

log = logging.getLogger("fas_control.devices")

# ------------------------------------------------------------------------------------------------
# Relative encoders
# ------------------------------------------------------------------------------------------------
ENCODINGS = ("twos_complement", "binary_offset", "sign_magnitude")


def decode_relative(raw: int, encoding: str) -> int:
    """A relative encoder's 7-bit CC value -> signed step count."""
    if encoding == "twos_complement":  # 1..63 up, 127..65 = -1..-63, 64 = -64
        return raw - 128 if raw >= 64 else raw
    if encoding == "binary_offset":  # 64 = no change, 65 = +1, 63 = -1
        return raw - 64
    if encoding == "sign_magnitude":  # bit 6 is the sign: 1..63 up, 65..127 = -1..-63
        return -(raw & 0x3F) if raw & 0x40 else raw
    raise ValueError(f"unknown relative encoding {encoding!r} (one of {', '.join(ENCODINGS)})")


def encode_relative(steps: int, encoding: str) -> int:
    """Signed step count (clipped to what one message carries) -> 7-bit CC value."""
    if encoding == "twos_complement":
        return max(-64, min(63, steps)) & 0x7F
    if encoding == "binary_offset":
        return max(-64, min(63, steps)) + 64
    if encoding == "sign_magnitude":
        steps = max(-63, min(63, steps))
        return (0x40 | -steps) if steps < 0 else steps
    raise ValueError(f"unknown relative encoding {encoding!r} (one of {', '.join(ENCODINGS)})")


def bipolar(raw: int, bits: int) -> float:
    """An n-bit value around its centre -> -1..1 (centre 0, ends exactly -1 and +1)."""
    centre = 1 << (bits - 1)
    return (raw - centre) / (centre if raw < centre else centre - 1)


# ------------------------------------------------------------------------------------------------
# Byte stream framing (running status, accounting of bad input)
# ------------------------------------------------------------------------------------------------
# data bytes per channel-voice status nibble
_DATA_LEN = {0x8: 2, 0x9: 2, 0xA: 2, 0xB: 2, 0xC: 1, 0xD: 1, 0xE: 2}
_SYSTEM_COMMON_LEN = {0xF1: 1, 0xF2: 2, 0xF3: 1, 0xF6: 0}
MAX_SYSEX = 65536  # longer sysex is counted "overlong" (its bytes are skipped either way)


class _Framer:
    """Splits a raw MIDI byte stream into complete channel messages.

    mido 1.3's Parser drops running status and swallows bad bytes silently; this keeps running status
    (cleared by system common, kept across realtime) and counts what it skips. Pure state, no I/O.
    """

    __slots__ = ("running", "msg", "need", "in_sysex", "sysex_len")

    def __init__(self):
        self.reset()

    def reset(self) -> None:
        self.running, self.msg, self.need, self.in_sysex, self.sysex_len = 0, [], 0, False, 0

    def feed(self, data: Iterable[int], out: list, problems: dict) -> None:
        """Append complete channel messages (lists of ints, status first) to `out`."""
        for byte in data:
            if byte >= 0xF8:  # realtime: allowed anywhere, never breaks a message
                if byte in (0xF9, 0xFD):
                    problems["garbage"] = problems.get("garbage", 0) + 1
                continue
            if byte >= 0x80:
                self._status(byte, problems)
            elif self.in_sysex:
                self.sysex_len += 1
                if self.sysex_len == MAX_SYSEX + 1:
                    problems["overlong"] = problems.get("overlong", 0) + 1
            elif self.msg:
                self.msg.append(byte)
                if len(self.msg) > self.need:
                    if self.msg[0] < 0xF0:
                        out.append(self.msg)
                    self.msg = []
            elif self.running:
                if self.need == 1:
                    out.append([self.running, byte])
                else:
                    self.msg = [self.running, byte]
            else:
                problems["garbage"] = problems.get("garbage", 0) + 1

    def _status(self, byte: int, problems: dict) -> None:
        if self.in_sysex:
            self.in_sysex = False
            problems["sysex"] = problems.get("sysex", 0) + 1
            if byte == 0xF7:
                return
            problems["truncated"] = problems.get("truncated", 0) + 1  # sysex cut short by a new status
        elif self.msg:
            problems["truncated"] = problems.get("truncated", 0) + 1
            self.msg = []
        if byte < 0xF0:
            self.running, self.need, self.msg = byte, _DATA_LEN[byte >> 4], [byte]
            return
        self.running = 0
        if byte == 0xF0:
            self.in_sysex, self.sysex_len = True, 0
        elif byte in _SYSTEM_COMMON_LEN:
            self.need = _SYSTEM_COMMON_LEN[byte]
            self.msg = [byte] if self.need else []
        else:  # 0xF4, 0xF5 undefined, 0xF7 without a sysex
            problems["garbage"] = problems.get("garbage", 0) + 1


# ------------------------------------------------------------------------------------------------
# The decoder
# ------------------------------------------------------------------------------------------------
_MSB, _LSB = 1, 2


class _Pair14:
    """One 14-bit value sent as MSB + LSB (14-bit CC or NRPN data entry), in either order.

    A new MSB resets the LSB (MIDI 1.0), except when it completes a pair that the device sends
    LSB first (learned when a pair after a pause starts with the LSB). Until an LSB has been seen the
    value is read as 7-bit (msb / 127).
    """

    __slots__ = ("msb", "lsb", "lsb_seen", "last_part", "last_t", "lsb_lead", "lsb_first")

    def __init__(self):
        self.msb = self.lsb = 0
        self.lsb_seen = self.lsb_lead = self.lsb_first = False
        self.last_part, self.last_t = 0, 0

    def feed(self, part: int, value: int, t_ns: int, window_ns: int) -> tuple[int, float]:
        """Take one half; return (raw 14-bit, normalised 0..1)."""
        gap = self.last_part == 0 or t_ns - self.last_t > window_ns
        if part == _MSB:
            after_lsb = not gap and self.last_part == _LSB
            if gap:
                self.lsb_first = False
            elif after_lsb and self.lsb_lead:
                self.lsb_first = True
            if not (after_lsb and self.lsb_first):
                self.lsb = 0
            self.msb = value
            self.lsb_lead = False
        else:
            self.lsb_lead = gap
            self.lsb, self.lsb_seen = value, True
        self.last_part, self.last_t = part, t_ns
        raw = self.msb << 7 | self.lsb
        return raw, (raw / 16383.0 if self.lsb_seen else self.msb / 127.0)


@dataclass
class _ParamSelect:
    """A channel's selected (N)RPN parameter."""

    kind: str | None = None  # "nrpn" | "rpn" | None
    msb: int = 0
    lsb: int = 0


class MidiDecoder:
    """MIDI bytes or messages -> ControlEvent: a pure state machine (no ports, no clocks).

    profile: names which CCs are buttons / relative encoders / 14-bit, and pitch-bend ranges.
    channel: 1-16 to read only that channel. cc14: "auto" (learn MSB/LSB pairs seen back to back),
    "off", or MSB CC numbers (0-31) that are 14-bit on every channel. nrpn: "auto" | "off".
    pb: "bipolar" (-1..1) or "unipolar" (0..1) for pitch bend the profile does not name.
    pair_window_ns: two halves of a 14-bit value closer than this are one pair (10 ms: more than a
    JACK period, so a pair split across two periods still counts).
    Bad input is counted in `problems` (kind -> count), which `take_problems()` drains.
    """

    PAIRS_TO_LEARN = 3  # back-to-back MSB/LSB pairs before an unlisted CC pair is read as 14-bit

    def __init__(self, device: str = "midi", profile: Profile | None = None, channel: int | None = None,
                 cc14: str | Iterable[int] = "auto", nrpn: str = "auto", pb: str = "bipolar",
                 pair_window_ns: int = 10_000_000):
        self.device, self.channel = device, channel
        self.pair_window_ns = pair_window_ns
        self.nrpn = nrpn != "off"
        self.pb_unipolar = pb == "unipolar"
        self.problems: dict[str, int] = {}
        self._framer = _Framer()
        self._cc_specs: dict[tuple[int, int], object] = {}   # (ch, cc) -> ControlSpec for 7-bit CCs
        self._note_specs: dict[tuple[int, int], object] = {}
        self._pb_specs: dict[int, object] = {}
        self._claimed: set[tuple[int, int]] = set()          # CCs a profile names: never auto-paired
        self._pairs: dict[tuple[int, int], _Pair14] = {}     # (ch, msb cc) -> 14-bit state
        self._cc14_all: set[int] = set()
        self._auto14 = cc14 == "auto"
        self._pair_counts: dict[tuple[int, int], int] = {}
        self._last_cc: dict[int, tuple[int, int, int]] = {}  # ch -> (cc, value, t_ns)
        self._select: dict[int, _ParamSelect] = {}
        self._data: dict[tuple[int, str, int], _Pair14] = {}
        self._bipolar: set[str] = set()                      # 14-bit / (N)RPN ids a profile makes -1..1
        if not isinstance(cc14, str):
            self._cc14_all = {int(n) for n in cc14}
        if profile is not None:
            self._load_profile(profile)

    def _load_profile(self, profile: Profile) -> None:
        for spec in profile.controls.values():
            m = MIDI_ID.match(spec.id)
            if not m:
                continue
            ch = int(m["ch"])
            if spec.range == "bipolar" and (m["cc14"] or m["nrpn"]):
                self._bipolar.add(spec.id)
            if m["cc"]:
                self._cc_specs[(ch, int(m["ccn"]))] = spec
                self._claimed.add((ch, int(m["ccn"])))
            elif m["cc14"]:
                n = int(m["cc14"])
                self._pairs.setdefault((ch, n), _Pair14())
                self._claimed.update({(ch, n), (ch, n + 32)})
            elif m["note"]:
                self._note_specs[(ch, int(m["note"]))] = spec
            elif m["pb"]:
                self._pb_specs[ch] = spec

    # --- input -----------------------------------------------------------------------------------
    def feed_bytes(self, data: Iterable[int], t_ns: int) -> list[ControlEvent]:
        """Decode a chunk of a raw byte stream (any chunking, running status allowed)."""
        messages: list = []
        self._framer.feed(data, messages, self.problems)
        out: list[ControlEvent] = []
        for msg in messages:
            self._channel_message(msg[0], msg[1], msg[2] if len(msg) > 2 else 0, t_ns, out)
        return out

    def feed_message(self, msg: mido.Message, t_ns: int) -> list[ControlEvent]:
        """Decode one mido message."""
        if msg.type == "sysex":
            self.problems["sysex"] = self.problems.get("sysex", 0) + 1
            return []
        if msg.is_realtime or not hasattr(msg, "channel"):
            return []
        data = msg.bytes()
        out: list[ControlEvent] = []
        self._channel_message(data[0], data[1], data[2] if len(data) > 2 else 0, t_ns, out)
        return out

    def reset_stream(self) -> None:
        """Forget a half-received message (after the port was reopened)."""
        self._framer.reset()

    def take_problems(self) -> dict[str, int]:
        """Bad-input counts since the last call."""
        problems, self.problems = self.problems, {}
        return problems

    # --- decoding --------------------------------------------------------------------------------
    def _channel_message(self, status: int, d1: int, d2: int, t_ns: int, out: list) -> None:
        ch = (status & 0x0F) + 1
        if self.channel is not None and ch != self.channel:
            return
        kind = status & 0xF0
        if kind == 0xB0:
            self._cc(ch, d1, d2, t_ns, out)
        elif kind == 0x90 or kind == 0x80:
            velocity = d2 if kind == 0x90 else 0
            spec = self._note_specs.get((ch, d1))
            control = f"ch{ch}.note{d1}"
            if spec is not None and spec.kind == ABS:
                out.append(ControlEvent(t_ns, self.device, control, d2, velocity / 127.0, ABS))
            else:
                out.append(ControlEvent(t_ns, self.device, control, d2, 1.0 if velocity else 0.0, BUTTON))
        elif kind == 0xE0:
            raw = d1 | d2 << 7
            spec = self._pb_specs.get(ch)
            unipolar = spec.range == "unipolar" if spec is not None and spec.range else self.pb_unipolar
            value = raw / 16383.0 if unipolar else bipolar(raw, 14)
            out.append(ControlEvent(t_ns, self.device, f"ch{ch}.pb", raw, value, ABS))

    def _cc(self, ch: int, n: int, v: int, t_ns: int, out: list) -> None:
        previous = None
        if self._auto14:  # for learning pairs: which CC came just before this one on the channel
            previous = self._last_cc.get(ch)
            self._last_cc[ch] = (n, v, t_ns)
        spec = self._cc_specs.get((ch, n))
        if spec is not None:
            self._profile_cc(spec, ch, n, v, t_ns, out)
            return
        if self.nrpn and n in (99, 98, 101, 100):
            self._select_param(ch, n, v)
            return
        if self.nrpn and (n == 6 or n == 38):
            select = self._select.get(ch)
            if select is not None and select.kind is not None:
                param = select.msb << 7 | select.lsb
                pair = self._data.get((ch, select.kind, param))
                if pair is None:
                    pair = self._data[(ch, select.kind, param)] = _Pair14()
                raw, value = pair.feed(_MSB if n == 6 else _LSB, v, t_ns, self.pair_window_ns)
                control = f"ch{ch}.{select.kind}{param}"
                if control in self._bipolar:
                    value = bipolar(raw, 14) if pair.lsb_seen else bipolar(pair.msb, 7)
                out.append(ControlEvent(t_ns, self.device, control, raw, value, ABS))
                return
        if n < 64:
            base, part = (n, _MSB) if n < 32 else (n - 32, _LSB)
            pair = self._pairs.get((ch, base))
            if pair is None and base in self._cc14_all:
                pair = self._pairs[(ch, base)] = _Pair14()
            if pair is None and previous is not None:
                pair = self._learn_pair(ch, n, base, t_ns, previous)
            if pair is not None:
                raw, value = pair.feed(part, v, t_ns, self.pair_window_ns)
                control = f"ch{ch}.cc14:{base}"
                if control in self._bipolar:
                    value = bipolar(raw, 14) if pair.lsb_seen else bipolar(pair.msb, 7)
                out.append(ControlEvent(t_ns, self.device, control, raw, value, ABS))
                return
        out.append(ControlEvent(t_ns, self.device, f"ch{ch}.cc{n}", v, v / 127.0, ABS))

    def _profile_cc(self, spec, ch: int, n: int, v: int, t_ns: int, out: list) -> None:
        control = f"ch{ch}.cc{n}"
        if spec.kind == BUTTON:
            out.append(ControlEvent(t_ns, self.device, control, v, 1.0 if v >= 64 else 0.0, BUTTON))
        elif spec.kind == REL:
            steps = decode_relative(v, spec.encoding or "twos_complement")
            out.append(ControlEvent(t_ns, self.device, control, v, float(steps), REL))
        else:
            value = bipolar(v, 7) if spec.range == "bipolar" else v / 127.0
            out.append(ControlEvent(t_ns, self.device, control, v, value, ABS))

    def _learn_pair(self, ch: int, n: int, base: int, t_ns: int, previous) -> _Pair14 | None:
        """Count MSB/LSB pairs sent back to back; after PAIRS_TO_LEARN the CC pair is 14-bit."""
        if (ch, base) in self._claimed or (ch, base + 32) in self._claimed:
            return None
        last_n, last_v, last_t = previous
        if last_n != (base + 32 if n == base else base) or t_ns - last_t > self.pair_window_ns:
            return None
        count = self._pair_counts.get((ch, base), 0) + 1
        self._pair_counts[(ch, base)] = count
        if count < self.PAIRS_TO_LEARN:
            return None
        pair = self._pairs[(ch, base)] = _Pair14()
        first = _MSB if last_n == base else _LSB
        pair.feed(first, last_v, last_t, self.pair_window_ns)  # replay the first half; caller feeds this one
        return pair

    def _select_param(self, ch: int, n: int, v: int) -> None:
        select = self._select.get(ch)
        if select is None:
            select = self._select[ch] = _ParamSelect()
        kind = "nrpn" if n in (99, 98) else "rpn"
        if select.kind != kind:
            select.kind, select.msb, select.lsb = kind, 0, 0
        if n in (99, 101):
            select.msb = v
        else:
            select.lsb = v
        if select.msb == 127 and select.lsb == 127:  # the null parameter: deselect
            select.kind, select.msb, select.lsb = None, 0, 0


# ------------------------------------------------------------------------------------------------
# The in-process bus (the simulated box's fast transport)
# ------------------------------------------------------------------------------------------------
class InprocOutput(mido.ports.BaseOutput):
    """An in-process MIDI output port; readers with api=inproc find it by name on `INPROC`."""

    def _open(self, hub: "InprocHub | None" = None, **kwargs):
        self._hub = hub or INPROC
        self._subscribers: list[Callable[[list[int], int], None]] = []
        self._sub_lock = threading.Lock()
        self._hub._add(self)

    def _send(self, msg: mido.Message) -> None:
        self.send_bytes(msg.bytes())

    def send_bytes(self, data: Iterable[int]) -> None:
        """Deliver raw bytes (which may be garbage) to every reader; the arrival time is taken here."""
        data = list(data)
        with self._sub_lock:
            subscribers = list(self._subscribers)
        for callback in subscribers:
            callback(data, time.monotonic_ns())

    def _close(self):
        self._hub._remove(self)
        with self._sub_lock:
            self._subscribers.clear()


class InprocHub:
    """Named in-process ports, the way a MIDI stack lists its ports."""

    def __init__(self):
        self._lock = threading.Lock()
        self._ports: dict[str, InprocOutput] = {}

    def _add(self, port: InprocOutput) -> None:
        with self._lock:
            if port.name in self._ports:
                raise OSError(f"in-process MIDI port {port.name!r} already exists")
            self._ports[port.name] = port

    def _remove(self, port: InprocOutput) -> None:
        with self._lock:
            if self._ports.get(port.name) is port:
                del self._ports[port.name]

    def port_names(self) -> list[str]:
        with self._lock:
            return list(self._ports)

    def subscribe(self, name: str, callback: Callable[[list[int], int], None]):
        with self._lock:
            port = self._ports.get(name)
        if port is None:
            raise OSError(f"in-process MIDI port {name!r} is gone")
        with port._sub_lock:
            port._subscribers.append(callback)
        return port, callback

    @staticmethod
    def unsubscribe(handle) -> None:
        port, callback = handle
        with port._sub_lock:
            if callback in port._subscribers:
                port._subscribers.remove(callback)


INPROC = InprocHub()


# ------------------------------------------------------------------------------------------------
# Backends: which MIDI stack
# ------------------------------------------------------------------------------------------------
API_NAMES = {"alsa": "LINUX_ALSA", "jack": "UNIX_JACK", "coremidi": "MACOSX_CORE", "winmm": "WINDOWS_MM"}
API_LABELS = {"alsa": "ALSA", "jack": "JACK", "coremidi": "CoreMIDI", "winmm": "Windows MM", "inproc": "in-process"}
ALSA_SEQ = "/dev/snd/seq"


def _rtmidi_api(api: str) -> int:
    import rtmidi

    return getattr(rtmidi, "API_" + API_NAMES[api])


def normalize_api(name: str) -> str:
    """`jack`, `UNIX_JACK`, `alsa`, ... -> our short API name."""
    key = name.strip().lower()
    for short, long in API_NAMES.items():
        if key in (short, long.lower()):
            return short
    if key == "inproc":
        return key
    raise FasError(f"MIDI api {name!r}: expected one of {', '.join([*API_NAMES, 'inproc'])}")


def jack_running(quick: bool = False) -> bool:
    """Whether a JACK server answers (rtmidi never starts one); `quick` only looks for its socket."""
    import rtmidi

    if quick and sys.platform.startswith("linux"):  # jackd's socket; opening a probe client makes xruns
        server = os.environ.get("JACK_DEFAULT_SERVER", "default")
        return os.path.exists(f"/dev/shm/jack_{server}_{os.getuid()}_0")
    try:
        probe = rtmidi.MidiIn(rtapi=rtmidi.API_UNIX_JACK, name="fas-control-probe")
    except Exception:
        return False
    probe.delete()
    return True


def default_api() -> str:
    """FAS_MIDI_API, else the platform's stack: ALSA if /dev/snd/seq exists, else JACK if a server runs."""
    if os.environ.get("FAS_MIDI_API"):
        return normalize_api(os.environ["FAS_MIDI_API"])
    if sys.platform == "darwin":
        return "coremidi"
    if sys.platform.startswith("win"):
        return "winmm"
    if os.path.exists(ALSA_SEQ):
        return "alsa"
    if jack_running(quick=True):
        return "jack"
    return "alsa"


def _api_problem(api: str, quick: bool = False) -> str | None:
    if api == "inproc":
        return None
    import rtmidi

    if _rtmidi_api(api) not in rtmidi.get_compiled_api():
        return f"python-rtmidi was built without {API_LABELS[api]} support"
    if api == "alsa" and not os.path.exists(ALSA_SEQ):
        return f"ALSA sequencer not available ({ALSA_SEQ} missing)"
    if api == "jack" and not jack_running(quick):
        return "JACK server not running (start jackd, or set FAS_MIDI_API)"
    return None


def backend_problem(api: str | None = None) -> str | None:
    """Why MIDI input is unavailable with this (or the default) API, or None."""
    try:
        import rtmidi  # noqa: F401
    except ImportError as exc:
        return f"python-rtmidi not installed ({exc})"
    try:
        chosen = normalize_api(api) if api else default_api()
        problem = _api_problem(chosen)
    except FasError as exc:
        return str(exc)
    if problem and not api and not os.environ.get("FAS_MIDI_API") and chosen == "alsa":
        problem += "; no JACK server running either"
    return problem


def list_devices() -> list[str]:
    """One line per MIDI input port: its spec, name and stack."""
    try:
        apis = [api for api in ("alsa", "jack") if _api_problem(api, quick=True) is None]
    except ImportError:
        apis = []
    lines = []
    for api in apis:
        try:
            names = _RtmidiBackend(api).port_names()
        except Exception:
            continue
        lines += [f"midi:{name}?api={api}\t{name}\t{API_LABELS[api]} MIDI input" for name in names]
    lines += [f"midi:{name}?api=inproc\t{name}\tin-process (simulated)" for name in INPROC.port_names()]
    return lines


class _RtmidiBackend:
    """Ports of one rtmidi API: a long-lived probe MidiIn lists them; each open port gets its own MidiIn.

    (On JACK every new client reorders the graph: opening one per presence check caused xruns.)
    """

    def __init__(self, api: str, client_name: str = "fas-control"):
        self.api, self.client_name = api, client_name
        self._probe = None
        self._calls: dict[int, list[int]] = {}  # id(open MidiIn) -> [callbacks run]

    def _new_midi_in(self, name: str):
        import rtmidi

        if self.api == "alsa" and not os.path.exists(ALSA_SEQ):  # rtmidi would print its own error
            raise OSError(f"{ALSA_SEQ} missing")
        if self.api == "jack" and not jack_running(quick=True):
            raise OSError("JACK server not running")
        return rtmidi.MidiIn(rtapi=_rtmidi_api(self.api), name=name)

    def port_names(self) -> list[str]:
        if self.api == "jack" and self._probe is not None and not jack_running(quick=True):
            self.discard()  # the server went away: this client is dead, make a new one when it is back
        try:
            if self._probe is None:
                self._probe = self._new_midi_in(f"{self.client_name}-probe")
            return list(self._probe.get_ports())
        except Exception:
            self.discard()
            raise

    def open(self, name: str, callback: Callable[[list[int], int], None]):
        midi_in = self._new_midi_in(self.client_name)
        try:
            ports = midi_in.get_ports()
            if name not in ports:
                raise OSError(f"MIDI port {name!r} is gone")

            calls = [0, False]  # [callbacks run, closing]

            def on_message(event, _data, monotonic_ns=time.monotonic_ns):
                t_ns = monotonic_ns()
                calls[0] += 1
                if not calls[1]:
                    callback(event[0], t_ns)

            midi_in.ignore_types(sysex=False, timing=True, active_sense=True)
            midi_in.open_port(ports.index(name), "in")
            midi_in.set_callback(on_message)
            self._calls[id(midi_in)] = calls
        except BaseException:
            midi_in.delete()
            raise
        return midi_in

    def close(self, handle) -> None:
        """Close a port without cancelling the MIDI thread inside Python.

        jack_client_close cancels the client's process thread; if that thread is waiting for the GIL
        in our callback, it dies holding the GIL's mutex and the whole process hangs. So: mute the
        callback, unregister the port (no more input), let any call in flight finish (the GIL is
        released while we sleep), and only then cancel the callback and close the client.
        """
        calls = self._calls.pop(id(handle), None)
        try:
            if calls is not None:
                calls[1] = True
                self._settle(calls)
            handle.close_port()
            if calls is not None:
                self._settle(calls)
            handle.cancel_callback()
        finally:
            handle.delete()

    @staticmethod
    def _settle(calls, rounds: int = 3, limit: int = 50) -> None:
        """Sleep in 10 ms steps until no callback has run for `rounds` steps (at most `limit` steps)."""
        quiet, seen = 0, calls[0]
        for _ in range(limit):
            time.sleep(0.01)
            quiet, seen = (quiet + 1 if calls[0] == seen else 0), calls[0]
            if quiet >= rounds:
                return

    def discard(self) -> None:
        if self._probe is not None:
            try:
                self._probe.delete()
            except Exception:
                pass
            self._probe = None


class _InprocBackend:
    def __init__(self, hub: InprocHub = INPROC):
        self.hub = hub

    def port_names(self) -> list[str]:
        return self.hub.port_names()

    def open(self, name: str, callback):
        return self.hub.subscribe(name, callback)

    def close(self, handle) -> None:
        self.hub.unsubscribe(handle)

    def discard(self) -> None:
        pass


# ------------------------------------------------------------------------------------------------
# The reader
# ------------------------------------------------------------------------------------------------
OPTIONS = ("profile", "channel", "api", "cc14", "nrpn", "pb", "client")
RETRY_FIRST_S, RETRY_MAX_S, PRESENCE_POLL_S = 0.05, 0.5, 0.1
STACK_RETRY_S = 2.0  # when the MIDI stack itself (e.g. the JACK server) is down


class MidiReader(DeviceReader):
    """Reads the first MIDI input whose name contains `port`; survives unplugging and replugging."""

    def __init__(self, port: str, options: dict[str, str] | None = None, spec: str | None = None,
                 alias: str | None = None):
        options = dict(options or {})
        spec = spec or f"midi:{port}"
        super().__init__(spec, alias)
        unknown = sorted(set(options) - set(OPTIONS))
        if unknown:
            raise FasError(f"device spec {spec!r}: unknown option {unknown[0]!r} (one of {', '.join(OPTIONS)})")
        self.profile = load_profile(options["profile"]) if options.get("profile") else None
        if self.profile is not None and self.profile.transport != "midi":
            raise FasError(f"device spec {spec!r}: profile {self.profile.name!r} is for {self.profile.transport}, not midi")
        self.port = port or (self.profile.match if self.profile else "")
        if not self.port:
            raise FasError(f"device spec {spec!r}: name a port (midi:NAME) or a profile with a match")
        channel = None
        if options.get("channel"):
            try:
                channel = int(options["channel"])
            except ValueError:
                channel = 0
            if not 1 <= channel <= 16:
                raise FasError(f"device spec {spec!r}: channel {options['channel']!r}: expected 1-16")
        self.decoder = MidiDecoder(self.alias, self.profile, channel, _parse_cc14(options.get("cc14", "auto"), spec),
                                   _choice(options, "nrpn", ("auto", "off"), spec),
                                   _choice(options, "pb", ("bipolar", "unipolar"), spec))
        self.api = normalize_api(options["api"]) if options.get("api") else default_api()
        self._backend = (_InprocBackend() if self.api == "inproc"
                         else _RtmidiBackend(self.api, options.get("client", "fas-control")))
        self._port_name: str | None = None
        self._last_log: dict[str, float] = {}
        self._unlogged: dict[str, int] = {}

    def _find(self, names: list[str]) -> str | None:
        """The port named exactly (or whose JACK/ALSA port part is), else the first containing the text."""
        wanted = self.port.casefold()
        for exact in (lambda n: n.casefold() == wanted, lambda n: n.casefold().rpartition(":")[2] == wanted,
                      lambda n: wanted in n.casefold()):
            found = next((name for name in names if exact(name)), None)
            if found is not None:
                return found
        return None

    def _run(self, stop: threading.Event) -> None:
        delay, ever_connected = RETRY_FIRST_S, False
        try:
            while not stop.is_set():
                stack_down = False
                try:
                    name = self._find(self._backend.port_names())
                    problem = None if name else f"no {API_LABELS[self.api]} MIDI port matching {self.port!r}; retrying"
                except Exception as exc:
                    name, stack_down = None, True
                    problem = f"{API_LABELS[self.api]} unavailable ({_exc_line(exc)}); retrying"
                if name is not None:
                    try:
                        handle = self._backend.open(name, self._on_bytes)
                    except Exception as exc:
                        name, problem = None, f"cannot open {name!r}: {_exc_line(exc)}; retrying"
                if name is None:
                    self._set_state("lost" if ever_connected else "retrying", problem)
                    stop.wait(STACK_RETRY_S if stack_down else delay)
                    delay = min(delay * 2, RETRY_MAX_S)
                    continue
                ever_connected, delay, self._port_name = True, RETRY_FIRST_S, name
                self._set_state("connected", name)
                log.info("%s: connected to %s (%s)", self.alias, name, API_LABELS[self.api])
                while not stop.wait(PRESENCE_POLL_S):
                    try:
                        present = name in self._backend.port_names()
                    except Exception:
                        present = False
                    if not present:
                        break
                self._backend.close(handle)
                self.decoder.reset_stream()
                if not stop.is_set():
                    log.warning("%s: lost MIDI port %s; retrying", self.alias, name)
                    self._set_state("lost", f"{name} disappeared; retrying")
        finally:
            self._backend.discard()

    def _on_bytes(self, data, t_ns: int) -> None:
        """Called on the MIDI stack's thread with the arrival time; never raises."""
        try:
            events = self.decoder.feed_bytes(data, t_ns)
        except Exception as exc:  # a decoder bug must not kill the MIDI thread
            self.decoder.problems["garbage"] = self.decoder.problems.get("garbage", 0) + 1
            log.debug("%s: decoder error %s", self.alias, exc)
            events = []
        if self.decoder.problems:
            self._report(self.decoder.take_problems())
        for event in events:
            try:
                self._deliver(event)
            except Exception as exc:
                log.debug("%s: emit failed: %s", self.alias, exc)

    def _report(self, problems: dict[str, int]) -> None:
        now = time.monotonic()
        for kind, n in problems.items():
            self._count(kind, n)
            self._unlogged[kind] = self._unlogged.get(kind, 0) + n
            if now - self._last_log.get(kind, -1e9) >= 1.0:
                log.warning("%s: %d bad MIDI input (%s) from %s", self.alias, self._unlogged.pop(kind), kind,
                            self._port_name or self.port)
                self._last_log[kind] = now


def _exc_line(exc: Exception) -> str:
    return (str(exc).strip().splitlines() or [type(exc).__name__])[0]


def _choice(options: dict, key: str, choices: tuple[str, ...], spec: str) -> str:
    value = options.get(key) or choices[0]
    if value not in choices:
        raise FasError(f"device spec {spec!r}: {key}={value!r}: expected one of {', '.join(choices)}")
    return value


def _parse_cc14(value: str, spec: str):
    """`auto` | `off` | comma-separated MSB CC numbers 0-31 (ranges like 0-7 allowed)."""
    if value in ("auto", "off"):
        return value
    numbers = []
    try:
        for part in value.split(","):
            lo, _, hi = part.partition("-")
            numbers += range(int(lo), int(hi or lo) + 1)
    except ValueError:
        numbers = [-1]
    if not numbers or not all(0 <= n <= 31 for n in numbers):
        raise FasError(f"device spec {spec!r}: cc14={value!r}: expected auto, off or MSB CC numbers 0-31")
    return numbers


def _open(target: str, options: dict[str, str], spec: str | None = None, alias: str | None = None) -> MidiReader:
    return MidiReader(target, options, spec=spec, alias=alias)


register_scheme("midi", _open)
