"""The simulated MIDI box: a twin of a fader box driven by gesture scripts, with faults on demand.

    box = MidiBox(transport="jack", port_name="faders-twin")     # or transport="inproc" (no MIDI stack)
    reader = devices.open_device(box.reader_spec(), alias="faders")
    reader.start(queue.put)
    box.play(Script([Ramp("ch1.cc7", 0, 1, t0=0, duration=1), Unplug(t0=1.2, duration=0.5)])).wait()

Controls are MIDI control ids (`ch1.cc7`, `ch1.cc14:0`, `ch1.nrpn300`, `ch1.pb`, `ch1.note36`) or, with a
profile, its friendly names; values are 0..1 (pitch bend 0.5 = centre). Like hardware, a control sends
only when its encoded value changes. `sent` records (t_ns, control, raw, bytes) of what went out.
`JackServer` runs a JACK server with the dummy driver (tests, bench, demo without a sound card).
"""
from __future__ import annotations

import glob
import itertools
import os
import shutil
import subprocess
import tempfile
import threading
import time
from collections import deque
from typing import Iterable

import numpy as np

from fas_control.devices.midi import InprocOutput, encode_relative
from fas_control.devices.midi.ids import MidiControlId, parse_midi_id
from fas_control.devices.profiles import ControlSpec, Profile, load_profile
from fas_control.errors import FasError

from .gestures import Drop, Flood, Garbage, Script, Unplug

_names = itertools.count(1)


