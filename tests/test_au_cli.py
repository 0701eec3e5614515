"""`fas-control au ...` and `fas-control expression ...` through fas_control.cli.main."""
from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import pytest

from fas_control.cli import main
from fas_control.facs import load_library
from fas_control.facs import faces as facs_faces

REPO = Path(__file__).resolve().parent.parent
MUSCLES = ["zyg_left", "zyg_right", "oris"]

LIBRARY_TEXT = """\
rig = "toy"

[au.12]
name = "Lip Corner Puller"
muscles = { zyg_left = 1.5, zyg_right = 1.5 }

[au.26]
name = "Jaw Drop"
jaw = 3.0
"""


@pytest.fixture
def lib_path(tmp_path) -> Path:
    path = tmp_path / "toy.toml"
    path.write_text(LIBRARY_TEXT)
    return path


@pytest.fixture
def toy_face(monkeypatch):
    """Stand in for the face model: only the muscle names matter to set/record."""
    deformer = SimpleNamespace(muscle_names=MUSCLES, sides={"zyg_left": "left", "zyg_right": "right",
                                                             "oris": "centre"})
    monkeypatch.setattr(facs_faces, "load_deformer", lambda spec, resolution=None: (None, None, deformer))
    import fas_control.commands.au as au_command

    monkeypatch.setattr(au_command, "load_deformer", lambda spec, resolution=None: (None, None, deformer))
    return deformer


