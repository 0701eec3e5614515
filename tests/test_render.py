"""Offscreen rendering: lit pictures, in-place vertex updates, normals, leaks, threads, sheets, video."""
from __future__ import annotations

import os
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest
import trimesh

from fas_control.errors import FasError
from fas_control.model.face import Face
from fas_control.render import VertexNormals, VideoWriter, contact_sheet
from fas_control.render.scene import (BACKGROUND, PUPIL_COLOR, SCLERA_COLOR, bowl, eye_parts, eyeball,
                                      frame_camera, layout_face, look_along, mouth_part)
from fas_control.render.sheet import PADDING, SHEET_COLOR, cell_origin, sheet_geometry

REPO = Path(__file__).resolve().parent.parent
PYTHON = sys.executable
SIZE = 128

pytestmark = pytest.mark.render

LANDMARK_TARGETS = {
    "forehead_center": (0, 0.8, 0.45), "nose_tip": (0, 0.0, 0.75), "chin": (0, -0.9, 0.4),
    "eye_center_left": (0.3, 0.3, 0.62), "eye_center_right": (-0.3, 0.3, 0.62),
    "eye_inner_corner_left": (0.15, 0.3, 0.66), "eye_outer_corner_left": (0.45, 0.3, 0.55),
    "eye_inner_corner_right": (-0.15, 0.3, 0.66), "eye_outer_corner_right": (-0.45, 0.3, 0.55),
    "upper_lid_left": (0.3, 0.36, 0.62), "lower_lid_left": (0.3, 0.24, 0.62),
    "upper_lid_right": (-0.3, 0.36, 0.62), "lower_lid_right": (-0.3, 0.24, 0.62),
    "mouth_corner_left": (0.2, -0.45, 0.6), "mouth_corner_right": (-0.2, -0.45, 0.6),
    "upper_lip_center": (0, -0.4, 0.66), "lower_lip_center": (0, -0.5, 0.66),
}


def synthetic_face(subdivisions: int = 3) -> Face:
    """A head-shaped ellipsoid with the landmarks the renderer uses (nearest vertices)."""
    sphere = trimesh.creation.icosphere(subdivisions=subdivisions)
    vertices = np.asarray(sphere.vertices) * [0.75, 1.0, 0.7]
    landmarks = {name: int(np.argmin(np.linalg.norm(vertices - target, axis=1)))
                 for name, target in LANDMARK_TARGETS.items()}
    return Face("synthetic", vertices, np.asarray(sphere.faces), landmarks)


@pytest.fixture(scope="module")
def face() -> Face:
    return synthetic_face()


@pytest.fixture(scope="module")
def renderer(face):
    from fas_control.render import Renderer

    with Renderer(face, SIZE, SIZE) as r:
        yield r


def background_mask(image: np.ndarray) -> np.ndarray:
    """True where a pixel is not the corner (background) colour."""
    return np.abs(image.astype(int) - image[0, 0].astype(int)).sum(axis=2) > 6


def luminance(image: np.ndarray) -> np.ndarray:
    return image.astype(float) @ [0.2126, 0.7152, 0.0722]


def rss_bytes() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


# ---------------------------------------------------------------- rendering


