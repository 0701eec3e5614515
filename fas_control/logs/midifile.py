"""Standard MIDI files: import controller automation (CC, 14-bit CC, NRPN, pitch bend, notes) as a
control stream with exact tick->ns times, decoded by the device layer's MidiDecoder; export the MIDI
events of a take to a .mid file."""
from __future__ import annotations

from itertools import groupby
from pathlib import Path

import mido

from fas_control.devices.midi.ids import parse_midi_id
from fas_control.errors import FasError
from fas_control.events import ControlEvent
from fas_control.outfiles import make_parent

from .format import END, make_header
from .reader import Take

DEFAULT_TEMPO = 500_000  # µs per beat (120 bpm), the SMF default until a set_tempo
EXPORT_TICKS_PER_BEAT = 10_000  # with 120 bpm one tick is exactly 50 µs
MIDI_DEVICE = "midi"
NRPN_MSB, NRPN_LSB, RPN_MSB, RPN_LSB, DATA_MSB, DATA_LSB = 99, 98, 101, 100, 6, 38
PARAM_SELECTS = (NRPN_MSB, NRPN_LSB, RPN_MSB, RPN_LSB)


def midi_decoder(device: str, fourteen_bit_ccs=()):
    """The device layer's MIDI decoder (devices/midi.py), so a file decodes exactly as a port does:
    the 14-bit CCs found in the file are declared up front instead of learned."""
    from fas_control.devices.midi import MidiDecoder

    return MidiDecoder(device, cc14=sorted(set(fourteen_bit_ccs)), nrpn="auto")


def find_fourteen_bit(messages) -> set[tuple[int, int]]:
    """(channel, cc) pairs for which the stream also sends cc+32: 14-bit controllers (data entry excluded)."""
    seen = {(m.channel + 1, m.control) for m in messages if m.type == "control_change"}
    return {(ch, cc) for ch, cc in seen if cc < 32 and cc != DATA_MSB and (ch, cc + 32) in seen}


def timed_messages(midi: mido.MidiFile, start_ns: int = 0):
    """(t_ns, message) for every message of the merged tracks, exact: integer ns from ticks and the
    tempo map (ticks*tempo*1000/tpb summed as integers per tempo segment, rounded once per message)."""
    tpb = midi.ticks_per_beat
    if not isinstance(tpb, int) or tpb <= 0:
        raise FasError(f"{midi.filename}: SMPTE time division is not supported (need ticks per beat)")
    tempo = DEFAULT_TEMPO
    scaled = 0  # elapsed time in ns * tpb, exact
    for msg in mido.merge_tracks(midi.tracks):
        scaled += msg.time * tempo * 1000
        yield start_ns + (2 * scaled + tpb) // (2 * tpb), msg
        if msg.type == "set_tempo":
            tempo = msg.tempo


DATA_ENTRIES = (DATA_MSB, DATA_LSB, 96, 97)  # data entry MSB/LSB, increment, decrement


def _cc_role(msg) -> tuple[int, str] | None:
    """(channel, "select" | "data") for (N)RPN controller messages, else None."""
    if msg.type != "control_change":
        return None
    if msg.control in PARAM_SELECTS:
        return msg.channel, "select"
    if msg.control in DATA_ENTRIES:
        return msg.channel, "data"
    return None


def selects_first(timed) -> list:
    """(t_ns, message) in file order, except that within one tick a channel whose data entry (6/38,
    increments 96/97) comes before its parameter select (99/98/101/100) gets its selects moved in front:
    many sequencers sort same-tick controllers by number, which puts the data before its select. A tick
    that already selects before its data keeps file order; live input always keeps wire order."""
    out = []
    for _, group in groupby(timed, key=lambda tm: tm[0]):
        group = list(group)
        first: dict[tuple[int, str], int] = {}
        for i, (_, msg) in enumerate(group):
            role = _cc_role(msg)
            if role is not None:
                first.setdefault(role, i)
        late = {ch for (ch, role), i in first.items()
                if role == "data" and (ch, "select") in first and i < first[(ch, "select")]}
        if late:
            def rank(tm):
                role = _cc_role(tm[1])
                return 0 if role is not None and role[1] == "select" and role[0] in late else 1
            selects = [tm for tm in group if rank(tm) == 0]
            rest = [tm for tm in group if rank(tm) == 1]
            group = selects + rest
        out += group
    return out


def read_midi_file(path, device: str = MIDI_DEVICE, start_ns: int = 0) -> Take:
    """A standard MIDI file's controller automation as a Take (device alias `device`)."""
    path = Path(path)
    try:
        midi = mido.MidiFile(path, clip=True)
    except FileNotFoundError:
        raise FasError(f"{path}: no such MIDI file") from None
    except (OSError, EOFError, ValueError, KeyError, IndexError) as exc:
        raise FasError(f"{path}: not a readable standard MIDI file ({exc})") from None
    timed = selects_first(timed_messages(midi, start_ns))
    fourteen = find_fourteen_bit(m for _, m in timed)
    decoder = midi_decoder(device, (cc for _, cc in fourteen))
    events = merge_pairs([e for t, m in timed if not m.is_meta for e in decoder.feed_message(m, t)])
    end_ns = timed[-1][0] if timed else start_ns
    problems = [] if events else [f"{path}: no controller, pitch-bend or note messages"]
    problems += [f"{path}: {n} {kind} messages skipped" for kind, n in sorted(decoder.take_problems().items())]
    if midi.type == 2:
        problems.append(f"{path}: type 2 (independent patterns) played as if its tracks ran together")
    header = make_header(devices={device: f"midifile:{path.name}"}, face=None, start_ns=start_ns,
                         source={"kind": "midi", "path": str(path), "type": midi.type,
                                 "ticks_per_beat": midi.ticks_per_beat,
                                 "fourteen_bit": sorted(f"ch{c}.cc{n}" for c, n in fourteen)})
    return Take(header, events, [{"type": END, "t_ns": end_ns}], problems, path)


