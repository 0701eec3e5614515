"""The skin cut into a per-frame part and a static rest drawn once (render/split.py): same pictures."""
from __future__ import annotations

import numpy as np
import pytest
import trimesh

from fas_control.render.normals import VertexNormals
from fas_control.render.split import SplitNormals, split_skin

pytestmark = pytest.mark.render

SIZE = 160


def strip_mesh(n: int = 6):
    """A flat n x n grid of vertices, two triangles a square."""
    x, y = np.meshgrid(np.arange(n, dtype=float), np.arange(n, dtype=float))
    vertices = np.column_stack([x.ravel(), y.ravel(), np.zeros(n * n)])
    i = np.arange(n - 1)
    a = (i[None, :] + n * i[:, None]).ravel()
    faces = np.vstack([np.column_stack([a, a + 1, a + n]), np.column_stack([a + 1, a + n + 1, a + n])])
    return vertices, faces


def test_split_redraws_the_moving_vertices_triangles_and_their_shading_ring():
    vertices, faces = strip_mesh()
    split = split_skin(faces, len(vertices), [0])  # one corner vertex may move
    assert split.fixed.tolist() == list(range(1, len(vertices)))
    changing = {tuple(sorted(split.drawn[f])) for f in split.changing_faces}
    assert changing == {tuple(sorted(f)) for f in faces if 0 in f}
    # the corner's neighbours turn their normals, so every triangle round them is redrawn too
    turning = set(np.unique(faces[[0 in f for f in faces]]))
    redrawn = {tuple(sorted(split.drawn[f])) for f in split.drawn_faces}
    assert redrawn == {tuple(sorted(f)) for f in faces if set(f) & turning}
    static = {tuple(sorted(f)) for f in split.static_faces}
    assert not static & redrawn and len(static) + len(redrawn) == len(faces)


def test_split_normals_match_the_whole_skins_on_the_drawn_vertices():
    sphere = trimesh.creation.icosphere(subdivisions=3)
    vertices, faces = np.asarray(sphere.vertices), np.asarray(sphere.faces)
    moving = vertices[:, 2] > 0.6
    split = split_skin(faces, len(vertices), moving)
    moved = vertices.copy()
    moved[moving] *= [1.2, 0.9, 1.3]
    whole = VertexNormals(faces, len(vertices)).area_sums(moved)[split.drawn]
    np.testing.assert_allclose(SplitNormals(split, faces, vertices)(moved[split.drawn]), whole, rtol=1e-4, atol=1e-6)


@pytest.fixture(scope="module")
def rigged():
    from fas_control.model import Deformer, load_face

    face, rig = load_face("default", resolution=6000)
    return face, Deformer(face, rig)


def poses(deformer):
    names = deformer.muscle_names
    return [deformer.deform({}, 0.0), deformer.deform({m: 1.0 for m in names}, 2.5),
            deformer.deform({m: 0.5 + 0.4 * np.sin(i) for i, m in enumerate(names)}, 1.0)]


def assert_same_picture(image, reference):
    """Equal up to float rounding of the normals: a level at a handful of pixels."""
    diff = np.abs(image.astype(int) - reference)
    assert diff.max() <= 2 and (diff.max(axis=2) > 0).sum() <= 12, (diff.max(), (diff.max(axis=2) > 0).sum())


def test_the_cut_skin_renders_the_picture_the_whole_skin_does(rigged):
    from fas_control.render import Renderer
    from fas_control.render.split import movable_vertices

    face, deformer = rigged
    moving = movable_vertices(deformer)
    assert 0.2 < moving.mean() < 0.8  # the back of the head, hair, neck and ears never move
    with Renderer(face, SIZE, SIZE, moving=moving) as cut, Renderer(face, SIZE, SIZE, moving=False) as whole, \
            Renderer(face, SIZE, SIZE, view="three-quarter") as learned, \
            Renderer(face, SIZE, SIZE, view="three-quarter", moving=False) as whole_turned:
        assert cut.split_share is not None and cut.split_share < 0.75
        assert whole.split_share is None
        for vertices in poses(deformer):
            assert_same_picture(cut.render(vertices), whole.render(vertices))
        shapes = poses(deformer)
        for k in range(Renderer.LEARN_FRAMES + 3):  # no rig given: drawn whole, then cut for what moved
            assert (learned.split_share is None) == (k < Renderer.LEARN_FRAMES)
            assert_same_picture(learned.render(shapes[k % 3]), whole_turned.render(shapes[k % 3]))
        # a frame that moves a vertex outside the set (the back of the head) is still drawn right
        pushed = poses(deformer)[1].copy()
        back = face.vertices[:, 2] < np.percentile(face.vertices[:, 2], 10)
        assert not moving[back].any()
        pushed[back] += [0.0, 0.3, 0.0]
        assert_same_picture(cut.render(pushed), whole.render(pushed))
        assert cut.split_share > 0.5  # the set grew to take the moved back in
        assert_same_picture(cut.render(poses(deformer)[2]), whole.render(poses(deformer)[2]))