def test_render_shows_a_lit_face_on_the_background(renderer):
    image = renderer.render()
    assert image.shape == (SIZE, SIZE, 3) and image.dtype == np.uint8
    expected_bg = np.round(np.asarray(BACKGROUND) * 255)
    assert np.abs(image[0, 0].astype(int) - expected_bg).max() <= 2
    mask = background_mask(image)
    assert mask[SIZE // 2, SIZE // 2]
    assert 0.2 < mask.mean() < 0.9
    lum = luminance(image)[mask]
    assert lum.std() > 8  # shading varies across the face
    assert lum.max() - lum.min() > 40


def test_camera_frames_the_whole_face(renderer):
    mask = background_mask(renderer.render())
    assert not mask[0].any() and not mask[-1].any() and not mask[:, 0].any() and not mask[:, -1].any()
    rows, cols = np.nonzero(mask)
    assert rows.max() - rows.min() > 0.6 * SIZE  # the face fills most of the height


def test_image_axes_follow_the_frame_convention(renderer, face):
    """+x (the subject's left) is the viewer's right; +y is up."""
    moved_x = background_mask(renderer.render(face.vertices + [0.3, 0, 0]))
    moved_y = background_mask(renderer.render(face.vertices + [0, 0.3, 0]))
    assert np.nonzero(moved_x)[1].mean() > SIZE / 2 + 5
    assert np.nonzero(moved_y)[0].mean() < SIZE / 2 - 5


def test_vertex_updates_reach_the_gpu(renderer, face):
    first = renderer.render(face.vertices)
    squashed = face.vertices * [1.25, 0.7, 1.0]
    second = renderer.render(squashed)
    again = renderer.render(face.vertices)
    assert np.abs(first.astype(int) - second).mean() > 1.0
    np.testing.assert_array_equal(first, again)
    assert not np.shares_memory(first, again)  # every frame is a new array the caller may keep


def test_render_rejects_wrong_vertices(renderer, face):
    with pytest.raises(ValueError, match="shape"):
        renderer.render(face.vertices[:-1])
    bad = face.vertices.copy()
    bad[3, 1] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        renderer.render(bad)


def test_renderer_refuses_other_threads(renderer):
    errors = []
    worker = threading.Thread(target=lambda: errors.append(_try(renderer.render)))
    worker.start()
    worker.join()
    assert isinstance(errors[0], RuntimeError) and "thread" in str(errors[0])


def _try(fn):
    try:
        fn()
    except Exception as exc:  # noqa: BLE001 - the test inspects it
        return exc
    return None


def test_no_gl_objects_or_memory_leak_over_300_frames(renderer, face):
    rng = np.random.default_rng(1)
    renderer.render()
    before = renderer.gl_object_counts()
    for _ in range(20):
        renderer.render(face.vertices + rng.normal(0, 0.002, face.vertices.shape))
    rss_before = rss_bytes()
    for _ in range(280):
        renderer.render(face.vertices + rng.normal(0, 0.002, face.vertices.shape))
    growth = rss_bytes() - rss_before
    after = renderer.gl_object_counts()
    assert after == before
    # the skin's program only: eyes and mouth are drawn once into a backdrop, their objects freed
    assert before["cached_programs"] == before["programs"] == 1
    assert growth < 8 * 2**20, f"RSS grew by {growth / 2**20:.1f} MiB over 280 frames"


def test_parts_never_cover_skin_pulled_behind_them(face):
    """Eyes and mouth bag sit in the back of the depth range: skin moved behind them still wins."""
    from fas_control.render import Renderer

    pushed_back = face.vertices - [0.0, 0.0, 0.25]
    with Renderer(face, SIZE, SIZE, parts=True) as with_parts:
        image = with_parts.render(pushed_back)
    with Renderer(face, SIZE, SIZE, parts=False) as skin_only:
        reference = skin_only.render(pushed_back)
    eye = eye_parts(face, "left")[0]
    assert eye.vertices[:, 2].max() > pushed_back[:, 2].max() - 0.3  # the eyeball really is in front
    np.testing.assert_array_equal(image, reference)


@pytest.fixture(scope="module")
def default_face():
    from fas_control.model.faces.default import make_default_face

    return make_default_face(6000)


def _holes(mask):
    from scipy.ndimage import binary_fill_holes

    return binary_fill_holes(mask) & ~mask


def test_openings_of_an_open_mask_never_show_the_background(waters_dir):
    """A mask's eye and mouth openings (the Waters face) are filled by eyeballs and the mouth bag,
    at rest and with the mouth pulled open, and the parts stay inside the face's silhouette."""
    from scipy.ndimage import binary_fill_holes

    from fas_control.model import load_face
    from fas_control.render import Renderer

    face, _rig = load_face(f"waters:{waters_dir}")
    size = 192
    opened = face.vertices.copy()
    lower_lip = face.landmark_position("lower_lip_center")
    width = np.linalg.norm(face.landmark_position("mouth_corner_left") - face.landmark_position("mouth_corner_right"))
    below_mouth = np.exp(-np.sum((face.vertices[:, :2] - lower_lip[:2]) ** 2, axis=1) / (0.5 * width) ** 2)
    opened[:, 1] -= 0.4 * width * below_mouth * (face.vertices[:, 1] <= lower_lip[1] + 1e-9)
    with Renderer(face, size, size, parts=False) as skin_only, Renderer(face, size, size, parts=True) as full:
        hole_counts = []
        for vertices in (face.vertices, opened):
            bare = background_mask(skin_only.render(vertices))
            hole_counts.append(_holes(bare).sum())
            covered = background_mask(full.render(vertices))
            assert (binary_fill_holes(bare) & ~covered).sum() <= 2
            assert not (covered & ~binary_fill_holes(bare)).any()
    assert hole_counts[0] > 20  # open eyes at rest
    assert hole_counts[1] > hole_counts[0] + 20  # and an open mouth


OPEN_JAW = 2.5


def test_the_default_head_shows_no_background_and_its_teeth_when_the_jaw_opens(default_face):
    """The default head: eyeballs fill the eye openings (the view through them would otherwise
    show the background past the culled inside of the skull); the sealed mouth cavity shows dark,
    and opening the jaw shows off-white teeth between the lips, which at rest hide them."""
    from fas_control.model import Deformer, load_face
    from fas_control.render import Renderer

    default_face, rig = load_face("default", resolution=6000)
    deformer = Deformer(default_face, rig)
    size = 256
    with Renderer(default_face, size, size, parts=False) as skin_only, \
            Renderer(default_face, size, size, zoom=1.5) as full:
        assert _holes(background_mask(skin_only.render())).sum() > 20  # open eyes, seen through
        layout = full.face_scene.layout
        # jaw 2.5 = 20 degrees (AU26); at 4.0 (32) the lower incisors tilt back behind the lower lip
        images = {jaw: full.render(deformer.deform({}, jaw=jaw)) for jaw in (0.0, OPEN_JAW)}
    for image in images.values():
        assert _holes(background_mask(image)).sum() <= 2
    top = project(layout, default_face.landmark_position("nose_tip"), size)[0]
    bottom = project(layout, default_face.landmark_position("chin"), size)[0]
    left = project(layout, default_face.landmark_position("mouth_corner_right"), size)[1]
    right = project(layout, default_face.landmark_position("mouth_corner_left"), size)[1]

    def teeth(image):
        rgb = image[top:bottom, left:right].astype(int)
        return int(((rgb.min(axis=2) > 140) & (np.ptp(rgb, axis=2) < 45)).sum())

    def cavity(image):
        rgb = image[top:bottom, left:right].astype(int)
        return int(((rgb.max(axis=2) < 90) & (rgb[:, :, 0] > rgb[:, :, 2] + 8)).sum())

    assert teeth(images[OPEN_JAW]) > teeth(images[0.0]) + 30
    assert cavity(images[OPEN_JAW]) > cavity(images[0.0]) + 30  # the dark red mouth inside


def test_lips_are_tinted_and_coloured_skin_updates_in_place(default_face):
    """face.parts["lips"] tints the skin (a colour attribute in the same VBO as the positions)."""
    from fas_control.render import Renderer

    size = 192
    moved = default_face.vertices * [1.1, 0.95, 1.0]
    with Renderer(default_face, size, size) as renderer:
        rest = renderer.render()
        assert not np.array_equal(renderer.render(moved), rest)
        np.testing.assert_array_equal(renderer.render(), rest)
        layout = renderer.face_scene.layout
    lips = np.unique(default_face.faces[default_face.parts["lips"]])
    pixels = np.array([project(layout, p, size) for p in default_face.vertices[lips]])
    lip_rgb = np.median(rest[pixels[:, 0], pixels[:, 1]].astype(int), axis=0)
    cheek_rgb = rest[project(layout, default_face.landmark_position("cheek_left"), size)].astype(int)
    assert lip_rgb[0] / lip_rgb[1] > cheek_rgb[0] / cheek_rgb[1] + 0.1  # redder than the cheek


def test_skin_colors_soften_the_lip_edge():
    from fas_control.render.scene import LIP_COLOR, SKIN_COLOR, skin_colors

    xs, ys = np.meshgrid(np.linspace(-1, 1, 21), np.linspace(0, 0.4, 5))
    vertices = np.column_stack([xs.ravel(), ys.ravel(), np.zeros(xs.size)])
    corner = (np.arange(4)[:, None] * 21 + np.arange(20)).ravel()
    faces = np.vstack([np.column_stack([corner, corner + 1, corner + 22]),
                       np.column_stack([corner, corner + 22, corner + 21])])
    lips = np.flatnonzero(vertices[faces].mean(axis=1)[:, 0] > 0.3)
    colors = skin_colors(Face("strip", vertices, faces, {}, parts={"lips": lips}))
    tint = np.asarray(LIP_COLOR) / np.asarray(SKIN_COLOR)
    x = vertices[:, 0]
    np.testing.assert_allclose(colors[x < 0.0, :3], 1.0)
    np.testing.assert_allclose(colors[x > 0.75, :3], np.broadcast_to(tint, colors[x > 0.75, :3].shape), atol=1e-9)
    middle = colors[(x > 0.1) & (x < 0.6), 0]
    assert ((middle < 0.999) & (middle > tint[0] + 1e-3)).sum() >= 3 * 5  # a soft edge, rings wide
    assert skin_colors(Face("bare", vertices, faces, {})) is None


def test_lean_shader_matches_pyrender_pbr(face):
    from fas_control.render import Renderer

    with Renderer(face, SIZE, SIZE, lean_shader=False) as full:
        reference = full.render()
    with Renderer(face, SIZE, SIZE, lean_shader=True, shading="pbr") as lean:
        image = lean.render()
    assert np.abs(reference.astype(int) - image).mean() < 1.0


def test_lean_path_matches_pyrender_pbr_on_the_default_face(default_face):
    """Our GL path with shading="pbr" (per-vertex or per-pixel BRDF, backdrop for the static parts)
    against pyrender's shaders, on the real face: lips, eyes and mouth bag included."""
    from fas_control.render import Renderer

    size = 192
    with Renderer(default_face, size, size, lean_shader=False) as full:
        reference = full.render()
    for lighting in ("vertex", "pixel"):
        with Renderer(default_face, size, size, lighting=lighting, shading="pbr") as lean:
            image = lean.render()
        assert np.abs(reference.astype(int) - image).mean() < 1.0, lighting


def test_per_vertex_lighting_lights_the_face(default_face):
    """The default shading still lights the face: not blank, luminance varying, highlights and
    shadows, and close to per-pixel lighting of the same BRDF."""
    from fas_control.render import Renderer

    size = 192
    with Renderer(default_face, size, size, lighting="vertex") as vertex:
        image = vertex.render()
        assert vertex.lighting == "vertex"
    with Renderer(default_face, size, size, lighting="pixel") as pixel:
        reference = pixel.render()
    mask = background_mask(image)
    assert 0.2 < mask.mean() < 0.9
    lum = luminance(image)[mask]
    assert lum.std() > 8 and lum.max() - lum.min() > 60
    assert np.abs(reference.astype(int) - image).mean() < 0.5


def test_angle_weighted_normals_render_like_area_ones(face, renderer):
    from fas_control.render import Renderer

    with Renderer(face, SIZE, SIZE, normals="angle") as angle:
        image = angle.render()
    assert np.abs(image.astype(int) - renderer.render()).mean() < 2.0


def test_unknown_lighting_is_refused(face):
    from fas_control.render import Renderer

    with pytest.raises(ValueError, match="lighting"):
        Renderer(face, 32, 32, lighting="flat")


def test_osmesa_and_egl_give_the_same_picture(tmp_path, renderer):
    """Each platform renders in its own process (PyOpenGL fixes the platform at import)."""
    script = (
        "import sys, numpy as np; sys.path.insert(0, sys.argv[1]); sys.path.insert(0, sys.argv[2]);"
        "from test_render import synthetic_face; from fas_control.render import Renderer;"
        f"r = Renderer(synthetic_face(), {SIZE}, {SIZE}); np.save(sys.argv[3], r.render()); r.close()"
    )
    images = {}
    for platform in ("egl", "osmesa"):
        out = tmp_path / f"{platform}.npy"
        env = dict(os.environ, FAS_CONTROL_GL=platform)
        env.pop("PYOPENGL_PLATFORM", None)
        done = subprocess.run([PYTHON, "-c", script, str(REPO), str(REPO / "tests"), str(out)],
                              env=env, capture_output=True, text=True, timeout=60)
        assert done.returncode == 0, done.stderr[-2000:]
        images[platform] = np.load(out)
    assert np.abs(images["egl"].astype(int) - images["osmesa"]).mean() < 1.0
    assert np.abs(images["egl"].astype(int) - renderer.render()).mean() < 1.0


def test_missing_backend_names_the_package_to_install():
    script = (
        "import ctypes, sys; sys.path.insert(0, sys.argv[1]);"
        "real = ctypes.CDLL.__init__\n"
        "def refuse(self, name, *a, **k):\n"
        "    if 'EGL' in str(name) or 'OSMesa' in str(name): raise OSError('not here')\n"
        "    real(self, name, *a, **k)\n"
        "ctypes.CDLL.__init__ = refuse\n"
        "from fas_control.errors import FasError\n"
        "from fas_control.render.gl import choose_platform\n"
        "try:\n    choose_platform(sys.argv[2])\n"
        "except FasError as e:\n    print(e)\n"
    )
    env = {k: v for k, v in os.environ.items() if k not in ("PYOPENGL_PLATFORM", "FAS_CONTROL_GL")}
    lines = {}
    for requested in ("auto", "osmesa", "egl"):
        done = subprocess.run([PYTHON, "-c", script, str(REPO), requested], env=env,
                              capture_output=True, text=True, timeout=30)
        assert done.returncode == 0, done.stderr[-2000:]
        lines[requested] = done.stdout.strip()
    assert "\n" not in lines["auto"] and "libosmesa6" in lines["auto"] and "libegl1" in lines["auto"]
    assert "osmesa" in lines["osmesa"] and "libosmesa6" in lines["osmesa"]
    assert "libegl1 libegl-mesa0" in lines["egl"]


def test_unknown_platform_is_a_one_line_error():
    from fas_control.render.gl import choose_platform

    with pytest.raises(FasError, match="unknown platform 'glx'"):
        choose_platform("glx")


def test_render_png_writes_the_picture(tmp_path, face):
    from PIL import Image

    from fas_control.render import render_png

    path = render_png(face, face.vertices, tmp_path / "sub" / "face.png", width=96, height=64)
    image = np.asarray(Image.open(path))
    assert image.shape == (64, 96, 3)
    assert background_mask(image).mean() > 0.1


def test_render_thread_delivers_frames_from_its_own_thread(face):
    from fas_control.render import RenderThread

    seen = []
    with RenderThread(face, SIZE, SIZE, on_frame=lambda i, img: seen.append((i, threading.get_ident()))) as rt:
        assert rt.latest() is None
        rt.submit(face.vertices)
        first = rt.wait(0, timeout=30)
        for k in range(1, 6):
            last_index = rt.submit(face.vertices * (1 + 0.05 * k))
        last = rt.wait(last_index, timeout=30)
    assert first is not None and first[0] == 0 and background_mask(first[1]).any()
    assert last is not None and last[0] == last_index == 5
    assert not np.array_equal(first[1], last[1])
    assert seen and all(ident != threading.get_ident() for _, ident in seen)
    assert [i for i, _ in seen] == sorted(i for i, _ in seen)


def test_render_thread_reports_errors(face):
    from fas_control.render import RenderThread

    rt = RenderThread(face, 32, 32)
    rt.submit(face.vertices[:5])
    with pytest.raises(ValueError, match="shape"):
        rt.wait(0, timeout=30)
    rt.close()


# ---------------------------------------------------------------- normals


def test_normals_match_trimesh_vertex_normals():
    mesh = trimesh.creation.icosphere(subdivisions=2)
    rng = np.random.default_rng(0)
    vertices = np.asarray(mesh.vertices) * [1.0, 0.6, 1.4] + rng.normal(0, 0.03, mesh.vertices.shape)
    reference = trimesh.Trimesh(vertices, mesh.faces, process=False).vertex_normals
    normals = VertexNormals(mesh.faces, len(vertices))(vertices)
    np.testing.assert_allclose(normals, reference, atol=1e-9)


def test_area_weighted_normals_sum_cross_products():
    mesh = trimesh.creation.box()
    vertices = np.asarray(mesh.vertices) * [2.0, 1.0, 0.5]
    tri = vertices[mesh.faces]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    expected = np.zeros_like(vertices)
    np.add.at(expected, mesh.faces.ravel(), np.repeat(cross, 3, axis=0))
    expected /= np.linalg.norm(expected, axis=1, keepdims=True)
    np.testing.assert_allclose(VertexNormals(mesh.faces, len(vertices), "area")(vertices), expected, atol=1e-12)


def test_area_sums_point_along_area_weighted_normals():
    mesh = trimesh.creation.icosphere(subdivisions=2)
    rng = np.random.default_rng(2)
    vertices = np.asarray(mesh.vertices) * [1.0, 0.6, 1.4] + rng.normal(0, 0.03, mesh.vertices.shape)
    normals = VertexNormals(mesh.faces, len(vertices), "area")
    sums = normals.area_sums(vertices)
    assert sums.dtype == np.float32 and sums.shape == vertices.shape
    np.testing.assert_allclose(sums / np.linalg.norm(sums, axis=1, keepdims=True), normals(vertices), atol=1e-5)
    moved = vertices * [1.2, 1.0, 0.8]  # the preallocated buffers are refilled on every call
    again = normals.area_sums(moved)
    np.testing.assert_allclose(again / np.linalg.norm(again, axis=1, keepdims=True), normals(moved), atol=1e-5)
    with pytest.raises(ValueError, match="shape"):
        normals.area_sums(vertices[:-1])


def test_corner_angles_of_known_triangles():
    from fas_control.render.normals import corner_angles

    vertices = np.array([[0, 0, 0], [1, 0, 0], [0.5, np.sqrt(3) / 2, 0], [0, 2, 0]], dtype=float)
    angles = corner_angles(vertices, np.array([[0, 1, 2], [0, 1, 3]]))
    np.testing.assert_allclose(angles[0], np.pi / 3)
    np.testing.assert_allclose(angles[1], [np.pi / 2, np.arctan(2), np.arctan(0.5)])


def test_unused_vertex_gets_zero_normal():
    faces = np.array([[0, 1, 2]])
    vertices = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [5, 5, 5]], dtype=float)
    normals = VertexNormals(faces, 4)(vertices)
    np.testing.assert_allclose(normals[:3], [[0, 0, 1]] * 3)
    np.testing.assert_array_equal(normals[3], 0)