class MidiBox:
    """A simulated MIDI controller on an in-process port or a JACK virtual output port."""

    def __init__(self, transport: str = "inproc", port_name: str | None = None,
                 profile: Profile | str | None = None, client_name: str = "fas-sim",
                 rel_resolution: int = 127, lsb_first: bool = False, record_limit: int = 100_000):
        if transport not in ("inproc", "jack"):
            raise FasError(f"MidiBox transport {transport!r}: expected inproc or jack")
        self.transport, self.client_name = transport, client_name
        self.port_name = port_name or f"fas-sim-midi{next(_names)}-{os.getpid()}"
        self.profile = load_profile(profile) if isinstance(profile, str) else profile
        self.rel_resolution, self.lsb_first = rel_resolution, lsb_first
        self.default_rate = 200.0
        self.sent: deque[tuple[int, str, int, list[int]]] = deque(maxlen=record_limit)
        self.dropped = 0
        self._lock = threading.RLock()
        self._last_raw: dict[str, int] = {}
        self._rel_position: dict[str, int] = {}
        self._selected: dict[int, int] = {}
        self._port = None
        self._drop: tuple[float, float, float, np.random.Generator] | None = None
        self._play_thread: threading.Thread | None = None
        self._stop_play = threading.Event()
        self.replug()

    # --- plugging -----------------------------------------------------------------------------
    @property
    def plugged(self) -> bool:
        return self._port is not None

    def replug(self) -> None:
        """(Re)open the port under the same name."""
        with self._lock:
            if self._port is not None:
                return
            if self.transport == "inproc":
                self._port = InprocOutput(self.port_name)
            else:
                import rtmidi

                port = rtmidi.MidiOut(rtapi=rtmidi.API_UNIX_JACK, name=self.client_name)
                port.open_virtual_port(self.port_name)
                self._port = port
            self._selected.clear()

    def unplug(self) -> None:
        """Close the port: the reader sees it vanish."""
        with self._lock:
            port, self._port = self._port, None
            if port is None:
                return
            if self.transport == "inproc":
                port.close()
            else:
                port.close_port()
                port.delete()

    def close(self) -> None:
        self.stop()
        self.unplug()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def reader_spec(self, **options: str) -> str:
        """The `midi:` spec that reads this box (api follows the transport)."""
        query = {"api": self.transport, **options}
        if self.profile is not None and self.profile.path is not None:
            query.setdefault("profile", str(self.profile.path))
        return f"midi:{self.port_name}?" + "&".join(f"{k}={v}" for k, v in query.items())

    # --- sending -----------------------------------------------------------------------------
    def send_bytes(self, data: Iterable[int]) -> None:
        """Raw bytes on the wire (JACK carries them as events of at most 3 bytes)."""
        data = [int(b) & 0xFF for b in data]
        with self._lock:
            if self._port is None:
                return
            if self.transport == "inproc":
                self._port.send_bytes(data)
            else:
                for i in range(0, len(data), 3):
                    chunk = data[i:i + 3]
                    if len(chunk) > 1 and chunk[0] == 0xF0 and chunk[-1] != 0xF7:
                        chunk = chunk[:1]  # rtmidi wants a whole sysex; keep the start byte only
                    try:
                        self._port.send_message(chunk)
                    except (ValueError, TypeError):  # a chunk rtmidi refuses never reaches the wire
                        pass

    def send(self, control: str, value: float) -> list[int]:
        """Encode value (0..1) for the control and send it if its raw value changed; returns the bytes."""
        with self._lock:
            return self._send(control, value)

    def _send(self, control: str, value: float) -> list[int]:
        spec = self._spec(control)
        cid = MidiControlId.parse(spec.id)
        ch, n = cid.channel, cid.number
        value = min(1.0, max(0.0, float(value)))
        if cid.kind == "cc" and spec.kind == "rel":
            position = round(value * self.rel_resolution)
            steps = position - self._rel_position.get(control, 0)
            if steps == 0:
                return []
            self._rel_position[control] = position
            chunks = [max(-63, min(63, steps - done)) for done in range(0, steps, 63 if steps > 0 else -63)]
            raw, data = steps, [b for chunk in chunks
                                for b in (0xB0 | ch - 1, n, encode_relative(chunk, spec.encoding))]
        elif cid.kind == "cc":
            raw = round(value * 127) if spec.kind != "button" else (127 if value >= 0.5 else 0)
            data = [0xB0 | ch - 1, n, raw]
        elif cid.kind == "note":
            raw = 127 if value >= 0.5 else 0
            data = [(0x90 if raw else 0x80) | ch - 1, n, raw]
        elif cid.kind == "pb":
            raw = round(value * 16383)
            data = [0xE0 | ch - 1, raw & 0x7F, raw >> 7]
        elif cid.kind == "cc14":
            raw = round(value * 16383)
            msb, lsb = [0xB0 | ch - 1, n, raw >> 7], [0xB0 | ch - 1, n + 32, raw & 0x7F]
            data = lsb + msb if self.lsb_first else msb + lsb
        else:  # nrpn / rpn
            raw, param = round(value * 16383), n
            sel = (99, 98) if cid.kind == "nrpn" else (101, 100)
            status = 0xB0 | ch - 1
            data = [] if self._selected.get(ch) == (sel[0], param) else \
                [status, sel[0], param >> 7, status, sel[1], param & 0x7F]
            data += [status, 6, raw >> 7, status, 38, raw & 0x7F]
        if spec.kind != "rel" and self._last_raw.get(control) == raw:
            return []
        self._last_raw[control] = raw
        if cid.kind in ("nrpn", "rpn"):
            self._selected[ch] = ((99, 98) if cid.kind == "nrpn" else (101, 100))[0], n
        if self._dropping():
            self.dropped += 1
            return []
        if self._port is None:
            return []
        t_ns = time.monotonic_ns()
        self._send_messages(data)
        self.sent.append((t_ns, control, raw, data))
        return data

    def _send_messages(self, data: list[int]) -> None:
        if self.transport == "inproc":
            self._port.send_bytes(data)
        else:
            for i in range(0, len(data), 3):
                self._port.send_message(data[i:i + 3])

    def _spec(self, control: str) -> ControlSpec:
        if self.profile is not None and control in self.profile.controls:
            return self.profile.controls[control]
        if self.profile is not None and self.profile.by_id(control) is not None:
            return self.profile.by_id(control)
        if parse_midi_id(control) is None:
            raise FasError(f"MidiBox: control {control!r}: not a MIDI control id"
                           + (f" nor a control of profile {self.profile.name!r}" if self.profile else ""))
        return ControlSpec(control, "button" if ".note" in control else "abs")

    def _dropping(self) -> bool:
        if self._drop is None:
            return False
        start, end, probability, rng = self._drop
        now = time.monotonic()
        return start <= now <= end and rng.random() < probability

    # --- faults ------------------------------------------------------------------------------
    def garbage(self, nbytes: int = 32, seed: int = 0) -> list[int]:
        """A burst of random bytes (never a complete sysex start, so JACK can carry it)."""
        data = np.random.default_rng(seed).integers(0, 256, nbytes).tolist()
        self.send_bytes(data)
        return data

    def flood(self, control: str, count: int = 1000) -> None:
        """`count` changes on one control, back to back."""
        for i in range(count):
            self.send(control, float(i % 2))

    # --- scripts -----------------------------------------------------------------------------
    def play(self, script: Script | list, rate: float | None = None, loop: bool = False) -> "MidiBox":
        """Run the script on its own thread in real time (gestures sampled at `rate` Hz, default_rate if None)."""
        script = script if isinstance(script, Script) else Script(script)
        rate = rate or self.default_rate
        self.stop()
        self._stop_play.clear()
        self._play_thread = threading.Thread(target=self._play, args=(script, rate, loop),
                                             name=f"midi-box:{self.port_name}", daemon=True)
        self._play_thread.start()
        return self

    def wait(self, timeout: float | None = None) -> bool:
        """Wait for the script to finish; True when it did."""
        if self._play_thread is None:
            return True
        self._play_thread.join(timeout)
        return not self._play_thread.is_alive()

    def stop(self) -> None:
        self._stop_play.set()
        if self._play_thread is not None and self._play_thread is not threading.current_thread():
            self._play_thread.join(2.0)
        self._play_thread = None

    def _timeline(self, script: Script, rate: float) -> list[tuple[float, int, object]]:
        names = script.controls()
        t, c, v = script.sample_arrays(rate)
        actions = [(ti, 1, (names[ci], vi)) for ti, ci, vi in zip(t.tolist(), c.tolist(), v.tolist())]
        for fault in script.faults:
            if isinstance(fault, Unplug):
                actions += [(fault.t0, 0, "unplug"), (fault.t0 + fault.duration, 0, "replug")]
            else:
                actions.append((fault.t0, 0, fault))
        actions.sort(key=lambda a: (a[0], a[1]))
        return actions

    def _play(self, script: Script, rate: float, loop: bool) -> None:
        actions = self._timeline(script, rate)
        while True:
            start = time.monotonic()
            for t, _, action in actions:
                delay = start + t - time.monotonic()
                if delay > 0 and self._stop_play.wait(delay):
                    return
                if self._stop_play.is_set():
                    return
                self._do(action, start)
            if not loop or self._stop_play.is_set() or not actions:
                return

    def _do(self, action, start: float) -> None:
        if action == "unplug":
            self.unplug()
        elif action == "replug":
            self.replug()
        elif isinstance(action, Garbage):
            self.garbage(action.nbytes, action.seed)
        elif isinstance(action, Flood):
            self.flood(action.control, action.count)
        elif isinstance(action, Drop):
            t0 = start + action.t0
            self._drop = (t0, t0 + action.duration, action.probability, np.random.default_rng(action.seed))
        elif isinstance(action, tuple):
            self.send(*action)
        # other faults (e.g. another twin's BadReport) mean nothing on MIDI


