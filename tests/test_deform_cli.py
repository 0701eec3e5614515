"""`fas-control deform`: outputs, the --set contract, and one-line errors."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh

from fas_control.cli import main
from fas_control.model import Deformer, load_face

REPO = Path(__file__).resolve().parent.parent
EXE = REPO / ".venv" / "bin" / "fas-control"


def run_cli(args, capsys):
    rc = main(args)
    captured = capsys.readouterr()
    return rc, captured.out, captured.err


def test_npz_holds_rest_deformed_faces(waters_dir, tmp_path, capsys):
    out = tmp_path / "x.npz"
    rc, _, err = run_cli(["deform", "--face", f"waters:{waters_dir}", "--set", "orbicularis_oris=1.5",
                          "--set", "R_Zygomatic_Major=1.0", "--set", "jaw=3", "--combine", "sequential",
                          "--variant", "paper", "--out", str(out)], capsys)
    assert rc == 0, err
    data = np.load(out)
    face, rig = load_face(f"waters:{waters_dir}")
    expected = Deformer(face, rig, "sequential", "paper").deform({"orbicularis_oris": 1.5, "R_Zygomatic_Major": 1.0}, 3.0)
    assert data["rest"].dtype == np.float64 and data["deformed"].dtype == np.float64
    assert np.issubdtype(data["faces"].dtype, np.integer)
    np.testing.assert_array_equal(data["rest"], face.vertices)
    np.testing.assert_array_equal(data["deformed"], expected)
    np.testing.assert_array_equal(data["faces"], face.faces)
    assert np.abs(data["deformed"] - data["rest"]).max() > 0.05


@pytest.mark.parametrize("suffix", [".obj", ".ply", ".glb"])
def test_mesh_exports_keep_vertex_order(waters_dir, tmp_path, capsys, suffix):
    out = tmp_path / f"x{suffix}"
    rc, _, err = run_cli(["deform", "--face", f"waters:{waters_dir}", "--set", "frontalis_sheet_left=2",
                          "--out", str(out)], capsys)
    assert rc == 0, err
    mesh = trimesh.load(str(out), force="mesh", process=False)
    face, rig = load_face(f"waters:{waters_dir}")
    expected = Deformer(face, rig).deform({"frontalis_sheet_left": 2.0})
    assert len(mesh.vertices) == len(expected)
    np.testing.assert_allclose(mesh.vertices, expected, atol=1e-5)


def test_mesh_face_with_sidecar_landmarks_and_rig(waters_dir, tmp_path, capsys):
    face, _ = load_face(f"waters:{waters_dir}")
    obj = tmp_path / "head.obj"
    trimesh.Trimesh(face.vertices * 2.0, face.faces, process=False).export(str(obj))
    names = list(face.landmarks)
    lines = [f"{n} = {face.landmarks[n]}" for n in names[:-1]]
    last = face.vertices[face.landmarks[names[-1]]] * 2.0 + 0.001
    lines.append(f"{names[-1]} = [{last[0]}, {last[1]}, {last[2]}]")  # snapped to the nearest vertex
    Path(str(obj) + ".landmarks.toml").write_text("\n".join(lines) + "\n")
    rig = tmp_path / "rig.toml"
    rig_text = (REPO / "configs" / "rigs" / "waters.toml").read_text()
    rig_text = rig_text.replace('linear_from = "muscle.dat"', "")  # the 18 linear muscles stay out
    marks = "\n".join(f"{n} = [{', '.join(repr(float(c)) for c in face.vertices[i])}]" for n, i in face.landmarks.items())
    # a rig in the Waters frame, aligned to the scaled mesh through its landmark table
    head, body = rig_text.split("[[muscle]]", 1)
    rig.write_text(head + f"[landmarks]\n{marks}\n\n[[muscle]]" + body)
    out = tmp_path / "x.npz"
    rc, _, err = run_cli(["deform", "--face", f"mesh:{obj}", "--rig", str(rig), "--set", "orbicularis_oris=1",
                          "--out", str(out)], capsys)
    assert rc == 0, err
    data = np.load(out)
    ref = Deformer(face, load_face(f"waters:{waters_dir}")[1]).deform({"orbicularis_oris": 1.0})
    np.testing.assert_allclose(data["deformed"], 2.0 * ref, atol=1e-9)   # equivariant under scale 2


@pytest.mark.parametrize("args, words", [
    (["--set", "no_such_muscle=1"], "unknown muscle 'no_such_muscle'"),
    (["--set", "orbicularis_oris=2.5"], "muscle 'orbicularis_oris': value 2.5 is outside the range 0.0-2.0"),
    (["--set", "jaw=-1"], "jaw: value -1 is outside the range 0.0-4.0"),
    (["--set", "orbicularis_oris=lots"], "is not a number"),
    (["--set", "orbicularis_oris"], "expected NAME=VALUE"),
    (["--out", "x.stl"], "unknown format '.stl'"),
])
def test_errors_are_one_line(waters_dir, tmp_path, capsys, args, words):
    base = ["deform", "--face", f"waters:{waters_dir}", "--out", str(tmp_path / "x.npz")]
    rc, _, err = run_cli(base + args, capsys)
    assert rc != 0
    assert words in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not (tmp_path / "x.npz").exists() or args[0] == "--out"


def test_missing_and_unreadable_files(tmp_path, capsys):
    bad = tmp_path / "bad.ply"
    bad.write_text("this is not a mesh")
    rig = tmp_path / "rig.toml"
    rig.write_text('name = "r"\n')
    cases = [
        (["--face", f"mesh:{tmp_path / 'none.obj'}", "--rig", str(rig)], "mesh file not found"),
        (["--face", f"mesh:{bad}", "--rig", str(rig)], "cannot read mesh"),
        (["--face", "waters:/no/such/folder"], "geoface folder not found"),
        (["--face", "blender:thing"], "unknown face spec"),
    ]
    for args, words in cases:
        rc, _, err = run_cli(["deform", *args, "--out", str(tmp_path / "x.npz")], capsys)
        assert rc != 0 and words in err and len(err.strip().splitlines()) == 1, err


def test_subprocess_exit_code_and_no_traceback(waters_dir, tmp_path):
    exe = [str(EXE)] if EXE.exists() else [sys.executable, "-m", "fas_control.cli"]
    proc = subprocess.run(exe + ["deform", "--face", f"waters:{waters_dir}", "--set", "orbicularis_oris=3",
                                 "--out", str(tmp_path / "x.npz")], capture_output=True, text=True, timeout=60)
    assert proc.returncode != 0
    assert "Traceback" not in proc.stderr and "0.0-2.0" in proc.stderr


@pytest.mark.render
def test_render_writes_a_png(waters_dir, tmp_path, capsys):
    from PIL import Image
    png = tmp_path / "x.png"
    rc, _, err = run_cli(["deform", "--face", f"waters:{waters_dir}", "--set", "jaw=4", "--out",
                          str(tmp_path / "x.npz"), "--render", str(png)], capsys)
    assert rc == 0, err
    image = np.asarray(Image.open(png).convert("RGB"))
    assert image.shape == (512, 512, 3) and image.std() > 5


def test_default_face_and_rig(tmp_path, capsys):
    pytest.importorskip("fas_control.model.faces.default")
    out = tmp_path / "d.npz"
    rc, _, err = run_cli(["deform", "--face", "default", "--resolution", "1000", "--set", "jaw=4",
                          "--set", "orbicularis_oris=1", "--out", str(out)], capsys)
    assert rc == 0, err
    data = np.load(out)
    assert data["rest"].shape == data["deformed"].shape and len(data["rest"]) > 500
    moved = np.linalg.norm(data["deformed"] - data["rest"], axis=1)
    assert moved.max() > 0.05 and (moved == 0).sum() > len(moved) // 4
    rc, _, err = run_cli(["deform", "--face", "default", "--resolution", "1000", "--out", str(out)], capsys)
    assert rc == 0 and np.array_equal(np.load(out)["deformed"], np.load(out)["rest"])


@pytest.mark.parametrize("suffix", [".obj", ".ply", ".glb"])
def test_mesh_exported_from_the_default_face_with_landmarks_and_default_rig(tmp_path, capsys, suffix):
    """`deform --out head.obj` of the default face, read back as mesh:PATH + landmarks + the default rig."""
    pytest.importorskip("fas_control.model.faces.default")
    head = tmp_path / f"head{suffix}"
    rc, _, err = run_cli(["deform", "--face", "default", "--resolution", "2000", "--out", str(head)], capsys)
    assert rc == 0, err
    face, rig = load_face("default", resolution=2000)
    landmarks = tmp_path / "head.landmarks.toml"
    landmarks.write_text("".join(f"{n} = {i}\n" for n, i in face.landmarks.items()))
    settings = {"zygomatic_major_left": 1.0, "orbicularis_oculi_right": 2.0, "frontalis_sheet_left": 1.5}
    args = [a for name, v in settings.items() for a in ("--set", f"{name}={v}")] + ["--set", "jaw=4"]
    out = tmp_path / "m.npz"
    rc, _, err = run_cli(["deform", "--face", f"mesh:{head}", "--landmarks", str(landmarks),
                          "--rig", str(REPO / "configs" / "rigs" / "default.toml"), *args, "--out", str(out)], capsys)
    assert rc == 0, err
    data = np.load(out)
    expected = Deformer(face, rig).deform(settings, jaw=4.0)
    assert data["deformed"].shape == expected.shape
    np.testing.assert_array_equal(data["faces"], face.faces)
    np.testing.assert_allclose(data["rest"], face.vertices, atol=1e-5)
    # a mesh file carries no parts: the teeth, tongue and mouth cavity follow the part rules only
    # on the default face itself, so compare the rest of the head
    from fas_control.model.deformer import part_vertices
    inner = np.concatenate([part_vertices(face, n) for n in ("mouth_inner", "teeth_upper", "teeth_lower", "tongue")])
    outer = np.setdiff1d(np.arange(len(face.vertices)), inner)
    np.testing.assert_allclose(data["deformed"][outer], expected[outer], atol=1e-4)
    assert np.abs(data["deformed"] - data["rest"]).max() > 0.05
