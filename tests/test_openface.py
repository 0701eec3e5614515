"""OpenFace 2.0 CSV import (raw and cleaned) and the OpenFace-named AU CSV export."""
from __future__ import annotations

import csv

import pytest

from fas_control.errors import FasError
from fas_control.logs.export import OPENFACE_AUS, openface_intensities, write_openface_csv
from fas_control.logs.openface import read_openface, seconds_to_ns
from fas_control.logs.replay import is_au_stream

KNOWN = {1, 2, 4, 5, 6, 7, 9, 10, 12, 14, 15, 17, 20, 23, 25, 26}  # a library without AU45


def _fixture_rows(path):
    rows = list(csv.reader(open(path, newline=""), skipinitialspace=True))
    return rows[0], rows[1:]


def _state_at(take, t_ns):
    """AU number -> value after the events up to t_ns (the last value of each control wins)."""
    return {e.control[2:].lstrip("0"): e.value for e in take.events if e.t_ns <= t_ns}


def test_fixture_values_and_times(fixtures_dir):
    path = fixtures_dir / "openface-demo.csv"
    take = read_openface(path, known_aus=KNOWN)
    columns, rows = _fixture_rows(path)
    col = {c: i for i, c in enumerate(columns)}
    assert is_au_stream(take)
    assert take.records[-1] == {"type": "end", "t_ns": 19_560_000_000}
    assert take.header["fps"] == 25.0
    for row in (rows[0], rows[137], rows[-1]):
        t = seconds_to_ns(row[col["timestamp"]])
        aus = _state_at(take, t)
        for n in KNOWN:
            assert aus[str(n)] == pytest.approx(float(row[col[f"AU{n:02d}_r"]]) / 5)
    assert all(0.0 <= e.value <= 1.0 for e in take.events)
    assert {e.device for e in take.events} == {"openface"}


def test_unknown_au_reported_once_and_ignored(fixtures_dir):
    take = read_openface(fixtures_dir / "openface-demo.csv", known_aus=KNOWN)
    assert not any(e.control == "AU45" for e in take.events)
    assert [p for p in take.problems if "AU45" in p] == [f"{fixtures_dir / 'openface-demo.csv'}:1: AU45_r: AU45 is not in the face's AU library; ignored"]
    everything = read_openface(fixtures_dir / "openface-demo.csv")
    assert any(e.control == "AU45" for e in everything.events)


def _write_csv(path, header, rows, sep=", "):
    path.write_text("\n".join(sep.join(map(str, r)) for r in [header] + rows) + "\n")


def test_bad_frames_hold_last_good_values(tmp_path):
    header = ["frame", "face_id", "timestamp", "confidence", "success", "AU12_r", "AU12_c"]
    rows = [[1, 0, "0.000", 0.98, 1, 2.5, 1], [2, 0, "0.040", 0.98, 0, 0.0, 0],
            [3, 0, "0.080", 0.20, 1, 4.0, 1], [4, 0, "0.120", 0.90, 1, 5.0, 1]]
    _write_csv(tmp_path / "of.csv", header, rows)
    take = read_openface(tmp_path / "of.csv")
    assert [(e.t_ns, e.control, e.value) for e in take.events] == [(0, "AU12", 0.5), (120_000_000, "AU12", 1.0)]
    assert any("2 frames with success 0 or confidence" in p for p in take.problems)


def test_cleaned_form_without_extra_columns(tmp_path):
    _write_csv(tmp_path / "clean.csv", ["timestamp", "AU01_r", "AU06_r"], [["0.0", 1.0, 0.0], ["0.5", 1.0, 3.0]], sep=",")
    take = read_openface(tmp_path / "clean.csv")
    assert [(e.t_ns, e.control, e.raw) for e in take.events] == [(0, "AU01", 1.0), (0, "AU06", 0.0),
                                                                  (500_000_000, "AU06", 3.0)]
    assert take.problems == []


def test_not_openface_refused(tmp_path):
    _write_csv(tmp_path / "x.csv", ["a", "b"], [[1, 2]])
    with pytest.raises(FasError, match="x.csv:1: no AU intensity columns"):
        read_openface(tmp_path / "x.csv")
    _write_csv(tmp_path / "y.csv", ["AU01_r"], [[1]])
    with pytest.raises(FasError, match="y.csv:1: timestamp"):
        read_openface(tmp_path / "y.csv")


def test_exact_decimal_times():
    assert seconds_to_ns("19.560") == 19_560_000_000
    assert seconds_to_ns("0.1") == 100_000_000
    assert seconds_to_ns(" 3.000000001") == 3_000_000_001


def test_sides_combine_into_one_openface_value():
    values = openface_intensities({"12": 0.2, "L12": 0.4, "4": 0.9, "R6": 1.0, "xx": 3})
    assert values[12] == pytest.approx(5 * (0.6 + 0.2) / 2)
    assert values[4] == pytest.approx(4.5)
    assert values[6] == pytest.approx(2.5)
    assert set(values) == {4, 6, 12}


