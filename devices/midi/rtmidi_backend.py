"""MIDI stacks: which API (ALSA, JACK, CoreMIDI, in-process), why one is unavailable, its ports, and the
backends that open a port with a callback taking the arrival time."""
from __future__ import annotations

import os
import sys
import time
from typing import Callable

from fas_control.errors import FasError

from .inproc import INPROC, InprocHub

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

