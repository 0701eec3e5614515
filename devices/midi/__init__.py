"""MIDI input, one job per module: ids (the control-id grammar), codec (framing, relative encoders),
decoder (bytes -> ControlEvent), inproc (the simulator's in-process bus), rtmidi_backend (ALSA/JACK
ports), reader (MidiReader and the `midi:` scheme). Ports are opened through python-rtmidi (the backend
mido uses) so the arrival time is taken in the rtmidi callback. Control ids and decoding rules:
docs/midi.md.
"""
from .codec import ENCODINGS, MAX_SYSEX, _Framer, bipolar, decode_relative, encode_relative
from .decoder import MidiDecoder
from .ids import MidiControlId, parse_midi_id
from .inproc import INPROC, InprocHub, InprocOutput
from .reader import MidiReader
from .rtmidi_backend import backend_problem, default_api, jack_running, list_devices, normalize_api

__all__ = ["ENCODINGS", "MAX_SYSEX", "INPROC", "InprocHub", "InprocOutput", "MidiControlId", "MidiDecoder",
           "MidiReader", "_Framer", "backend_problem", "bipolar", "decode_relative", "default_api",
           "encode_relative", "jack_running", "list_devices", "normalize_api", "parse_midi_id"]