# ---------------------------------------------------------------- scene layout (no GL)


def test_frame_camera_sees_every_vertex(face):
    pose, z_near, z_far = frame_camera(face.vertices, aspect=1.5)
    camera_space = (face.vertices - pose[:3, 3]) @ pose[:3, :3]
    depth = -camera_space[:, 2]
    assert (depth > z_near).all() and (depth < z_far).all()
    tan_half = np.tan(np.radians(24.0) / 2)
    assert (np.abs(camera_space[:, 1]) / depth < tan_half).all()
    assert (np.abs(camera_space[:, 0]) / depth < tan_half * 1.5).all()
    assert (np.abs(camera_space[:, 1]) / depth).max() > 0.7 * tan_half  # framed tightly, not tiny


def test_look_along_points_minus_z_along_direction():
    pose = look_along((1.0, -1.0, -2.0), (3, 4, 5))
    direction = np.array([1.0, -1.0, -2.0]) / np.sqrt(6)
    np.testing.assert_allclose(-pose[:3, 2], direction)
    np.testing.assert_allclose(pose[:3, :3].T @ pose[:3, :3], np.eye(3), atol=1e-12)
    np.testing.assert_allclose(pose[:3, 3], [3, 4, 5])


def test_eyeball_looks_forward_with_dark_pupil():
    vertices, faces, colors = eyeball(np.array([1.0, 2.0, 3.0]), 0.5, cornea=None)
    front = np.argmax(vertices[:, 2])
    back = np.argmin(vertices[:, 2])
    np.testing.assert_allclose(colors[front], PUPIL_COLOR)
    np.testing.assert_allclose(colors[back], SCLERA_COLOR)
    np.testing.assert_allclose(np.linalg.norm(vertices - [1, 2, 3], axis=1), 0.5)


