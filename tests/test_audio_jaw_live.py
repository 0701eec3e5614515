"""Issue 12.5 live: the `audio:` device sends the envelope of the soundtrack `live --audio` plays as a
control; bound to the jaw it is the talking jaw. Its events hold exactly the offline `take from-audio`
channel (one follower for both), and the take replays bit-identically from its events, with the
audio file gone."""
from __future__ import annotations

import re

import numpy as np
import pytest

from fas_control.audio.jaw import JawSettings, block_times_ns, envelope_controls
from fas_control.audio.soundtrack import Soundtrack
from fas_control.cli import main
from fas_control.logs import read_source
from fas_control.takes.tracks import track_from_take

from .test_takes_audio import FPS, write_wav

MAPPING = """
name = "talking jaw"
face = "default"
[devices]
voice = { spec = "audio:?threshold=0.05&fps=30" }
[[binding]]
control = "voice.envelope"
target = "jaw"
"""


def test_the_audio_device_sends_the_from_audio_envelope_and_the_take_replays_without_the_audio(tmp_path):
    from fas_control.logs.replay import build_pipeline, replay_frames

    wav = write_wav(tmp_path / "voice.wav", seconds=1.6)
    mapping = tmp_path / "talk.toml"
    mapping.write_text(MAPPING)
    take_path = tmp_path / "talk.jsonl"
    assert main(["live", "--mapping", str(mapping), "--audio", str(wav), "--record", str(take_path), "--headless",
                 "--quiet", "--seconds", "2.2", "--fps", "30", "--resolution", "2000", "--size", "64"]) == 0
    take = read_source(take_path)
    assert take.header["devices"]["voice"].startswith("audio:")
    events = [e for e in take.iter_events() if e.device == "voice"]
    assert all(e.control == "envelope" for e in events) and len(events) >= 45

    sound = Soundtrack.load(wav)
    settings = JawSettings(threshold=0.05)
    offline = envelope_controls(sound, block_times_ns(0, len(events), FPS) / 1e9, FPS, settings)
    assert [e.value for e in events] == offline.tolist()  # the same envelope, block by block
    assert main(["take", "from-audio", str(wav), "--fps", "30", "--threshold", "0.05",
                 "--out", str(tmp_path / "offline.jsonl")]) == 0
    jaw = track_from_take(tmp_path / "offline.jsonl").channels["jaw"]
    n = min(len(jaw), len(events))
    assert np.array_equal(jaw[:n], 4.0 * offline[:n])  # the from-audio channel is that control over 0..4
    assert max(e.value for e in events) > 0.4 and events[10].value == 0.0  # opens with the tone, shut before

    live_jaw = track_from_take(take_path).channels["jaw"]  # the jaw the take shows, through the mapping
    assert set(live_jaw.tolist()) <= {4.0 * e.value for e in events} | {0.0} and live_jaw.max() > 1.5

    wav.unlink()  # a replay uses the recorded events, never the audio

    def replay():
        t = read_source(take_path)
        pipeline, _ = build_pipeline(t)
        return [v.copy() for _, _, v in replay_frames(t, pipeline, FPS)]
    first, second = replay(), replay()
    assert len(first) > 40 and all(np.array_equal(a, b) for a, b in zip(first, second))
    assert any(not np.array_equal(first[0], v) for v in first)  # the jaw moved


def test_the_audio_device_without_a_soundtrack_is_one_clear_line(tmp_path, capsys):
    mapping = tmp_path / "talk.toml"
    mapping.write_text(MAPPING)
    assert main(["live", "--mapping", str(mapping), "--headless", "--seconds", "0.2"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].endswith("voice=audio:?threshold=0.05&fps=30: follows the soundtrack: give --audio FILE")
    assert "Traceback" not in "\n".join(err)


@pytest.mark.parametrize("spec, message", [("audio:?gain=x", "gain='x': not a number"),
                                           ("audio:?loud=1", "unknown option 'loud'"),
                                           ("audio:?release=-1", "release -1.0: must be a number, 0 or more"),
                                           ("audio:mic", "or audio:in[:DEVICE] (a microphone)")])
def test_bad_audio_specs_say_what_is_wrong(spec, message):
    from fas_control.devices import open_device
    from fas_control.errors import FasError

    with pytest.raises(FasError, match=re.escape(message)):
        open_device(spec)


def test_a_microphone_block_goes_through_the_same_follower(tmp_path):
    """audio:in: each recorded block (what the InputStream's callback gets) becomes one event whose
    value is the from-audio envelope of those samples; without a sound card the device says why."""
    import threading

    from fas_control.devices import open_device

    wav = write_wav(tmp_path / "voice.wav", seconds=1.6)
    sound = Soundtrack.load(wav)
    mic = open_device("audio:in?threshold=0.05&fps=30", alias="mic")
    got = []
    mic._emit = got.append
    block = sound.rate // 30
    for i in range(0, len(sound.samples) - block + 1, block):
        mic.on_block(sound.samples[i:i + block])
    want = envelope_controls(sound, block_times_ns(0, len(got), FPS) / 1e9, FPS, JawSettings(threshold=0.05))
    assert len(got) == 48 and np.allclose([e.value for e in got], want, atol=1e-9) and max(want) > 0.4
    assert {e.control for e in got} == {"envelope"} and {e.device for e in got} == {"mic"}

    stop = threading.Event()
    stop.set()
    mic._run(stop)  # FAS_CONTROL_AUDIO=clock (the tests): no microphone is opened, and it says so
    assert mic.status().state == "lost" and "FAS_CONTROL_AUDIO=clock" in mic.status().detail
