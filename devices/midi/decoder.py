"""The MIDI decoder: bytes or mido messages -> ControlEvent, a pure state machine (no ports, no clocks)."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable

import mido

from fas_control.events import ABS, BUTTON, REL, ControlEvent

from ..profiles import Profile
from .codec import _Framer, bipolar, decode_relative
from .ids import parse_midi_id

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
            cid = parse_midi_id(spec.id)
            if cid is None:
                continue
            ch, n = cid.channel, cid.number
            if spec.range == "bipolar" and cid.is_fourteen_bit:
                self._bipolar.add(str(cid))
            if cid.kind == "cc":
                self._cc_specs[(ch, n)] = spec
                self._claimed.add((ch, n))
            elif cid.kind == "cc14":
                self._pairs.setdefault((ch, n), _Pair14())
                self._claimed.update({(ch, n), (ch, n + 32)})
            elif cid.kind == "note":
                self._note_specs[(ch, n)] = spec
            elif cid.kind == "pb":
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


