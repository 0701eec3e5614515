"""Renders of both shipped faces at rest and with a smile: a lit face on a background, kept in test-output/."""
from __future__ import annotations

import numpy as np
import pytest


pytestmark = pytest.mark.render

SIZE = 256
SMILE = {"default": {"zygomatic_major_left": 1.2, "zygomatic_major_right": 1.2},
         "waters": {"L_Zygomatic_Major": 1.2, "R_Zygomatic_Major": 1.2}}


@pytest.fixture(scope="module", params=["default", "waters"])
def posed(request):
    from fas_control.model import Deformer, load_face

    spec = "default" if request.param == "default" else f"waters:{request.getfixturevalue('waters_dir')}"
    face, rig = load_face(spec)
    deformer = Deformer(face, rig)
    return request.param, face, {"rest": face.vertices, "smile": deformer.deform(SMILE[request.param])}


def _render(face, vertices):
    from fas_control.render import Renderer

    with Renderer(face, SIZE, SIZE) as renderer:  # no offscreen OpenGL is a failure: CI installs Mesa
        return renderer.render(vertices)


def test_rest_and_smile_render_as_a_lit_face_on_a_background(posed, test_output):
    from fas_control.render import save_png

    name, face, poses = posed
    images = {}
    for pose, vertices in poses.items():
        image = _render(face, vertices)
        save_png(image, test_output / f"render_{name}_{pose}.png")
        assert image.shape == (SIZE, SIZE, 3) and image.dtype == np.uint8
        background = image[1, 1].astype(int)
        assert all(np.abs(image[y, x].astype(int) - background).max() <= 2 for y, x in [(1, -2), (-2, 1), (-2, -2)])
        covered = np.abs(image.astype(int) - background).sum(axis=2) > 30
        assert 0.2 < covered.mean() < 0.9, f"{name} {pose}: face covers {covered.mean():.0%} of the picture"
        assert covered[SIZE // 2, SIZE // 2]                        # the face is in the middle
        lum = (image.astype(float) @ [0.2126, 0.7152, 0.0722])[covered]
        assert lum.std() > 8 and lum.max() - lum.min() > 40, f"{name} {pose}: not shaded (flat colour)"
        images[pose] = image
    changed = np.abs(images["smile"].astype(int) - images["rest"].astype(int)).sum(axis=2) > 30
    assert changed.mean() > 0.002, f"{name}: the smile does not show in the picture"


# ---------------------------------------------------------------- --view / --zoom on the commands


def _png(path):
    from PIL import Image

    return np.asarray(Image.open(path).convert("RGB")).astype(int)


def _covered(image):
    from fas_control.render.scene import BACKGROUND

    return np.abs(image - np.round(np.asarray(BACKGROUND) * 255)).sum(axis=2) > 30


def test_expression_and_deform_render_the_asked_view_and_zoom(tmp_path):
    from fas_control.cli import main

    common = ["--face", "default", "--resolution", "3000"]
    for view in ("front", "profile"):
        assert main(["expression", "6+12", *common, "--width", "96", "--height", "96", "--view", view,
                     "--render", str(tmp_path / f"e_{view}.png")]) == 0
    assert main(["expression", "6+12", *common, "--width", "96", "--height", "96", "--zoom", "2",
                 "--render", str(tmp_path / "e_zoom.png")]) == 0
    front, profile, zoomed = (_png(tmp_path / f"e_{n}.png") for n in ("front", "profile", "zoom"))
    assert np.abs(front - profile).mean() > 3
    assert _covered(zoomed).mean() > 1.5 * _covered(front).mean()
    assert main(["deform", *common, "--set", "jaw=2", "--out", str(tmp_path / "d.npz"), "--view", "three-quarter",
                 "--render", str(tmp_path / "d.png")]) == 0
    assert main(["deform", *common, "--set", "jaw=2", "--out", str(tmp_path / "d.npz"),
                 "--render", str(tmp_path / "d_front.png")]) == 0
    assert np.abs(_png(tmp_path / "d.png") - _png(tmp_path / "d_front.png")).mean() > 3


def test_bad_view_or_zoom_is_a_usage_error(tmp_path, capsys):
    from fas_control.cli import main

    with pytest.raises(SystemExit) as exit_info:
        main(["expression", "12", "--view", "top", "--render", str(tmp_path / "x.png")])
    assert exit_info.value.code == 2
    with pytest.raises(SystemExit):
        main(["expression", "12", "--zoom", "-1", "--render", str(tmp_path / "x.png")])
    assert "zoom" in capsys.readouterr().err


def test_au_sheet_and_replay_take_the_view(tmp_path, fixtures_dir):
    from fas_control.cli import main

    for view in ("front", "three-quarter"):
        assert main(["au", "sheet", "--face", "default", "--resolution", "2000", "--size", "64", "--view", view,
                     "--out", str(tmp_path / f"s_{view}.png")]) == 0
    front, side = _png(tmp_path / "s_front.png"), _png(tmp_path / "s_three-quarter.png")
    assert front.shape == side.shape and np.abs(front - side).mean() > 2
    for view in ("front", "profile"):
        out = tmp_path / f"r_{view}"
        out.mkdir()
        assert main(["replay", str(fixtures_dir / "openface-demo.csv"), "--face", "default", "--resolution", "2000",
                     "--out", str(out), "--fps", "5", "--to", "0.2", "--size", "48", "--view", view,
                     "--quiet"]) == 0
    first = sorted((tmp_path / "r_front").glob("*.png"))[0].name
    assert np.abs(_png(tmp_path / "r_front" / first) - _png(tmp_path / "r_profile" / first)).mean() > 3