def demo_script(controls: list[str], duration: float = 4.0) -> Script:
    """A sweep: each control ramps up and down in turn, with a little jitter."""
    from .gestures import Jitter, Ramp

    items, step = [], duration / max(1, len(controls))
    for i, control in enumerate(controls):
        t0 = i * step
        items += [Jitter(Ramp(control, 0.0, 1.0, t0, step / 2), 0.005, seed=i),
                  Ramp(control, 1.0, 0.0, t0 + step / 2, step / 2)]
    return Script(items)


def sim_reader(options: dict[str, str], spec: str | None = None, alias: str | None = None):
    """For `sim:midi?transport=inproc|jack&port=..&profile=..&script=sweep|none&...`: a box and its reader.

    Other options go to the midi reader (channel, cc14, nrpn, pb). The reader's `box` attribute is the
    box; stopping the reader closes the box.
    """
    from fas_control.devices.midi import MidiReader

    options = dict(options)
    transport = options.pop("transport", "inproc")
    script = options.pop("script", "sweep")
    rate = options.pop("rate", None)
    box = MidiBox(transport=transport, port_name=options.pop("port", None) or None,
                  profile=options.get("profile") or None)
    if rate:
        try:
            box.default_rate = float(rate)
        except ValueError:
            box.close()
            raise FasError(f"device spec {spec!r}: rate={rate!r}: expected a number (Hz)") from None
    try:
        reader = MidiReader(box.port_name, {**options, "api": transport}, spec=spec or box.reader_spec(), alias=alias)
    except BaseException:
        box.close()
        raise
    reader.box = box
    if script == "sweep":
        controls = list(box.profile.controls)[:8] if box.profile else [f"ch1.cc{n}" for n in range(8)]
        box.play(demo_script(controls), loop=True)
    elif script not in ("none", ""):
        box.close()
        raise FasError(f"sim:midi script={script!r}: expected sweep or none")
    reader.add_closer(box.close)
    return reader


