"""`audio:` — the envelope of the soundtrack `live --audio FILE` plays, as a control like a fader.

Control `envelope` (0..1): per block of 1/fps s of the soundtrack heard, the RMS of its samples, the
attack/release follower and threshold/gain of `take from-audio` (fas_control/audio/jaw.py, the same
code), so a mapping binds it to the jaw (or any target): the classic talking jaw, live. The events
are recorded in the take and a replay uses them (never the audio).

    audio:?gain=2&threshold=0.02&attack=0.01&release=0.08&fps=60

Each block is sent half a block before it is heard, so the frame that shows it applies it.
`audio:in` (or `audio:in:DEVICE`, a sounddevice input name or number) does the same with a
microphone through a sounddevice InputStream: one block of 1/fps s at a time, as it is recorded.
"""
from __future__ import annotations

import threading
import time

from fas_control.errors import FasError
from fas_control.events import ABS, ControlEvent

from .base import DeviceReader, register_scheme

CONTROL = "envelope"
OPTIONS = {"gain": "gain", "threshold": "threshold", "attack": "attack_s", "release": "release_s"}


class SoundtrackEnvelope(DeviceReader):
    """Follows an AudioTimeline (given by the live command with `follow_soundtrack`) block by block."""

    def __init__(self, spec: str, alias: str | None, settings, fps: float):
        super().__init__(spec, alias)
        self.settings, self.fps = settings, float(fps)
        self.timeline = None

    def follow_soundtrack(self, timeline) -> None:
        """The soundtrack whose envelope this device sends (live --audio)."""
        self.timeline = timeline

    def _run(self, stop: threading.Event) -> None:
        from fas_control.audio.jaw import EnvelopeFollower, block_times_ns, frame_rms
        from fas_control.audio.player import wrap_ns

        timeline = self.timeline
        if timeline is None:
            self._set_state("lost", "no soundtrack to follow (live --audio FILE)")
            stop.wait()
            return
        sound = timeline.sink.soundtrack
        self._set_state("connected", f"envelope of {sound.path.name}")
        while not timeline.started.wait(0.05):
            if stop.is_set():
                return
        block_s = 1.0 / self.fps
        follower = EnvelopeFollower(block_s, self.settings)
        start_ns = int(round(timeline.at_s * 1e9)) + timeline.lead_ns  # soundtrack time heard at take time 0
        end_ns = None if timeline.loop else int(sound.seconds * 1e9)
        half = int(block_s * 5e8)
        j = 0
        while not stop.is_set():
            due = int(block_times_ns(j, 1, self.fps)[0])  # take time of block j
            ahead = due - half - timeline.elapsed_ns(time.monotonic_ns())
            if ahead > 0:
                stop.wait(min(ahead / 1e9, 0.05))
                continue
            heard = wrap_ns(start_ns + due, timeline.loop)
            envelope = follower.step(float(frame_rms(sound, [heard / 1e9], block_s)[0]))
            value = float(follower.control(envelope))
            self._deliver(ControlEvent(time.monotonic_ns(), self.alias, CONTROL, round(envelope, 6), value, ABS))
            j += 1
            if end_ns is not None and heard > end_ns and value == 0.0:
                self._set_state("connected", f"{sound.path.name} ended")
                stop.wait()
                return


class MicrophoneEnvelope(DeviceReader):
    """`audio:in[:DEVICE]`: the envelope of a microphone, block by block (sounddevice InputStream)."""

    def __init__(self, spec: str, alias: str | None, settings, fps: float, device: str | None):
        from fas_control.audio.jaw import EnvelopeFollower

        super().__init__(spec, alias)
        self.fps, self.device = float(fps), device
        self.follower = EnvelopeFollower(1.0 / self.fps, settings)

    def on_block(self, samples) -> None:
        """One block of recorded samples (frames x channels): its RMS through the follower, sent."""
        import numpy as np

        mono = np.asarray(samples, dtype=np.float64).mean(axis=1) if np.ndim(samples) == 2 else np.asarray(samples)
        level = float(np.sqrt(np.mean(mono * mono))) if len(mono) else 0.0
        envelope = self.follower.step(level)
        value = float(self.follower.control(envelope))
        self._deliver(ControlEvent(time.monotonic_ns(), self.alias, CONTROL, round(envelope, 6), value, ABS))

    def _run(self, stop: threading.Event) -> None:
        from fas_control.audio.player import AUDIO_ENV, sound_card_problem

        problem = sound_card_problem()
        if problem is not None and problem.startswith(AUDIO_ENV):
            self._set_state("lost", f"no microphone: {problem}")
            stop.wait()
            return
        import sounddevice

        device = int(self.device) if self.device and self.device.isdigit() else (self.device or None)
        try:
            rate = int(sounddevice.query_devices(device, kind="input")["default_samplerate"])
            stream = sounddevice.InputStream(device=device, channels=1, samplerate=rate, dtype="float32",
                                             blocksize=max(1, int(round(rate / self.fps))),
                                             callback=lambda data, frames, when, status: self.on_block(data))
        except Exception as exc:  # noqa: BLE001 - no such input, PortAudio errors: the device is lost
            self._set_state("lost", f"no microphone {self.device or '(default)'}: {exc}")
            stop.wait()
            return
        with stream:
            self._set_state("connected", f"microphone {self.device or '(default)'} at {rate} Hz")
            stop.wait()


def _open(target, options, spec=None, alias=None):
    from fas_control.audio.jaw import JawSettings

    spec = spec or "audio:"
    source, _, device = target.partition(":")
    if source not in ("", "soundtrack", "in"):
        raise FasError(f"device spec {spec!r}: expected audio: (the soundtrack of live --audio FILE) "
                       "or audio:in[:DEVICE] (a microphone)")
    values = {}
    for key, value in options.items():
        if key not in (*OPTIONS, "fps"):
            raise FasError(f"device spec {spec!r}: unknown option {key!r} (one of {', '.join([*OPTIONS, 'fps'])})")
        try:
            values[key] = float(value)
        except ValueError:
            raise FasError(f"device spec {spec!r}: {key}={value!r}: not a number") from None
    fps = values.pop("fps", 60.0)
    if not 1.0 <= fps <= 1000.0:
        raise FasError(f"device spec {spec!r}: fps={fps:g}: expected 1 to 1000 blocks a second")
    try:
        settings = JawSettings(**{OPTIONS[k]: v for k, v in values.items()})
    except FasError as exc:
        raise FasError(f"device spec {spec!r}: {str(exc).lstrip('-')}") from None
    if source == "in":
        return MicrophoneEnvelope(spec, alias, settings, fps, device or None)
    return SoundtrackEnvelope(spec, alias, settings, fps)


register_scheme("audio", _open)
