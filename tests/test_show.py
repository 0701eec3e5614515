"""Issue 12.7: a show file plays takes on one timeline with its soundtrack, from a start cue, with a
timecode in the status line; offline to an MP4 that carries the audio from the start cue."""
from __future__ import annotations

import numpy as np
import pytest

from fas_control.cli import main
from fas_control.takes.show import load_show, timecode
from fas_control.takes.tracks import Track, write_track_take

FPS = 30.0


def channel_take(path, channels, seconds=1.0):
    n = int(seconds * FPS) + 1
    t = (np.arange(n) * 1e9 / FPS).astype(np.int64)
    return write_track_take(path, Track(FPS, t, {k: np.full(n, v) for k, v in channels.items()}), origin_ns=10**12)


def make_show(tmp_path, audio=True):
    import soundfile

    channel_take(tmp_path / "a.jsonl", {"AU12": 0.0, "jaw": 0.0})
    channel_take(tmp_path / "b.jsonl", {"AU12": 1.0, "jaw": 3.0})
    if audio:  # silence during cue a, a tone from cue b on
        rate = 48000
        t = np.arange(int(2.5 * rate)) / rate
        soundfile.write(str(tmp_path / "song.wav"), np.where(t >= 1.5 + 1 / 60, 0.5 * np.sin(2 * np.pi * 330 * t), 0.0)
                        .astype(np.float32), rate)
    show = tmp_path / "show.toml"
    show.write_text(('audio = "song.wav"\n' if audio else "") + 'fps = 30\nresolution = 2000\n'
                    '[[cue]]\nname = "intro"\ntake = "a.jsonl"\n'
                    '[[cue]]\nname = "smile"\ntake = "b.jsonl"\nat = 1.5\n')
    return show


def test_the_show_timeline_holds_and_switches_at_cues(tmp_path):
    show = load_show(make_show(tmp_path, audio=False))
    assert [c.name for c in show.cues] == ["intro", "smile"] and show.duration_s == pytest.approx(2.5)
    assert show.state_at(1.2)[0].jaw == 0.0 and show.state_at(1.2)[1].name == "intro"  # a's last frame holds
    assert show.state_at(1.5)[0].jaw == 3.0 and show.start_of("smile") == 1.5
    assert timecode(61.5, 30) == "00:01:01:15"
    bad = tmp_path / "bad.toml"
    bad.write_text('[[cue]]\ntake = "missing.jsonl"\n')
    with pytest.raises(Exception, match=r"bad.toml:2: cue\[0\].take: .*missing.jsonl: no such take"):
        load_show(bad)


def test_realtime_show_prints_a_timecode_on_the_clock_only_sink(tmp_path, capsys):
    show = make_show(tmp_path)
    assert main(["show", str(show), "--from", "smile", "--headless", "--seconds", "0.4"]) == 0
    err = capsys.readouterr().err
    assert "00:00:01:15  cue smile  clock-only" in err
    assert "show: " in err and int(err.split("show: ")[1].split(" frames")[0]) >= 5


@pytest.mark.render
def test_show_to_video_starts_its_audio_at_the_start_cue(tmp_path):
    import imageio.v3 as iio

    from fas_control.audio.mux import decode_audio

    show = make_show(tmp_path)
    out = tmp_path / "show.mp4"
    assert main(["show", str(show), "--from", "1.0", "--out", str(out), "--size", "64", "--quiet"]) == 0
    frames = iio.imread(out)
    audio = decode_audio(out)
    heard = int(np.flatnonzero(np.abs(audio) > 0.05)[0]) / 48000
    changed = next(k for k in range(len(frames)) if np.abs(frames[k].astype(int) - frames[0].astype(int)).max() > 40)
    assert changed == 15 and int(heard * FPS) == 15  # cue smile at 1.5 s is 0.5 s after the start: frame 15