def test_cornea_bulges_over_the_iris_only():
    iris = np.radians(20)
    flat, _, colors = eyeball(np.zeros(3), 1.0, iris_angle=iris, cornea=None)
    bulged, _, _ = eyeball(np.zeros(3), 1.0, iris_angle=iris)
    radius = np.linalg.norm(bulged, axis=1)
    angle = np.arccos(np.clip(flat[:, 2], -1, 1))
    np.testing.assert_allclose(radius[angle > iris + np.radians(1)], 1.0)  # the sclera stays on the ball
    assert radius[np.argmax(flat[:, 2])] > 1.03  # the front of the cornea stands out
    assert (radius >= 1.0 - 1e-9).all()


def test_bowl_opens_toward_the_viewer_and_faces_inward():
    vertices, faces = bowl(np.zeros(3), (2.0, 1.0, 0.5))
    assert vertices[:, 2].max() <= 1e-9 and vertices[:, 2].min() == pytest.approx(-0.5)
    normals = VertexNormals(faces, len(vertices))(vertices)
    deepest = np.argmin(vertices[:, 2])
    assert normals[deepest, 2] > 0.9  # the inside faces +z, toward the camera


def test_eyes_and_mouth_sit_behind_their_openings(face):
    for side in ("left", "right"):
        eye = eye_parts(face, side)[0]
        lids = face.vertices[[face.landmarks[f"upper_lid_{side}"], face.landmarks[f"lower_lid_{side}"]]]
        assert eye.vertices[:, 2].max() < lids[:, 2].max()
        center = eye.vertices.mean(axis=0)
        expected_x = face.vertices[face.landmarks[f"eye_center_{side}"]][0]
        assert abs(center[0] - expected_x) < 0.05
    bag = mouth_part(face)[0]
    lips = face.vertices[[face.landmarks["upper_lip_center"], face.landmarks["lower_lip_center"]]]
    assert bag.vertices[:, 2].max() < lips[:, 2].min()
    assert bag.vertices[:, 1].min() < lips[:, 1].min()  # deep enough below for an open jaw


