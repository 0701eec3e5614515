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