def test_au_list(lib_path, capsys):
    assert main(["au", "list", "--library", str(lib_path)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert "rig toy, 2 AUs" in out[0]
    assert out[1].split()[:4] == ["12", "Lip", "Corner", "Puller"] and "zyg_left=1.5" in out[1]
    assert out[2].split()[0] == "26" and "jaw=3" in out[2]


def test_au_show(lib_path, capsys):
    assert main(["au", "show", "26", "--library", str(lib_path)]) == 0
    out = capsys.readouterr().out
    assert "AU 26: Jaw Drop" in out and "jaw" in out and "3" in out
    assert main(["au", "show", "1", "--library", str(lib_path)]) == 2
    assert "AU 1 is not in the library" in capsys.readouterr().err


def test_au_set_changes_library(lib_path, toy_face, capsys):
    assert main(["au", "set", "12", "zyg_left=0.8", "oris=0.3", "name=Smile", "--face", "toy",
                 "--library", str(lib_path)]) == 0
    entry = load_library(lib_path).aus[12]
    assert entry.name == "Smile" and entry.muscles == {"zyg_left": 0.8, "zyg_right": 1.5, "oris": 0.3}
    assert Path(str(lib_path) + ".bak").read_text() == LIBRARY_TEXT


def test_au_record_replaces_au(lib_path, toy_face):
    assert main(["au", "record", "12", "oris=1.1", "jaw=0.5", "--face", "toy", "--library", str(lib_path)]) == 0
    entry = load_library(lib_path).aus[12]
    assert entry.muscles == {"oris": 1.1} and entry.jaw == 0.5 and entry.name == "Lip Corner Puller"


@pytest.mark.parametrize("argv, message", [
    (["au", "set", "65", "zyg_left=1"], "outside 1..64"),
    (["au", "set", "12", "zyg_left=2.5"], "must be a number 0.0..2.0"),
    (["au", "set", "12", "jaw=5"], "must be a number 0.0..4.0"),
    (["au", "set", "12", "nose=1"], "unknown muscle"),
    (["au", "set", "12", "zyg_left"], "expected NAME=VALUE"),
    (["au", "set", "12", "zyg_left=lots"], "not a number"),
    (["au", "record", "0", "oris=1"], "outside 1..64"),
    (["au", "delete", "7"], "AU 7 is not in the library"),
    (["au", "show", "x"], "not a whole number"),
])
def test_au_commands_reject_bad_input_and_write_nothing(lib_path, toy_face, capsys, argv, message):
    before = lib_path.read_bytes()
    assert main(argv + ["--face", "toy", "--library", str(lib_path)]) == 2
    err = capsys.readouterr().err
    assert message in err and err.startswith("fas-control: error: ") and len(err.strip().splitlines()) == 1
    assert lib_path.read_bytes() == before and sorted(p.name for p in lib_path.parent.iterdir()) == ["toy.toml"]


def test_au_record_into_a_new_library_needs_the_face(tmp_path, toy_face, capsys):
    path = tmp_path / "new.toml"
    assert main(["au", "record", "12", "zyg_left=1", "--library", str(path)]) == 2
    assert "new library: give --face SPEC" in capsys.readouterr().err and not path.exists()
    assert main(["au", "record", "12", "zyg_left=1", "--face", "toy", "--library", str(path)]) == 0
    library = load_library(path)
    assert library.rig == "toy" and library.aus[12].muscles == {"zyg_left": 1.0}


def test_au_delete(lib_path, capsys):
    assert main(["au", "delete", "26", "--library", str(lib_path)]) == 0
    assert sorted(load_library(lib_path).aus) == [12]
    assert "deleted AU 26 (Jaw Drop)" in capsys.readouterr().out


def test_au_list_reports_config_error_with_line(lib_path, capsys):
    lib_path.write_text(LIBRARY_TEXT.replace("jaw = 3.0", "jaw = 9.0"))
    assert main(["au", "list", "--library", str(lib_path)]) == 2
    assert f"{lib_path}:9: au.26.jaw: must be a number 0.0..4.0" in capsys.readouterr().err


def test_au_list_shipped_default_library(capsys):
    assert main(["au", "list"]) == 0
    numbers = [int(line.split()[0]) for line in capsys.readouterr().out.splitlines()[1:]]
    assert numbers == [1, 2, 4, 5, 6, 7, 9, 10, 12, 14, 15, 16, 17, 20, 23, 24, 25, 26, 27, 43, 45, 46]


# --- with the real face model and renderer ---------------------------------------------------------

def test_au_set_checks_names_against_the_real_default_rig(tmp_path, capsys):
    path = tmp_path / "default.toml"
    path.write_bytes((REPO / "configs" / "au" / "default.toml").read_bytes())
    before = path.read_bytes()
    assert main(["au", "set", "12", "zygomatic_major_lft=1.0", "--library", str(path)]) == 2
    assert "unknown muscle" in capsys.readouterr().err and path.read_bytes() == before
    assert main(["au", "set", "12", "zygomatic_major_left=0.7", "--library", str(path)]) == 0
    assert load_library(path).aus[12].muscles["zygomatic_major_left"] == 0.7


def test_expression_out_npz_matches_deform_arrays(tmp_path):
    import numpy as np

    out = tmp_path / "smile.npz"
    assert main(["expression", "6+12", "--face", "default", "--out", str(out)]) == 0
    data = np.load(out)
    assert data["rest"].dtype == np.float64 and data["deformed"].dtype == np.float64
    assert data["faces"].dtype.kind == "i" and data["faces"].shape[1] == 3
    assert data["rest"].shape == data["deformed"].shape
    moved = np.linalg.norm(data["deformed"] - data["rest"], axis=1)
    assert moved.max() > 0.05 and (moved > 1e-6).sum() < len(moved)  # a smile, not a global shift


def test_expression_forms_give_the_same_face(tmp_path):
    import numpy as np

    arrays = []
    for i, text in enumerate(["12", "{12: 1.0}", "L12+R12", "12E"]):
        out = tmp_path / f"e{i}.npz"
        assert main(["expression", text, "--out", str(out)]) == 0
        arrays.append(np.load(out)["deformed"])
    for other in arrays[1:]:
        assert np.allclose(other, arrays[0])
    out = tmp_path / "openface.npz"
    assert main(["expression", "{12: 5}", "--scale", "openface", "--out", str(out)]) == 0
    assert np.allclose(np.load(out)["deformed"], arrays[0])
    out = tmp_path / "weak.npz"
    assert main(["expression", "12A", "--out", str(out)]) == 0
    assert not np.allclose(np.load(out)["deformed"], arrays[0])


def test_expression_emotion_preset_warns_about_missing_au(tmp_path, capsys):
    emotions = tmp_path / "emotions.toml"
    emotions.write_text('[emotion]\nodd = "1+2+44"\n')
    out = tmp_path / "odd.npz"
    assert main(["expression", "odd", "--emotions", str(emotions), "--out", str(out)]) == 0
    assert "AU 44" in capsys.readouterr().out and out.exists()


@pytest.mark.parametrize("face", ["default", "waters"])
@pytest.mark.parametrize("preset", ["happiness", "sadness", "surprise", "fear", "anger", "disgust", "contempt"])
def test_shipped_presets_print_no_warning(tmp_path, capsys, request, face, preset):
    if face == "waters":
        face = f"waters:{request.getfixturevalue('waters_dir')}"
    assert main(["expression", preset, "--face", face, "--out", str(tmp_path / "x.npz")]) == 0
    captured = capsys.readouterr()
    assert "warning" not in captured.out + captured.err


@pytest.mark.parametrize("text, message", [("6+44", "has no AU 44"), ("6++12", "empty term"), ("12Z", "'Z'")])
def test_expression_rejects_bad_or_missing(tmp_path, capsys, text, message):
    out = tmp_path / "x.npz"
    assert main(["expression", text, "--out", str(out)]) == 2
    assert message in capsys.readouterr().err and not out.exists()


def test_expression_render_png(tmp_path):
    from PIL import Image

    out = tmp_path / "smile.png"
    assert main(["expression", "6+12", "--render", str(out), "--width", "96", "--height", "80"]) == 0
    image = Image.open(out)
    assert image.size == (96, 80)


@pytest.mark.parametrize("face", ["default", "waters"])
def test_au_sheet_has_a_cell_per_au(tmp_path, request, face):
    from PIL import Image

    from fas_control.render.sheet import grid_shape

    if face == "waters":
        face = f"waters:{request.getfixturevalue('waters_dir')}"
    out = tmp_path / f"{face[:6]}.png"
    assert main(["au", "sheet", "--face", face, "--out", str(out), "--size", "48"]) == 0
    library = load_library(REPO / "configs" / "au" / f"{face.split(':')[0]}.toml")
    rows, columns = grid_shape(len(library.aus) + 1, None)
    width, height = Image.open(out).size
    assert width > columns * 48 and height > rows * 48
    assert width < (columns + 1) * 48 + 8 * columns + 64