def test_face_without_landmarks_has_no_static_parts():
    mesh = trimesh.creation.icosphere(subdivisions=1)
    layout = layout_face(Face("bare", mesh.vertices, mesh.faces, {}), 64, 64)
    assert layout.parts == [] and len(layout.light_poses) == 3


# ---------------------------------------------------------------- contact sheet


def test_contact_sheet_layout_and_labels():
    images = [np.full((20, 30, 3), 40 * (k + 1), dtype=np.uint8) for k in range(5)]
    labels = ["AU1", "AU2", "", "AU12", "AU26"]
    sheet = contact_sheet(images, labels, columns=2)
    rows, columns = 3, 2
    strip = sheet_geometry(images, labels, columns)["label_height"]
    assert strip >= 11
    assert sheet.shape == (PADDING + rows * (20 + strip + PADDING), PADDING + columns * (30 + PADDING), 3)
    for number, image in enumerate(images):
        x, y = cell_origin(number, columns, (20, 30), strip)
        np.testing.assert_array_equal(sheet[y:y + 20, x:x + 30], image)
        text = sheet[y + 20:y + 20 + strip, x:x + 30].astype(int)
        has_text = (np.abs(text - SHEET_COLOR).sum(axis=2) > 100).any()
        assert has_text == bool(labels[number])
    empty_cell = cell_origin(5, columns, (20, 30), strip)
    np.testing.assert_array_equal(sheet[empty_cell[1]:empty_cell[1] + 20, empty_cell[0]:empty_cell[0] + 30],
                                  np.broadcast_to(SHEET_COLOR, (20, 30, 3)))


def test_contact_sheet_labels_are_readable_at_sheet_cell_size():
    """Big cells get a big font (text at least 14 px tall) and two-line labels: number and name,
    each line centred and inside its cell."""
    size = 360
    images = [np.zeros((size, size, 3), np.uint8)] * 2
    labels = ["AU12\nlip corner puller", "neutral"]
    geometry = sheet_geometry(images, labels)
    sheet = contact_sheet(images, labels)
    assert geometry["font_size"] >= 20 and geometry["label_height"] >= 2 * geometry["font_size"]
    x, y = cell_origin(0, geometry["columns"], (size, size), geometry["label_height"])
    text = np.abs(sheet[y + size:y + size + geometry["label_height"], x:x + size].astype(int)
                  - SHEET_COLOR).sum(axis=2) > 100
    rows = np.flatnonzero(text.any(axis=1))
    line_gap = np.flatnonzero(np.diff(rows) > 1)
    assert len(line_gap) == 1  # two lines of text
    first, second = rows[:line_gap[0] + 1], rows[line_gap[0] + 1:]
    assert np.ptp(first) + 1 >= 14 and np.ptp(second) + 1 >= 10
    columns_used = np.flatnonzero(text.any(axis=0))
    assert abs((columns_used[0] + columns_used[-1]) / 2 - size / 2) < 8  # centred
    assert columns_used[-1] - columns_used[0] > size / 3  # "lip corner puller" is wide, not a smudge


def test_contact_sheet_default_columns_and_errors():
    images = [np.zeros((8, 8, 3), np.uint8)] * 7
    sheet = contact_sheet(images, [str(k) for k in range(7)])
    assert sheet.shape[1] == PADDING + 3 * (8 + PADDING)
    with pytest.raises(ValueError, match="labels"):
        contact_sheet(images, ["a"])


# ---------------------------------------------------------------- video


def read_video(path):
    """(frames (T, H, W, 3), metadata) read back through imageio's ffmpeg reader."""
    import imageio.v2 as imageio

    reader = imageio.get_reader(path)
    try:
        return np.stack(list(reader.iter_data())), reader.get_meta_data()
    finally:
        reader.close()


def test_video_writer_writes_a_readable_mp4(tmp_path):
    path = tmp_path / "take.mp4"
    frames = [np.full((48, 64, 3), 20 * k, dtype=np.uint8) for k in range(10)]
    with VideoWriter(path, fps=25) as video:
        for frame in frames:
            video.append(frame)
    back, meta = read_video(path)
    assert back.shape == (10, 48, 64, 3)
    assert meta["fps"] == pytest.approx(25)
    assert np.abs(back.astype(int).mean(axis=(1, 2, 3)) - [f.mean() for f in frames]).max() < 6


def test_video_writer_pads_odd_sizes(tmp_path):
    path = tmp_path / "odd.mp4"
    with VideoWriter(path, fps=10) as video:
        for _ in range(3):
            video.append(np.zeros((33, 47, 3), np.uint8))
    assert read_video(path)[0].shape == (3, 34, 48, 3)


def test_video_writer_png_folder(tmp_path):
    from PIL import Image

    folder = tmp_path / "frames"
    with VideoWriter(folder, fps=30) as video:
        for k in range(3):
            video.append(np.full((10, 12, 3), k * 50, np.uint8))
        with pytest.raises(ValueError, match="earlier frames"):
            video.append(np.zeros((11, 12, 3), np.uint8))
    names = sorted(p.name for p in folder.iterdir())
    assert names == ["frame_00000.png", "frame_00001.png", "frame_00002.png"]
    assert np.asarray(Image.open(folder / "frame_00002.png"))[0, 0, 0] == 100


def test_video_writer_rejects_unknown_suffix(tmp_path):
    with pytest.raises(FasError, match="unknown video type"):
        VideoWriter(tmp_path / "take.xyz")


def test_platform_fixed_by_an_early_pyopengl_import_is_reported():
    script = ("import os, sys; sys.path.insert(0, sys.argv[1]); os.environ.pop('PYOPENGL_PLATFORM', None)\n"
              "import OpenGL.GL\n"
              "from fas_control.errors import FasError\n"
              "from fas_control.render.gl import choose_platform\n"
              "try:\n    choose_platform()\nexcept FasError as e:\n    print(e)\n")
    env = {k: v for k, v in os.environ.items() if k not in ("PYOPENGL_PLATFORM", "FAS_CONTROL_GL")}
    done = subprocess.run([PYTHON, "-c", script, str(REPO)], env=env, capture_output=True, text=True, timeout=30)
    assert "before fas_control.render.gl.choose_platform() ran" in done.stdout, done.stderr[-1000:]