def test_mostly_moving_frames_draw_the_whole_skin_and_recuts_leak_nothing(rigged):
    from fas_control.render import Renderer
    from fas_control.render.split import movable_vertices

    face, deformer = rigged
    shapes = poses(deformer)
    rng = np.random.default_rng(3)
    with Renderer(face, SIZE, SIZE, moving=movable_vertices(deformer)) as renderer, \
            Renderer(face, SIZE, SIZE, moving=False) as whole:
        renderer.NARROW_FRAMES = 10**9  # the rig's cut only (narrow cuts: the next test)
        renderer.render(shapes[1])
        counts = renderer.gl_object_counts()
        for k in range(6):  # each frame moves a new patch: a new cut each time
            moved = shapes[1].copy()
            patch = np.linalg.norm(face.vertices - face.vertices[rng.integers(len(face.vertices))], axis=1) < 1.0
            moved[patch] += 0.05
            assert_same_picture(renderer.render(moved), whole.render(moved))
        assert renderer.gl_object_counts() == counts
        everything = face.vertices * 1.01  # every vertex moves: the cut saves nothing, the skin is drawn whole
        assert_same_picture(renderer.render(everything), whole.render(everything))
        assert renderer.split_share is None
        assert_same_picture(renderer.render(shapes[2]), whole.render(shapes[2]))


def test_an_open_mask_cut_keeps_its_parts_behind_the_skin(waters_dir):
    """The Waters mask (parts always behind the skin, not depth-tested): its lower face cut out and
    moved, eyes and mouth bag in the backdrop, the same picture as the whole draw."""
    from fas_control.model import load_face
    from fas_control.render import Renderer

    face, _rig = load_face(f"waters:{waters_dir}")
    lower = face.vertices[:, 1] < face.landmark_position("nose_tip")[1]
    opened = face.vertices.copy()
    opened[lower] += (face.vertices[lower] - face.landmark_position("nose_tip")) * [0.1, 0.25, 0.0]
    with Renderer(face, SIZE, SIZE, moving=lower) as cut, Renderer(face, SIZE, SIZE, moving=False) as whole:
        assert cut.split_share is not None and not cut._draw.parts_depth_tested
        for vertices in (face.vertices, opened):
            assert_same_picture(cut.render(vertices), whole.render(vertices))


def test_one_part_moving_gets_a_narrow_cut_and_every_frame_stays_right(rigged):
    """One fader moving (the lip corners) over a held face: after NARROW_FRAMES frames the skin is cut
    narrow in the current pose (once the frame is handed on: after_frame) and a frame redraws only that part; a frame moving something else is
    drawn with the rig's cut, and a new steady part gets a new narrow cut. The picture never changes."""
    from fas_control.render import Renderer
    from fas_control.render.split import movable_vertices

    face, deformer = rigged
    names = deformer.muscle_names
    held = {m: 0.4 for m in names if m.startswith("frontalis")}

    def frame(corner, jaw=0.2, brow=0.4):
        inner = {m: brow for m in names if m.startswith("frontalis_inner")}
        return deformer.deform({**held, **inner, **{m: corner for m in names if m.startswith("zygomatic_major")}}, jaw)

    with Renderer(face, SIZE, SIZE, moving=movable_vertices(deformer)) as cut, \
            Renderer(face, SIZE, SIZE, moving=False) as whole:
        for k in range(Renderer.NARROW_FRAMES + 4):
            vertices = frame(0.1 * (k + 1))
            assert_same_picture(cut.render(vertices), whole.render(vertices))
            cut.after_frame()
        assert cut.narrow_cuts == 1
        renderer_counts = cut.gl_object_counts()
        assert cut.narrow_share is not None and cut.narrow_share < 0.5 * cut.split_share
        opened = frame(0.9, jaw=1.5)  # the jaw too: outside the narrow part, drawn with the rig's cut
        assert_same_picture(cut.render(opened), whole.render(opened))
        cut.after_frame()
        assert cut.narrow_cuts == 1
        for k in range(Renderer.NARROW_EVERY + Renderer.NARROW_FRAMES + 2):  # now the brows move on their own
            vertices = frame(0.9, jaw=1.5, brow=0.4 + 0.01 * k)
            picture = cut.render(vertices)
            if k % 8 == 0:
                assert_same_picture(picture, whole.render(vertices))
            cut.after_frame()
        assert cut.narrow_cuts == 2
        assert_same_picture(cut.render(vertices), whole.render(vertices))
        assert cut.gl_object_counts() == renderer_counts  # the old narrow cut's objects were freed
