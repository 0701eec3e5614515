"""`fas-control check`: every shipped config passes; problems print as file:line: field: message, exit 1."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from fas_control.cli import main
from fas_control.commands.check import check_file

REPO = Path(__file__).resolve().parent.parent
SHIPPED = sorted((REPO / "configs").rglob("*.toml"))


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: str(p.relative_to(REPO / "configs")))
def test_every_shipped_config_passes_check(path, capsys):
    kind, problems = check_file(path)
    assert kind is not None and problems == []
    assert main(["check", str(path)]) == 0
    assert capsys.readouterr().out == f"{path}: ok ({kind})\n"


def test_shipped_configs_include_every_kind_we_ship():
    kinds = {check_file(p)[0] for p in SHIPPED}
    assert "mapping" in kinds and len(SHIPPED) >= 4


BAD_MAPPING = '''[devices]
box = { spec = "sim:midi" }

[[binding]]
control = "box.k1"
target = "AU12"
output = [1.0, 0.0]
smoothing = { beta = 0.1, d_cuttoff = 1.0 }

[[binding]]
control = "pad.k2"
target = "jaw"
'''


def test_bad_mapping_prints_every_problem_and_fails(tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text(BAD_MAPPING)
    assert main(["check", str(path)]) == 1
    lines = capsys.readouterr().out.splitlines()
    assert lines == [
        f"{path}:7: binding 'box.k1': output: ranges inverted: min 1 must be below max 0",
        f"{path}:8: binding 'box.k1': smoothing.d_cuttoff: unknown key (did you mean 'd_cutoff'?)",
        f"{path}:11: binding 'pad.k2': control: unknown device alias 'pad' (known: box)",
    ]


def test_check_dispatches_by_kind_and_folders(tmp_path, capsys):
    pytest.importorskip("fas_control.facs")
    (tmp_path / "lib.toml").write_text('rig = "waters"\n[au.99]\nname = "x"\n')
    (tmp_path / "emo.toml").write_text('[emotion]\nhappiness = "6+ZZ"\n')
    (tmp_path / "what.toml").write_text('foo = "bar"\n')
    (tmp_path / "good.toml").write_text('[devices]\nbox = { spec = "sim:midi" }\n[[binding]]\n'
                                        'control = "box.k1"\ntarget = "AU12"\n')
    assert main(["check", str(tmp_path)]) == 1
    out = capsys.readouterr().out.splitlines()
    assert f"{tmp_path / 'lib.toml'}:2: au.99: AU number must be 1..64" in out
    assert any(line.startswith(f"{tmp_path / 'emo.toml'}:2: emotion.happiness:") for line in out)
    assert any(line.startswith(f"{tmp_path / 'what.toml'}: cannot tell what kind") for line in out)
    assert f"{tmp_path / 'good.toml'}: ok (mapping)" in out


def test_mapping_checked_against_its_face(tmp_path, capsys):
    path = tmp_path / "face.toml"
    path.write_text('face = "no_such_face"\n[devices]\nbox = { spec = "sim:midi" }\n')
    assert main(["check", str(path)]) == 1
    assert capsys.readouterr().out.startswith(f"{path}:1: face: no rig or AU library for face 'no_such_face'")


def test_check_runs_as_a_program(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(BAD_MAPPING)
    exe = Path(sys.executable).with_name("fas-control")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "fas_control.cli"]
    done = subprocess.run(cmd + ["check", str(path)], capture_output=True, text=True, timeout=60)
    assert done.returncode == 1
    assert done.stdout.count(f"{path}:") == 3 and done.stderr == ""


AGREEING_LIBRARY = '''rig = "default"
[au.12]
muscles = { zygomatic_major_left = 1.0, zygomatic_major_right = 1.0 }
[au.14]
muscles = { buccinator_left = 1.0, buccinator_right = 1.0 }
'''


def _configs(tmp_path, emotions: str, library: str) -> tuple[Path, Path]:
    """A configs-like folder: emotions.toml beside au/default.toml."""
    (tmp_path / "au").mkdir()
    emo, lib = tmp_path / "emotions.toml", tmp_path / "au" / "default.toml"
    emo.write_text(emotions)
    lib.write_text(library)
    return emo, lib


def test_emotions_and_libraries_that_agree_pass(tmp_path, capsys):
    emo, lib = _configs(tmp_path, '[emotion]\nhappy = "12"\ncontempt = "R12A+R14A"\n', AGREEING_LIBRARY)
    assert main(["check", str(tmp_path)]) == 0
    assert capsys.readouterr().out.splitlines() == [f"{lib}: ok (au library)", f"{emo}: ok (emotions)"]


def test_a_preset_au_missing_from_a_library_fails_check_on_both_files(tmp_path, capsys):
    emo, lib = _configs(tmp_path, '[emotion]\nhappy = "12"\n# one side\ncontempt = "R12A+R14A"\nsad = "1+15"\n',
                        AGREEING_LIBRARY)
    assert main(["check", str(tmp_path)]) == 1
    out = capsys.readouterr().out.splitlines()
    assert f"{lib}:1: au: has no AU 1, 15, which the presets of {emo} use: sad (1+15)" in out
    assert any(line.startswith(f"{emo}:5: emotion.sad: uses AU 1, 15, which AU library {lib} (rig 'default') lacks")
               for line in out)
    assert not any("emotion.contempt" in line or "emotion.happy" in line for line in out)
    assert main(["check", str(emo)]) == 1 and main(["check", str(lib)]) == 1   # either file alone fails too


def test_shipped_emotions_agree_with_every_shipped_library(capsys):
    assert main(["check", str(REPO / "configs" / "emotions.toml")] +
                [str(p) for p in sorted((REPO / "configs" / "au").glob("*.toml"))]) == 0