def test_msaa_smooths_edges_only(face, renderer):
    from fas_control.render import Renderer

    if renderer.platform != "egl":
        pytest.skip("multisampling is an EGL framebuffer feature")
    with Renderer(face, SIZE, SIZE, samples=4) as smooth:
        image = smooth.render()
    plain = renderer.render()
    difference = np.abs(image.astype(int) - plain).sum(axis=2)
    assert difference.any()
    assert difference.mean() < 3.0


# ---------------------------------------------------------------- views, zoom, materials


def project(layout, point, size):
    """(row, column) of a world point in a size x size render with `layout`'s camera."""
    x, y, z, _ = np.linalg.inv(layout.camera_pose) @ np.append(point, 1.0)
    focal = size / 2 / np.tan(layout.y_fov / 2)
    return int(np.floor(size / 2 - focal * y / -z)), int(np.floor(size / 2 + focal * x / -z))


def test_views_turn_the_camera_about_the_head(default_face):
    """front: the nose tip near the middle of its row; profile: the nose is the silhouette's tip,
    sticking out past the lips and the brow; three-quarter in between."""
    from fas_control.render import Renderer

    size = 160
    images, offsets = {}, {}
    for view in ("front", "three-quarter", "profile"):
        with Renderer(default_face, size, size, view=view) as renderer:
            image = renderer.render()
            layout = renderer.face_scene.layout
        mask = background_mask(image)
        images[view] = image
        row, col = project(layout, default_face.landmark_position("nose_tip"), size)
        assert mask[row, col - 1:col + 2].any(), view
        covered = np.flatnonzero(mask[row])
        offsets[view] = (col - (covered[0] + covered[-1]) / 2) / (covered[-1] - covered[0])
        if view == "profile":
            def front_edge(name):
                return np.flatnonzero(mask[project(layout, default_face.landmark_position(name), size)[0]]).max()
            assert front_edge("nose_tip") >= covered.max() - 1
            assert front_edge("nose_tip") > front_edge("upper_lip_center") + 3
            assert front_edge("nose_tip") > front_edge("forehead_center") + 3
    assert abs(offsets["front"]) < 0.1
    assert offsets["profile"] > 0.4
    # three-quarter: the nose tip near the far cheek's outline (as in a person), short of the profile's tip
    assert abs(offsets["front"]) + 0.1 < abs(offsets["three-quarter"]) < abs(offsets["profile"]) - 0.05
    for a, b in [("front", "three-quarter"), ("three-quarter", "profile"), ("front", "profile")]:
        assert np.abs(images[a].astype(int) - images[b]).mean() > 3, (a, b)


def test_zoom_magnifies_the_head(face):
    from fas_control.render import Renderer

    widths = {}
    for zoom in (0.5, 1.0):
        with Renderer(face, SIZE, SIZE, zoom=zoom) as renderer:
            cols = np.flatnonzero(background_mask(renderer.render()).any(axis=0))
        widths[zoom] = cols[-1] - cols[0] + 1
    assert widths[0.5] == pytest.approx(widths[1.0] / 2, rel=0.12)
    with Renderer(face, SIZE, SIZE, zoom=3.0) as renderer:
        assert background_mask(renderer.render()).mean() > 0.85  # the head fills the picture


def test_bad_view_and_zoom_are_refused(face):
    from fas_control.render import Renderer

    with pytest.raises(ValueError, match="view"):
        Renderer(face, 32, 32, view="top")
    for zoom in (0, -1, float("nan")):
        with pytest.raises(ValueError, match="zoom"):
            Renderer(face, 32, 32, zoom=zoom)


def with_extra(face, vertices, faces, **fields):
    """`face` plus extra skin geometry appended (landmarks and parts keep their indices)."""
    out = Face(face.name, np.vstack([face.vertices, vertices]),
               np.vstack([face.faces, np.asarray(faces) + len(face.vertices)]), dict(face.landmarks),
               dict(face.parts))
    for name, value in fields.items():
        setattr(out, name, value)
    return out


def plate(center, half, z, flip=False):
    """Two triangles: a square of half-size `half` at depth z facing +z (or -z)."""
    x, y = center
    vertices = np.array([[x - half, y - half, z], [x + half, y - half, z], [x + half, y + half, z],
                         [x - half, y + half, z]])
    faces = np.array([[0, 1, 2], [0, 2, 3]])
    return vertices, faces[:, ::-1] if flip else faces


def test_camera_frames_the_head_not_whatever_else_is_in_the_mesh(default_face):
    chin = default_face.landmark_position("chin")
    height = default_face.landmark_position("eye_center_left")[1] - chin[1]
    body = with_extra(default_face, *plate((chin[0], chin[1] - 4 * height), 3 * height, chin[2] - height))
    plain, framed = layout_face(default_face, 128, 128), layout_face(body, 128, 128)
    np.testing.assert_allclose(framed.camera_pose, plain.camera_pose)
    whole_box, _, _ = frame_camera(body.vertices, 1.0)
    assert not np.allclose(whole_box, plain.camera_pose)  # the shoulders would have changed the framing
    left, right = (project(plain, default_face.landmark_position(f"eye_outer_corner_{s}"), 128)[1]
                   for s in ("left", "right"))
    assert abs(left - right) > 0.25 * 128  # the head, not a speck in a big picture


def test_part_materials_colour_the_skin():
    """Each part (here the top half of a sphere) colours and textures the skin: its pole takes the
    part's colour and material, the other pole stays skin."""
    from fas_control.render.scene import PART_MATERIALS, SKIN_COLOR, SKIN_MATERIAL, skin_colors, skin_materials

    sphere = trimesh.creation.icosphere(subdivisions=3)
    vertices, faces = np.asarray(sphere.vertices), np.asarray(sphere.faces)
    top = np.flatnonzero(vertices[faces].mean(axis=1)[:, 1] > 0)
    pole, other = np.argmax(vertices[:, 1]), np.argmin(vertices[:, 1])

    def part(name):
        face = Face("parts", vertices, faces, {}, parts={name: top})
        return skin_colors(face)[:, :3] * SKIN_COLOR, skin_materials(face)

    (teeth, _), (tongue, _), (brow, _), (lash, _), (hair, _) = (
        part(n) for n in ("teeth_upper", "tongue", "brow_left", "lash_right", "hair"))
    (lips, lips_material), (cavity, cavity_material) = part("lips"), part("mouth_inner")
    assert teeth[pole].min() > 0.55 and np.ptp(teeth[pole]) < 0.2  # off-white
    assert tongue[pole][0] > 2 * tongue[pole][1] and tongue[pole][0] > 0.4  # pink-red
    assert brow[pole].max() < 0.1 and lash[pole].max() < 0.05 and hair[pole].max() < 0.1  # dark hair
    assert cavity[pole].max() < 0.3 and cavity[pole][0] > 3 * cavity[pole][2]  # dark red
    assert lips_material[pole, 0] < SKIN_MATERIAL[0] - 0.1  # wet: smoother than skin
    assert cavity_material[pole, 3] < 0.5  # the cavity gets little direct light
    np.testing.assert_allclose(teeth[other], SKIN_COLOR)
    np.testing.assert_allclose(lips_material[other], SKIN_MATERIAL)
    assert skin_colors(Face("bare", vertices, faces, {}, parts={"eye_left": top})) is None
    assert set(PART_MATERIALS) >= {"lips", "brow", "lash", "hair", "teeth", "tongue", "mouth_inner"}