def test_export_reads_back_as_openface(tmp_path, fixtures_dir):
    source = read_openface(fixtures_dir / "openface-demo.csv", known_aus=KNOWN)
    frames = [(k, k * 40_000_000, _state_at(source, k * 40_000_000)) for k in range(490)]
    n = write_openface_csv(tmp_path / "out.csv", frames, 0)
    assert n == 490
    text = (tmp_path / "out.csv").read_text().splitlines()
    assert text[0].startswith("frame, face_id, timestamp, confidence, success, AU01_r")
    assert all(f"AU{a:02d}_r" in text[0] for a in OPENFACE_AUS)
    again = read_openface(tmp_path / "out.csv", known_aus=KNOWN)
    columns, rows = _fixture_rows(fixtures_dir / "openface-demo.csv")
    col = {c: i for i, c in enumerate(columns)}
    for k in (0, 250, 489):
        aus = _state_at(again, k * 40_000_000)
        for a in KNOWN:
            assert aus[str(a)] == pytest.approx(float(rows[k][col[f"AU{a:02d}_r"]]) / 5, abs=1e-3)


def test_export_command_writes_openface_csv_from_an_openface_source(tmp_path, fixtures_dir, waters_dir):
    from fas_control.cli import main

    out = tmp_path / "aus.csv"
    rc = main(["export", str(fixtures_dir / "openface-demo.csv"), "--openface", str(out), "--face",
               f"waters:{waters_dir}", "--fps", "25", "--quiet"])
    assert rc == 0
    columns, rows = _fixture_rows(out)
    source_columns, source_rows = _fixture_rows(fixtures_dir / "openface-demo.csv")
    assert len(rows) == len(source_rows) == 490
    col, src = {c: i for i, c in enumerate(columns)}, {c: i for i, c in enumerate(source_columns)}
    for k in (0, 100, 489):
        assert rows[k][col["timestamp"]] == source_rows[k][src["timestamp"]]
        assert float(rows[k][col["AU12_r"]]) == pytest.approx(float(source_rows[k][src["AU12_r"]]), abs=1e-3)


def _prescaled(tmp_path, divide_by=5.0):
    """An OpenFace-shaped CSV whose AUxx_r columns were divided by 5 (as FACSvatar's filter writes)."""
    header = ["frame", "timestamp", "confidence", "success", "AU01_r", "AU06_r", "AU12_r", "AU26_r"]
    rows = [[k + 1, f"{k * 0.04:.3f}", 0.98, 1, *(round(v * k / 10 / divide_by, 3) for v in (2.0, 3.5, 5.0, 1.5))]
            for k in range(11)]
    _write_csv(tmp_path / "scaled.csv", header, rows)
    return tmp_path / "scaled.csv"


def test_prescaled_file_is_detected_and_said_once(tmp_path):
    take = read_openface(_prescaled(tmp_path))
    last = {e.control: e.value for e in take.events}
    assert last["AU12"] == pytest.approx(1.0) and last["AU06"] == pytest.approx(0.7)  # was 0.2 and 0.14
    notes = [p for p in take.problems if "already scaled" in p]
    assert len(notes) == 1 and "4 AUs move" in notes[0] and "--openface-scale 5" in notes[0]
    assert take.header["source"]["scale"] == 1


def test_openface_scale_sets_it(tmp_path):
    forced = read_openface(_prescaled(tmp_path), scale=5)
    assert max(e.value for e in forced.events) == pytest.approx(0.2)
    assert not any("already scaled" in p for p in forced.problems)
    normal = read_openface(_prescaled(tmp_path, divide_by=1.0))  # intensities up to 5: OpenFace's own scale
    assert max(e.value for e in normal.events) == pytest.approx(1.0) and normal.problems == []
    with pytest.raises(FasError, match="scale 3: expected 1 or 5"):
        read_openface(_prescaled(tmp_path), scale=3)


def test_one_quiet_au_is_not_mistaken_for_a_prescaled_file(tmp_path):
    _write_csv(tmp_path / "q.csv", ["timestamp", "AU12_r"], [["0.0", 0.5], ["0.5", 0.8]], sep=",")
    assert [e.value for e in read_openface(tmp_path / "q.csv").events] == [pytest.approx(0.1), pytest.approx(0.16)]


def test_replay_command_takes_openface_scale(tmp_path, capsys):
    from fas_control.cli import main

    path = _prescaled(tmp_path)
    assert main(["replay", str(path), "--openface-scale", "5", "--out", str(tmp_path / "f"), "--fps", "5",
                 "--size", "64", "--quiet"]) == 0
    assert main(["replay", str(path), "--out", str(tmp_path / "g"), "--fps", "5", "--size", "64"]) == 0
    assert "already scaled" in capsys.readouterr().err


def test_a_mapping_accepts_the_openface_scheme_take_headers_write(tmp_path):
    from fas_control.mapping import parse_mapping

    (alias, spec), = read_openface(_prescaled(tmp_path)).header["devices"].items()
    assert spec == "openface:scaled.csv"
    mapping = parse_mapping(f'[devices]\n{alias} = {{ spec = "{spec}" }}\n'
                            f'[[binding]]\ncontrol = "{alias}.AU12"\ntarget = "AU12"\n', "m.toml")
    assert mapping.devices[alias].spec == spec  # was: unknown scheme 'openface'