def merge_pairs(events: list[ControlEvent]) -> list[ControlEvent]:
    """Drop a 14-bit CC or NRPN event whose LSB follows in the same instant: the pair is one change."""
    out: list[ControlEvent] = []
    for e in events:
        prev = out[-1] if out else None
        if (prev is not None and prev.t_ns == e.t_ns and prev.control == e.control and prev.device == e.device
                and (".cc14:" in e.control or "rpn" in e.control) and (prev.raw >> 7) == (e.raw >> 7)):
            out[-1] = e
        else:
            out.append(e)
    return out


def is_midi_control(control: str) -> bool:
    return parse_midi_id(control) is not None


def event_messages(event: ControlEvent) -> list[mido.Message]:
    """The MIDI messages that make `event` (from its raw value), or [] for a non-MIDI control."""
    cid = parse_midi_id(event.control)
    if cid is None:
        return []
    ch, n = cid.channel - 1, cid.number
    if cid.kind == "cc":
        return [mido.Message("control_change", channel=ch, control=n, value=_raw(event, 127))]
    if cid.kind == "cc14":
        raw = _raw(event, 16383)
        return [mido.Message("control_change", channel=ch, control=n, value=raw >> 7),
                mido.Message("control_change", channel=ch, control=n + 32, value=raw & 0x7F)]
    if cid.kind in ("nrpn", "rpn"):
        raw = _raw(event, 16383)
        select_msb, select_lsb = (NRPN_MSB, NRPN_LSB) if cid.kind == "nrpn" else (RPN_MSB, RPN_LSB)
        return [mido.Message("control_change", channel=ch, control=c, value=v)
                for c, v in ((select_msb, n >> 7), (select_lsb, n & 0x7F), (DATA_MSB, raw >> 7), (DATA_LSB, raw & 0x7F))]
    if cid.kind == "pb":
        return [mido.Message("pitchwheel", channel=ch, pitch=_raw(event, 16383) - 8192)]
    if event.value > 0:
        return [mido.Message("note_on", channel=ch, note=n, velocity=max(1, _raw(event, 127)))]
    return [mido.Message("note_off", channel=ch, note=n, velocity=0)]


def _raw(event: ControlEvent, top: int) -> int:
    """The event's raw MIDI value, else its normalised value scaled to 0..top."""
    if isinstance(event.raw, int) and 0 <= event.raw <= top:
        return event.raw
    unit = (event.value + 1) / 2 if event.control.endswith(".pb") else event.value
    return min(top, max(0, round(unit * top)))


def is_midi_spec(spec: str) -> bool:
    """A device spec that reads MIDI: midi:..., sim:midi..., or an imported midifile:..."""
    scheme, _, rest = str(spec).partition(":")
    return scheme in ("midi", "midifile") or (scheme == "sim" and rest.startswith("midi"))


def write_midi_file(events, path, start_ns: int, ticks_per_beat: int = EXPORT_TICKS_PER_BEAT,
                    tempo: int = DEFAULT_TEMPO, devices: dict | None = None) -> int:
    """Write the MIDI-originated events as a type 1 file, one track per device (named by its alias):
    events with MIDI control ids from devices whose spec (in `devices`, the take's {alias: spec})
    is MIDI or unknown. Times are quantised to ticks (50 µs by default). Returns the events written."""
    not_midi = {a for a, spec in (devices or {}).items() if not is_midi_spec(spec)}
    by_device: dict[str, list[ControlEvent]] = {}
    for e in sorted(events, key=lambda e: e.t_ns):
        if e.device not in not_midi and is_midi_control(e.control):
            by_device.setdefault(e.device, []).append(e)
    midi = mido.MidiFile(type=1, ticks_per_beat=ticks_per_beat)
    unit = tempo * 1000  # ns per beat
    for alias, evs in sorted(by_device.items()):
        track = mido.MidiTrack([mido.MetaMessage("track_name", name=alias, time=0),
                                mido.MetaMessage("set_tempo", tempo=tempo, time=0)])
        last_tick = 0
        for e in evs:
            tick = max(0, (2 * (e.t_ns - start_ns) * ticks_per_beat + unit) // (2 * unit))
            for i, msg in enumerate(event_messages(e)):
                track.append(msg.copy(time=tick - last_tick if i == 0 else 0))
                last_tick = tick
        track.append(mido.MetaMessage("end_of_track", time=0))
        midi.tracks.append(track)
    if not midi.tracks:
        raise FasError(f"{path}: the take has no MIDI events to export")
    make_parent(path)
    midi.save(path)
    return sum(len(v) for v in by_device.values())
