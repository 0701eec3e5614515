"""Hostile take logs (issue 15.5, 15.6, 14.8): every value read from a log is range-checked and a bad
record is skipped and counted; paths in a header are never opened on their own; a take replays
with the AU library, rig and emotions it embeds."""
from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from fas_control.errors import FasError
from fas_control.events import ControlEvent
from fas_control.logs import TakeWriter, make_header, read_take
from fas_control.logs.format import face_files
from fas_control.logs.replay import build_pipeline, frame_count
from fas_control.paths import config_path
from fas_control.pipeline import Pipeline

NS = 1_000_000_000
START = 5 * NS
MAPPING = '[devices]\nbox = "sim:serial?protocol=text&script=idle"\n[[binding]]\ncontrol = "box.pot0"\ntarget = "AU12"\n'


def fas(*args, timeout=120):
    return subprocess.run([sys.executable, "-m", "fas_control.cli", *args], capture_output=True, text=True,
                          timeout=timeout)


def write_log(path: Path, records, **header) -> Path:
    head = make_header(start_ns=START, mapping_path="m.toml", mapping_text=MAPPING, fps=30.0, resolution=1000,
                       **header)
    lines = [json.dumps(head)] + [r if isinstance(r, str) else json.dumps(r) for r in records]
    path.write_text("\n".join(lines) + "\n")
    return path


def event(t_ns, value=0.5):
    return {"type": "event", "t_ns": t_ns, "device": "box", "control": "pot0", "raw": 512, "value": value,
            "kind": "abs"}


def steady():
    return [event(START + i * NS // 10, (i % 10) / 10) for i in range(10)] + [{"type": "end", "t_ns": START + NS}]


def test_an_event_from_the_far_future_is_skipped_and_counted(tmp_path):
    log = write_log(tmp_path / "t.jsonl", steady() + [event(10**30), event(START + 10**20)])
    take = read_take(log)
    assert len(take.events) == 10
    assert sum("event record skipped: t_ns" in p for p in take.problems) == 2
    assert frame_count(take, 30.0, exact=False) == 31  # one second, not 6e22 frames
    out = tmp_path / "aus.csv"
    result = fas("export", str(log), "--openface", str(out))
    assert result.returncode == 0, result.stderr
    assert len(out.read_text().splitlines()) == 32 and "Traceback" not in result.stderr


def test_a_bad_frame_record_and_a_bad_header_fps_are_skipped(tmp_path):
    log = write_log(tmp_path / "t.jsonl", steady() + [{"type": "frame", "k": -5, "t_ns": START},
                                                      {"type": "start", "t_ns": START, "fps": -30}])
    with open(log, "r+") as fh:  # a header fps of -30
        lines = fh.read().splitlines()
        head = json.loads(lines[0])
        head["fps"] = -30
        fh.seek(0)
        fh.write("\n".join([json.dumps(head)] + lines[1:]) + "\n")
        fh.truncate()
    take = read_take(log)
    assert "fps" not in take.header
    assert any("header: fps -30 must be a number above 0" in p for p in take.problems)
    assert any("frame record skipped: k must be a frame index" in p for p in take.problems)
    assert any("start record skipped: fps -30" in p for p in take.problems)
    result = fas("replay", str(log), "--out", str(tmp_path / "frames"), "--size", "32", "--grid", timeout=120)
    assert result.returncode == 0, result.stderr
    assert len(list((tmp_path / "frames").glob("*.png"))) == 31  # the default 30 fps over one second


def test_a_deeply_nested_line_is_a_corrupt_record_not_a_traceback(tmp_path):
    log = write_log(tmp_path / "t.jsonl", steady()[:5] + ["[" * 100_000 + "]" * 100_000] + steady()[5:])
    take = read_take(log)
    assert len(take.events) == 10
    assert any(":7: corrupted record skipped (nested too deeply)" in p for p in take.problems)
    result = fas("export", str(log), "--openface", str(tmp_path / "a.csv"))
    assert result.returncode == 0 and "RecursionError" not in result.stderr


def test_many_bad_records_give_a_bounded_list_of_problems(tmp_path):
    log = write_log(tmp_path / "t.jsonl", steady() + [event(10**30)] * 5000)
    take = read_take(log)
    assert len(take.problems) == 51 and take.problems[-1].endswith("... and 4950 more records skipped")


def test_header_paths_are_never_opened(tmp_path):
    secret = tmp_path / "secret.toml"
    secret.write_text("[au.12]\nzygomatic_major_left = 2.0\n")
    take_path = write_log(tmp_path / "t.jsonl", steady(), rig_path=str(secret), library_path=str(secret))
    pipeline, _ = build_pipeline(read_take(take_path))
    assert pipeline.library_path != secret and Path(pipeline.rig.path) != secret
    for face in (f"mesh:{secret}", f"waters:{tmp_path}"):
        with pytest.raises(FasError, match="is read from files; give --face"):
            build_pipeline(read_take(write_log(tmp_path / "f.jsonl", steady(), face=face)))
    head = make_header(start_ns=START, mapping_path="/etc/passwd")  # a path, no text
    head["mapping"] = {"path": "/etc/passwd", "sha256": None, "text": None}
    (tmp_path / "p.jsonl").write_text(json.dumps(head) + "\n" + json.dumps(event(START)) + "\n")
    result = fas("replay", str(tmp_path / "p.jsonl"), "--out", str(tmp_path / "x"))
    assert result.returncode != 0 and "holds no copy of it; give --mapping" in result.stderr
    assert "root:" not in result.stderr and "Traceback" not in result.stderr


def test_a_take_replays_with_the_au_library_it_recorded(tmp_path):
    library = tmp_path / "default.toml"
    shutil.copy(config_path("au", "default.toml"), library)
    mapping = tmp_path / "m.toml"
    mapping.write_text(MAPPING)
    live = Pipeline.build("default", mapping_path=mapping, resolution=1000, library_path=library)
    header = make_header(start_ns=START, mapping_path=str(mapping), resolution=1000,
                         face_files=face_files(live))
    with TakeWriter(tmp_path / "take.jsonl", header) as writer:
        writer.write(ControlEvent(START + 1, "box", "pot0", 800, 0.8))
    live.feed(ControlEvent(START + 1, "box", "pot0", 800, 0.8))
    recorded = live.activations()
    library.write_text(library.read_text().replace("[au.12]", "[au.12]\nbuccinator_left = 0.9\n", 1)
                       if "buccinator_left" in live.deformer.muscle_names else "[au]\n")  # `au set` after the take
    take = read_take(tmp_path / "take.jsonl")
    assert take.header["face_files"]["library"]["path"] == str(library)
    replayed, notes = build_pipeline(take)
    replayed.feed(take.events[0])
    assert replayed.activations() == recorded
    assert replayed.library_path != library