def test_skin_shading_bleeds_warm_light_past_the_terminator(face):
    """Where the metallic-roughness shading falls dark, the skin shading stays lit and redder."""
    from fas_control.render import Renderer

    with Renderer(face, SIZE, SIZE, shading="pbr") as pbr, Renderer(face, SIZE, SIZE) as skin:
        flat, warm = pbr.render().astype(float), skin.render().astype(float)
    mask = background_mask(flat.astype(np.uint8))
    dark = mask & (luminance(flat) < np.percentile(luminance(flat)[mask], 15))
    assert dark.sum() > 20
    assert luminance(warm)[dark].mean() > luminance(flat)[dark].mean() + 5
    ratio = lambda image: (image[dark, 0] / np.maximum(image[dark, 1], 1)).mean()  # noqa: E731
    assert ratio(warm) > ratio(flat) + 0.05


def test_wet_lips_shine_more_than_skin(face):
    from fas_control.render import Renderer

    wet = Face(face.name, face.vertices, face.faces, face.landmarks, parts={"lips": np.arange(len(face.faces))})
    peaks = {}
    for name, subject in (("skin", face), ("lips", wet)):
        with Renderer(subject, SIZE, SIZE, parts=False) as renderer:
            image = renderer.render()
        lum = luminance(image)[background_mask(image)]
        peaks[name] = lum.max() - np.median(lum)
    assert peaks["lips"] > peaks["skin"] + 15


def test_eyes_have_a_wet_highlight(default_face):
    from fas_control.render import Renderer

    size = 256
    with Renderer(default_face, size, size, zoom=3.0) as renderer:
        image = renderer.render()
        layout = renderer.face_scene.layout
    row, col = project(layout, default_face.landmark_position("eye_center_left"), size)
    eye = image[max(row - 25, 0):row + 25, max(col - 35, 0):col + 35].astype(int)
    assert (eye.min(axis=2) >= 245).sum() >= 2  # a near-white catchlight
    assert (eye.max(axis=2) < 60).sum() >= 20  # and the pupil


def test_given_eyeballs_show_inside_a_closed_head(default_face):
    """The default head places its own eyeballs (Face.eyeballs): they are depth-tested, so the
    inside of the skull (here drawn double-sided, so it would show) does not hide them, and a lid
    pushed a little into the eyeball still covers it. The old trick (parts always behind the
    skin) shows the inside of the skull in the eye instead."""
    from fas_control.render import Renderer
    from fas_control.render.scene import closed_head, given_eyeball

    size = 192
    eyeballs = default_face.eyeballs
    assert given_eyeball(default_face, "left")[1] == pytest.approx(eyeballs["left"][1])
    open_parts = {k: v for k, v in default_face.parts.items() if k != "mouth_inner"}
    # double-sided (no mouth_inner: not a closed head), without and with its own eyeballs
    old = Face(default_face.name, default_face.vertices, default_face.faces, default_face.landmarks, open_parts)
    new = Face(default_face.name, default_face.vertices, default_face.faces, default_face.landmarks, open_parts)
    new.eyeballs = eyeballs
    assert not closed_head(new)
    images = {}
    for name, subject in (("old", old), ("new", new)):
        with Renderer(subject, size, size, zoom=2.0) as renderer:
            images[name] = renderer.render()
            if name == "new":
                layout = renderer.face_scene.layout
                assert layout.parts_depth_push == pytest.approx(min(r for _, r in eyeballs.values()))
                lids = np.unique(default_face.faces[default_face.parts["eye_left"]])
                center, radius = eyeballs["left"]
                for name, depth in (("sunk", 0.3), ("buried", 2.5)):
                    moved = subject.vertices.copy()
                    moved[lids, 2] -= depth * radius  # the lid dips into the eyeball (or far behind it)
                    images[name] = renderer.render(moved)
    pupil = project(layout, center + [0, 0, radius], size)
    assert images["new"][pupil].max() < 60  # the pupil
    row, col = project(layout, center, size)
    window = (slice(row - 12, row + 12), slice(col - 16, col + 16))

    def eyeball_pixels(image):  # the sclera: light grey-white (skin and lids are red-brown)
        rgb = image[window].astype(int)
        return int(((rgb[:, :, 0] - rgb[:, :, 1] < 30) & (rgb.min(axis=2) > 110)).sum())

    shown = {name: eyeball_pixels(image) for name, image in images.items()}
    assert shown["new"] > 20 and shown["old"] < 5  # without the depth test the inside of the skull hides it
    assert abs(shown["sunk"] - shown["new"]) <= 0.15 * shown["new"]  # the lids still cover as much
    assert shown["buried"] > 1.3 * shown["new"]  # lids far behind the eyeball do not show