# ------------------------------------------------------------------------------------------------
# A JACK server with the dummy driver
# ------------------------------------------------------------------------------------------------
_SERVER_NUMBERS = itertools.count(1)

class JackServer:
    """`jackd --no-realtime -n NAME -d dummy`: started, waited for, and stopped.

    While it runs, JACK_DEFAULT_SERVER names it in os.environ (so rtmidi clients in this process use it)
    and JACK_NO_START_SERVER keeps clients from starting another one.
    """

    def __init__(self, name: str | None = None, rate: int = 48000, period: int = 256, timeout: float = 30.0):
        self.name = name or f"fas-test-{os.getpid()}-{next(_SERVER_NUMBERS)}"
        self.rate, self.period, self.timeout = rate, period, timeout
        self.process: subprocess.Popen | None = None
        self.startup_s: float | None = None
        self._saved_env: dict[str, str | None] = {}
        self._log = None

    def start(self) -> "JackServer":
        jackd = shutil.which("jackd")
        if jackd is None:
            raise FasError("jackd not found: install the JACK server (Debian/Ubuntu: apt-get install jackd2)")
        started = time.monotonic()
        env = {**os.environ, "JACK_NO_AUDIO_RESERVATION": "1"}
        self._log = tempfile.NamedTemporaryFile(prefix=f"{self.name}-", suffix=".log", delete=False)
        self.process = subprocess.Popen(
            [jackd, "--no-realtime", "-n", self.name, "-d", "dummy", "-r", str(self.rate), "-p", str(self.period)],
            stdout=self._log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, env=env, start_new_session=True)
        for key, value in (("JACK_DEFAULT_SERVER", self.name), ("JACK_NO_START_SERVER", "1"),
                           ("JACK_NO_AUDIO_RESERVATION", "1")):
            self._saved_env[key] = os.environ.get(key)
            os.environ[key] = value
        try:
            self._wait_ready(started)
        except BaseException:
            self.stop()
            raise
        self.startup_s = time.monotonic() - started
        return self

    def _wait_ready(self, started: float) -> None:
        import rtmidi

        deadline = started + self.timeout
        jack_wait = shutil.which("jack_wait")
        if jack_wait:  # blocks until the server answers (or its own timeout)
            try:
                subprocess.run([jack_wait, "-w", "-s", self.name, "-t", str(int(self.timeout))],
                               capture_output=True, timeout=self.timeout + 5)
            except subprocess.TimeoutExpired:
                pass
        while time.monotonic() < deadline:
            if self.process.poll() is not None:
                raise FasError(f"jackd exited with {self.process.returncode}: {self.log_text()[-500:]}")
            try:
                probe = rtmidi.MidiIn(rtapi=rtmidi.API_UNIX_JACK, name="fas-jack-probe")
                probe.delete()
                return
            except Exception:
                time.sleep(0.05)
        raise FasError(f"jackd server {self.name!r} not ready after {self.timeout:.0f} s: {self.log_text()[-500:]}")

    def xruns(self) -> int:
        """How many xruns the server has logged so far (a loaded machine makes JACK drop MIDI events)."""
        return self.log_text().count("XRun")

    def log_text(self) -> str:
        try:
            with open(self._log.name, encoding="utf-8", errors="replace") as f:
                return f.read()
        except (OSError, AttributeError):
            return ""

    def stop(self) -> None:
        if self.process is not None and self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(5)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait(5)
        self.process = None
        for key, value in self._saved_env.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value
        self._saved_env.clear()
        if self._log is not None:
            self._log.close()
            for path in [self._log.name, *glob.glob(f"/dev/shm/jack_{self.name}_*")]:
                try:
                    os.unlink(path)
                except OSError:
                    pass
            self._log = None

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.stop()
