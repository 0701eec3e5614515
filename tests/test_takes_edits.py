"""Issue 12.3/12.6: edits write a new take (thin, shift, scale, CSV out and in); loop passes are
kept and one is chosen."""
from __future__ import annotations

import hashlib

import numpy as np
import pytest

from fas_control.cli import main
from fas_control.takes import edits
from fas_control.takes.tracks import Track, track_from_take, write_track_take

FPS = 30.0


def track(seconds=2.0):
    n = int(seconds * FPS) + 1
    t = (np.arange(n) * 1e9 / FPS).astype(np.int64)
    s = t / 1e9
    return Track(FPS, t, {"AU12": 0.5 + 0.4 * np.sin(2 * np.pi * s), "jaw": np.where(s > 1.0, 2.0, 0.0)},
                 header={"resolution": 2000})


def test_rdp_thins_within_the_error_and_keeps_the_corners():
    tr = track()
    thinned, kept = edits.thin(tr, "AU12", 0.01)
    assert 4 < kept < len(tr.times_ns) / 2
    assert np.abs(thinned.channels["AU12"] - tr.channels["AU12"]).max() <= 0.01
    assert np.array_equal(thinned.channels["jaw"], tr.channels["jaw"])  # other channels untouched
    _, few = edits.thin(tr, "AU12", 0.5)
    assert few < kept
    _, corners = edits.thin(tr, "jaw", 0.0)
    assert corners == 4  # the ends and both sides of the step


def test_shift_and_scale_move_the_channel_in_time():
    tr = track()
    moved = edits.shift(tr, "jaw", 0.5)
    step = lambda c: tr.times_ns[np.argmax(c > 1.0)] / 1e9  # noqa: E731
    assert step(moved.channels["jaw"]) == pytest.approx(1.55, abs=1.5 / FPS)
    slow = edits.scale(tr, "jaw", 1.5)
    assert step(slow.channels["jaw"]) == pytest.approx(1.55, abs=1.5 / FPS)
    with pytest.raises(Exception, match="channel AU9: not in the take"):
        edits.shift(tr, "AU9", 1.0)


def test_csv_round_trip_is_exact_and_bad_rows_name_their_line(tmp_path):
    tr = track()
    path = edits.export_csv(tr, "AU12", tmp_path / "au12.csv")
    back = edits.import_csv(tr.copy(channels={"jaw": tr.channels["jaw"]}), "AU12", path)
    assert np.array_equal(back.channels["AU12"], tr.channels["AU12"])
    bad = tmp_path / "bad.csv"
    bad.write_text("t_s,AU12\n0,0.1\n0.5,x\n")
    with pytest.raises(Exception, match=r"bad.csv:3: value: 'x' is not a number"):
        edits.read_csv(bad)


def test_take_commands_write_new_takes_and_never_change_the_take(tmp_path, capsys):
    base = write_track_take(tmp_path / "base.jsonl", track(), origin_ns=10**12)
    digest = hashlib.sha256(base.read_bytes()).hexdigest()
    assert main(["take", "thin", str(base), "AU12", "--error", "0.02", "--out", str(tmp_path / "thin.jsonl")]) == 0
    assert main(["take", "shift", str(base), "jaw", "0.25", "--out", str(tmp_path / "shift.jsonl")]) == 0
    assert main(["take", "export", str(base), "AU12", "--csv", str(tmp_path / "a.csv")]) == 0
    assert main(["take", "import", str(tmp_path / "shift.jsonl"), "AU12", str(tmp_path / "a.csv"),
                 "--out", str(tmp_path / "both.jsonl")]) == 0
    assert main(["take", "thin", str(base), "AU12", "--out", str(base)]) == 2
    assert hashlib.sha256(base.read_bytes()).hexdigest() == digest
    both = track_from_take(tmp_path / "both.jsonl")
    assert np.array_equal(both.channels["AU12"], track().channels["AU12"])
    assert both.sources["AU12"]["from"] == "csv" and both.sources["jaw"]["edit"] == "shift"
    thin = track_from_take(tmp_path / "thin.jsonl")
    assert thin.sources["AU12"]["edit"] == "thin"
    assert main(["take", "channels", str(tmp_path / "thin.jsonl")]) == 0
    assert '"edit": "thin"' in capsys.readouterr().out


LOOP_MAPPING = """
name = "loop"
face = "default"
[devices]
pots = { spec = "sim:serial?protocol=text&script=demo", profile = "arduino-six-pots" }
[[binding]]
control = "pots.pot1"
target = "AU12"
"""


def test_loop_rehearsal_keeps_each_pass_and_one_is_chosen(tmp_path, capsys):
    base = write_track_take(tmp_path / "base.jsonl", track(), origin_ns=10**12)
    mapping = tmp_path / "map.toml"
    mapping.write_text(LOOP_MAPPING)
    new = tmp_path / "new.jsonl"
    assert main(["live", "--mapping", str(mapping), "--play", str(base), "--arm", "AU12", "--loop", "0.5:1.0",
                 "--seconds", "1.3", "--record", str(new), "--headless", "--quiet", "--fps", "30",
                 "--resolution", "2000"]) == 0
    assert main(["take", "list", str(new)]) == 0
    listed = capsys.readouterr().out
    assert "pass 1:" in listed and "pass 2:" in listed and "pass 3:" in listed and "live: AU12" in listed
    one, two = track_from_take(tmp_path / "new.pass-1.jsonl"), track_from_take(tmp_path / "new.pass-2.jsonl")
    played = track()
    for t in (0.2, 1.5):  # outside the section: the played take
        assert one.value("AU12", int(t * 1e9)) == played.value("AU12", int(t * 1e9))
    inside = int(0.75 * 1e9)
    assert one.value("AU12", inside) != played.value("AU12", inside)
    assert one.value("AU12", inside) != two.value("AU12", inside)  # the box moved on: passes differ
    assert one.value("jaw", 1.5e9) == played.value("jaw", 1.5e9)
    assert main(["take", "choose", str(new), "1"]) == 0
    assert new.read_bytes() == (tmp_path / "new.pass-1.jsonl").read_bytes()
    assert main(["take", "choose", str(new), "9"]) == 2