def test_closed_heads_cull_back_faces_open_masks_do_not(face):
    """A head whose skin closes over the mouth (part mouth_inner) never shows a back face, so the
    renderer culls them; an open mask keeps them (its lip insides would show the background)."""
    from fas_control.render import Renderer
    from fas_control.render.scene import closed_head

    front = face.vertices[:, 2].max() + 0.2
    away = plate((0.0, 0.0), 0.3, front, flip=True)  # a square in front of the face, facing away
    mask, head = with_extra(face, *away), with_extra(face, *away)
    head.parts = {"mouth_inner": np.arange(10)}
    assert closed_head(head) and not closed_head(mask)
    with Renderer(mask, SIZE, SIZE) as renderer:
        seen = renderer.render()
    with Renderer(head, SIZE, SIZE) as renderer:
        culled = renderer.render()
    with Renderer(face, SIZE, SIZE) as renderer:
        bare = renderer.render()
    middle = (slice(SIZE // 2 - 5, SIZE // 2 + 5),) * 2
    assert np.abs(seen[middle].astype(int) - bare[middle]).mean() > 10  # the back face is drawn
    assert np.abs(culled[middle].astype(int) - bare[middle]).mean() < 3  # culled: the face behind it shows


def test_zooming_in_keeps_the_face_in_the_picture(default_face):
    """Zoomed in, the view's centre moves from the head's toward the face's: from three-quarter the
    face (eyes to chin) stays inside the picture instead of sliding off toward the nose side."""
    from fas_control.render.scene import layout_face

    size = 200
    for view in ("front", "three-quarter"):
        layout = layout_face(default_face, size, size, view=view, zoom=2.0)
        for name in ("eye_outer_corner_left", "eye_outer_corner_right", "chin", "nose_tip", "mouth_corner_left"):
            row, col = project(layout, default_face.landmark_position(name), size)
            assert 0 <= row < size and 0 <= col < size, (view, name)
        plain = layout_face(default_face, size, size, view=view, zoom=2.0)
        plain_pose = layout_face(default_face, size, size, view=view, zoom=1.0).camera_pose
        assert not np.allclose(plain.camera_pose[:3, 3], plain_pose[:3, 3])  # the camera did move over


def test_skin_tone_flushes_the_cheeks(default_face):
    from fas_control.render.scene import SKIN_COLOR, skin_colors, skin_tone

    tone = skin_tone(default_face)
    rgb = skin_colors(default_face)[:, :3] * SKIN_COLOR

    def redness(name):
        index = default_face.landmarks[name]
        return rgb[index, 0] / rgb[index, 1]

    assert redness("cheek_left") > redness("forehead_center") + 0.1
    assert redness("cheek_right") > redness("forehead_center") + 0.1
    np.testing.assert_allclose(tone[default_face.landmarks["forehead_center"]], 1.0, atol=0.02)
    assert skin_tone(synthetic_face()) is not None and skin_tone(Face("bare", np.eye(3), [[0, 1, 2]], {})) is None


def test_a_part_weight_colours_by_its_curve_not_its_triangles():
    """Face.part_weights: the part's colour mixes in by the given per-vertex weight (a hairline that
    follows its curve), not by its triangles' corners blurred over the grid; the default face gives
    its hair one that fades in across the hairline."""
    from fas_control.render.scene import PART_MATERIALS, SKIN_COLOR, skin_colors

    sphere = trimesh.creation.icosphere(subdivisions=3)
    vertices, faces = np.asarray(sphere.vertices), np.asarray(sphere.faces)
    top = np.flatnonzero(vertices[faces].mean(axis=1)[:, 1] > 0)
    weight = np.clip(vertices[:, 1] * 2.0, 0.0, 1.0)
    hair = np.asarray(PART_MATERIALS["hair"][0])

    def mix(face):  # share of the hair colour in each vertex's (streaked) colour, by its green channel
        rgb = skin_colors(face)[:, :3] * SKIN_COLOR
        return (SKIN_COLOR[1] - rgb[:, 1]) / (SKIN_COLOR[1] - hair[1])

    plain = mix(Face("parts", vertices, faces, {}, parts={"hair": top}))
    given = mix(Face("parts", vertices, faces, {}, parts={"hair": top}, part_weights={"hair": weight}))
    near = np.abs(vertices[:, 1]) < 0.6  # below the streaks' fade: compare where the streaks are near 1
    assert np.abs(given[near] - weight[near]).max() < 0.25
    assert np.abs(plain[near] - weight[near]).max() > 0.3  # the triangles' own edge is another curve


def test_the_default_hairline_fades_in(default_face):
    """The default face's hair weight: 1 on the scalp, 0 on the face, a soft band between (no steps
    of the grid at the sideburns)."""
    w = default_face.part_weights["hair"]
    assert w.min() >= 0.0 and w.max() <= 1.0
    hair = default_face.part_vertices("hair")
    assert np.median(w[hair]) > 0.95 and w[default_face.landmarks["forehead_center"]] < 0.05
    band = (w > 0.1) & (w < 0.9)
    assert band.sum() > 2.0 * len(hair) ** 0.5  # along the whole hairline, at least two vertices wide


def test_hair_has_streaks_not_a_flat_colour(default_face):
    from fas_control.render.scene import HAIR_STREAKS, SKIN_COLOR, hair_streaks, skin_colors

    streaks = hair_streaks(default_face)[:, 0]
    assert streaks.min() >= 1 - HAIR_STREAKS - 1e-9 and streaks.max() <= 1 + HAIR_STREAKS + 1e-9
    hair = np.setdiff1d(np.unique(default_face.faces[default_face.parts["hair"]]),
                        np.unique(np.delete(default_face.faces, default_face.parts["hair"], axis=0)))
    lum = (skin_colors(default_face)[hair, :3] * SKIN_COLOR).sum(axis=1)
    assert lum.std() / lum.mean() > 0.05  # streaks of lighter and darker hair


@pytest.mark.parametrize("view", ["three-quarter", "profile"])
def test_parts_of_an_open_mask_stay_inside_its_outline_from_the_side(waters_dir, view):
    """From the side, the eyeballs and the mouth bag behind an open mask would stand out past its
    edge; they are kept inside the mask's outline (openings filled)."""
    from scipy.ndimage import binary_dilation, binary_fill_holes

    from fas_control.model import load_face
    from fas_control.render import Renderer

    face, _rig = load_face(f"waters:{waters_dir}")
    size = 384
    for zoom in (1.0, 3.0):
        with Renderer(face, size, size, view=view, zoom=zoom, parts=False) as bare, \
                Renderer(face, size, size, view=view, zoom=zoom) as full:
            outline = binary_dilation(binary_fill_holes(background_mask(bare.render())), iterations=2)
            covered = background_mask(full.render())
        assert not (covered & ~outline).any(), (view, zoom, int((covered & ~outline).sum()))


def test_the_teeth_are_lit_only_as_far_as_the_lips_part():
    """mouth_light: 0 with the lips at rest (the slit between them shows no lit teeth), 1 with the
    jaw open, in between for a small gap; faces without lip landmarks are always lit."""
    from fas_control.model import Deformer, load_face
    from fas_control.render.fast import mouth_light
    from fas_control.render.scene import PART_MATERIALS

    face, rig = load_face("default", resolution=3000)
    deformer = Deformer(face, rig)
    assert mouth_light(face, face.vertices) == 0.0
    assert mouth_light(face, deformer.deform({}, jaw=4.0)) == 1.0
    assert 0.0 < mouth_light(face, deformer.deform({}, jaw=0.1)) < 0.5 < mouth_light(face, deformer.deform({}, jaw=0.3)) < 1.0
    assert mouth_light(Face("bare", np.eye(3), [[0, 1, 2]], {}), np.eye(3)) == 1.0
    assert PART_MATERIALS["teeth"][1][3] < 0 and PART_MATERIALS["tongue"][1][3] < 0
