"""Issue 12.4/12.5: a generated soundtrack (written with soundfile here) drives the jaw; the video
export carries the audio in sync (the first sample with sound lands on the frame where the jaw opens);
the player runs on a clock only without a sound card."""
from __future__ import annotations

import os

import numpy as np

import pytest
import soundfile

from fas_control.audio.jaw import JawSettings, audio_track
from fas_control.audio.player import ClockOnlySink, open_player
from fas_control.audio.soundtrack import Soundtrack
from fas_control.cli import main
from fas_control.takes.tracks import track_from_take

RATE = 48000
FPS = 30.0
ONSET_S = 0.5 + 1 / 60  # in the middle of frame 15


def write_wav(path, seconds=2.0, onset=ONSET_S, stop=1.3):
    t = np.arange(int(seconds * RATE)) / RATE
    tone = (0.5 * np.sin(2 * np.pi * 220 * t)).astype(np.float32)
    tone[(t < onset) | (t >= stop)] = 0.0
    soundfile.write(str(path), tone, RATE)
    return path


def test_audio_to_jaw_opens_with_the_sound_and_closes_after(tmp_path):
    sound = Soundtrack.load(write_wav(tmp_path / "voice.wav"))
    assert sound.first_sound_s() == pytest.approx(ONSET_S, abs=1 / RATE)
    track = audio_track(sound, FPS, JawSettings(gain=2.0, threshold=0.05, attack_s=0.01, release_s=0.08))
    jaw = track.channels["jaw"]
    first = int(np.flatnonzero(jaw > 0)[0])
    assert first == 15                               # the frame the onset plays in
    assert jaw[20] > 1.5 and jaw.max() <= 4.0        # open while the tone sounds, within the jaw's range
    assert jaw[int(1.3 * FPS) + 8] < 0.1 * jaw[20]   # release: closed again after the tone
    slow = audio_track(sound, FPS, JawSettings(gain=2.0, threshold=0.05, attack_s=0.2, release_s=0.08))
    assert slow.channels["jaw"][17] < jaw[17]        # a slower attack opens more slowly
    high = audio_track(sound, FPS, JawSettings(gain=2.0, threshold=0.5))
    assert not high.channels["jaw"].any()            # above the tone's level: stays shut


def test_without_a_sound_card_the_player_keeps_time_on_a_clock(monkeypatch):
    import time

    from fas_control.audio import player as player_module

    sound = Soundtrack(path=None, samples=np.zeros((100, 1), np.float32), rate=RATE)
    monkeypatch.setattr(player_module, "sound_card_problem", lambda: "no audio output device")
    player = open_player(sound)
    assert isinstance(player, ClockOnlySink) and player.name == "clock-only"
    now = time.monotonic_ns()
    player.start(at_s=1.0, start_ns=now - 250_000_000)
    assert 1_250_000_000 <= player.position_ns() < 1_250_000_000 + 5 * 10**9


def test_clock_only_on_request_never_loads_portaudio():
    """FAS_CONTROL_AUDIO=clock (set for the whole test run) gives the clock-only sink and says why,
    without importing sounddevice (PortAudio would probe the tests' JACK server)."""
    import subprocess
    import sys

    code = ("import sys; from fas_control.audio.player import open_player, sound_card_problem; "
            "print(sound_card_problem()); print('sounddevice' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60,
                         env={**os.environ, "FAS_CONTROL_AUDIO": "clock"}).stdout.split()
    assert out == ["FAS_CONTROL_AUDIO=clock", "False"]


@pytest.mark.render
def test_video_export_carries_the_audio_in_sync(tmp_path):
    import imageio.v3 as iio

    from fas_control.audio.mux import decode_audio

    wav = write_wav(tmp_path / "voice.wav")
    take = tmp_path / "jaw.jsonl"
    assert main(["take", "from-audio", str(wav), "--fps", "30", "--threshold", "0.05", "--out", str(take)]) == 0
    assert track_from_take(take).header["audio"]["sha256"]
    video = tmp_path / "jaw.mp4"
    assert main(["replay", str(take), "--out", str(video), "--fps", "30", "--size", "96", "--quiet",
                 "--resolution", "2000", "--audio", str(wav)]) == 0
    frames = iio.imread(video)
    moved = [k for k in range(len(frames)) if np.abs(frames[k].astype(int) - frames[0].astype(int)).max() > 40]
    audio = decode_audio(video, RATE)
    heard = int(np.flatnonzero(np.abs(audio) > 0.05)[0])
    assert int(heard / RATE * FPS) == moved[0] == 15  # the first sound and the jaw on the same frame
    assert len(audio) / RATE == pytest.approx(len(frames) / FPS, abs=0.05)
