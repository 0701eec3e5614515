"""The generated default face and its rig (configs/rigs/default.toml)."""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
import trimesh

from fas_control.errors import FasError
from fas_control.model.faces.default import landmark_positions, make_default_face

REPO = Path(__file__).resolve().parent.parent
RIG_PATH = REPO / "configs" / "rigs" / "default.toml"


def _required_landmarks() -> list[str]:
    """Every landmark name docs/architecture.md requires (expanding {left,right})."""
    text = (REPO / "docs" / "architecture.md").read_text()
    section = text.split("## Landmarks every face provides", 1)[1].split("##", 1)[0]
    names = []
    for token in re.findall(r"`([a-z_{},]+)`", section):
        match = re.fullmatch(r"([a-z_]+)\{([a-z,]+)\}", token)
        names += [match.group(1) + s for s in match.group(2).split(",")] if match else [token]
    return names


@pytest.fixture(scope="module")
def face():
    return make_default_face()


@pytest.fixture(scope="module")
def faces_by_resolution():
    return {r: make_default_face(r) for r in (1000, 5000, 30000, 200000)}


def _boundary_loops(face) -> list[set[int]]:
    """Vertex sets of the boundary loops (edges used by exactly one triangle)."""
    edges = np.sort(face.faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    unique, counts = np.unique(edges, axis=0, return_counts=True)
    boundary = unique[counts == 1]
    degree = np.bincount(boundary.ravel(), minlength=len(face.vertices))
    assert set(np.unique(degree[boundary.ravel()])) == {2}, "a boundary vertex is not on a simple loop"
    return [set(c) for c in trimesh.graph.connected_components(boundary, min_len=3)]


# ---------------------------------------------------------------- the mesh

def test_vertex_count_tracks_the_resolution(faces_by_resolution):
    counts = {r: len(f.vertices) for r, f in faces_by_resolution.items()}
    for r, n in counts.items():
        assert 0.85 * r <= n <= 1.15 * r, (r, n)
    assert list(counts.values()) == sorted(counts.values())
    assert 20_000 <= len(make_default_face().vertices) <= 40_000


def test_every_required_landmark_is_present(face):
    required = _required_landmarks()
    assert len(required) == 28
    missing = [n for n in required if n not in face.landmarks]
    assert not missing
    assert all(0 <= i < len(face.vertices) for i in face.landmarks.values())


def test_landmarks_sit_at_the_same_analytic_positions_at_every_resolution(faces_by_resolution):
    reference = landmark_positions()
    for r, f in faces_by_resolution.items():
        for name, position in reference.items():
            np.testing.assert_allclose(f.vertices[f.landmarks[name]], position, atol=1e-9,
                                       err_msg=f"{name} at resolution {r}")


def test_landmarks_follow_the_frame_convention(face):
    p = {n: face.vertices[i] for n, i in face.landmarks.items()}
    for base in ("eye_center", "mouth_corner", "brow_outer", "cheek", "nose_ala"):
        assert p[f"{base}_left"][0] > 0 > p[f"{base}_right"][0], base  # +x is the subject's left
        np.testing.assert_allclose(p[f"{base}_left"] * [-1, 1, 1], p[f"{base}_right"], atol=1e-12)
    assert p["nose_tip"][2] == max(q[2] for q in p.values())  # the face looks toward +z
    assert p["forehead_center"][1] > p["brow_mid_left"][1] > p["eye_center_left"][1] > p["nose_tip"][1]
    assert p["nose_tip"][1] > p["upper_lip_center"][1] > p["lower_lip_center"][1] > p["chin"][1]
    assert p["upper_lid_left"][1] > p["lower_lid_left"][1]
    width = np.ptp(face.vertices[:, 0])  # the head with its ears
    height = np.ptp(face.vertices[:, 1])  # from the bottom of the neck to the crown
    assert 11.5 < width < 15.5 and 18.0 < height < 24.0
    face_width = 2 * face.vertices[face.landmarks["eye_outer_corner_left"], 0]
    assert 5.0 < face_width < 7.0
    assert 8.5 < p["forehead_center"][2] + 0.5 < 10.0


def _skin_faces(face):
    """Skin and mouth cavity triangles (everything but the rigid teeth and tongue)."""
    rigid = np.concatenate([face.parts[n] for n in ("teeth_upper", "teeth_lower", "tongue")])
    return np.delete(face.faces, rigid, axis=0)


class _Mesh:
    def __init__(self, vertices, faces):
        self.vertices, self.faces = vertices, faces


@pytest.mark.parametrize("resolution", [1000, None, 200000])
def test_mesh_is_consistently_outward_without_degenerate_triangles(resolution, faces_by_resolution, face):
    f = face if resolution is None else faces_by_resolution[resolution]
    mesh = trimesh.Trimesh(f.vertices, f.faces, process=False)
    assert f.faces.dtype == np.int64 and f.vertices.dtype == np.float64
    assert mesh.is_winding_consistent
    areas = mesh.area_faces
    assert areas.min() > 0.01 * np.median(areas)
    unique_vertices = np.unique(np.round(f.vertices, 9), axis=0)
    assert len(unique_vertices) == len(f.vertices)
    assert len(np.unique(np.sort(f.faces, axis=1), axis=0)) == len(f.faces)  # no duplicate triangles
    normals = mesh.vertex_normals
    for name in ("forehead_center", "cheek_left", "cheek_right", "chin", "nose_tip", "brow_mid_left"):
        assert normals[f.landmarks[name]][2] > 0.5, name
    skin = trimesh.Trimesh(f.vertices, _skin_faces(f), process=False)
    centre = skin.triangles_center
    front = (centre[:, 2] > 8.0) & (np.abs(centre[:, 1] + 2.2) > 0.8)
    assert (skin.face_normals[front, 2] > 0).mean() > 0.93
    outward = np.einsum("ij,ij->i", skin.face_normals, centre - [0.0, 2.5, 1.0])
    assert (outward > 0).mean() > 0.9  # the skin faces away from the middle of the head


@pytest.mark.parametrize("resolution", [1000, None, 200000])
def test_skin_is_one_manifold_open_only_at_the_neck_and_the_eyes(resolution, faces_by_resolution, face):
    f = face if resolution is None else faces_by_resolution[resolution]
    skin = _skin_faces(f)
    edges = np.sort(skin[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    assert counts.max() == 2  # every edge has one or two triangles: a manifold
    mesh = trimesh.Trimesh(f.vertices, skin, process=False)
    assert len(trimesh.graph.connected_components(mesh.face_adjacency, nodes=np.arange(len(skin)))) == 1
    loops = _boundary_loops(_Mesh(f.vertices, skin))
    assert len(loops) == 3  # the neck and the two eye openings; the mouth is sealed by its cavity
    neck = max(loops, key=len)
    assert f.vertices[sorted(neck), 1].max() < f.vertices[f.landmarks["chin"], 1] - 4.0
    for loop in loops:
        if loop is not neck:
            assert f.vertices[sorted(loop), 1].mean() == pytest.approx(2.45, abs=0.3)


def test_the_head_is_round_with_ears_and_a_neck(face):
    mesh = trimesh.Trimesh(face.vertices, _skin_faces(face), process=False)
    v, normals = face.vertices, mesh.vertex_normals
    cheek = v[face.landmarks["cheek_left"]]
    level = np.abs(v[:, 1] - cheek[1]) < 0.2
    front_of_ears = level & (v[:, 2] > 3.5)
    for sign in (1, -1):
        widest = np.flatnonzero(front_of_ears)[np.argmax(sign * v[front_of_ears, 0])]
        assert sign * normals[widest, 0] > 0.6  # the side of the face turns sideways
        assert v[level, 2].min() < cheek[2] - 12.0  # the back of the skull
        ear = level & (np.abs(v[:, 2] - 0.5) < 1.0)
        skull = level & (np.abs(v[:, 2] + 1.5) < 0.5)
        assert (sign * v[ear, 0]).max() > (sign * v[skull, 0]).max() + 0.6  # the ear stands out
    neck = np.abs(v[:, 1] - (v[face.landmarks["chin"], 1] - 4.0)) < 0.2
    assert 5.5 < np.ptp(v[neck, 0]) < 0.8 * np.ptp(v[level, 0])  # a neck narrower than the head
    crown = v[:, 1].max()
    assert crown > v[face.landmarks["forehead_center"], 1] + 3.0


def test_eye_openings_are_boundary_loops_and_the_mouth_opens_into_its_cavity(face):
    loops = _boundary_loops(_Mesh(face.vertices, _skin_faces(face)))
    lm = face.landmarks
    for side in ("left", "right"):
        names = [f"eye_center_{side}", f"upper_lid_{side}", f"lower_lid_{side}",
                 f"eye_inner_corner_{side}", f"eye_outer_corner_{side}"]
        loop = next(l for l in loops if lm[names[0]] in l)
        assert all(lm[n] in loop for n in names)
        assert len(loop) < len(face.vertices) / 20  # the eye loop, not the neck
        eye = face.vertices[sorted(loop)]
        centre = face.vertices[[lm[names[1]], lm[names[2]]]].mean(axis=0)
        assert eye[:, 0].min() < centre[0] < eye[:, 0].max() and eye[:, 1].min() < centre[1] < eye[:, 1].max()
    on_boundary = set().union(*loops)
    mouth = ("upper_lip_center", "lower_lip_center", "mouth_corner_left", "mouth_corner_right")
    assert not any(lm[n] in on_boundary for n in mouth)
    lips = face.faces[face.parts["lips"]]
    roll = lips[np.isin(lips, face.part_vertices("mouth_inner")).any(axis=1)]  # lip triangles reaching the cavity
    assert all(lm[n] in roll for n in mouth)  # from the lip edges the lips roll in and the cavity begins
    assert lm["upper_lip_center"] != lm["lower_lip_center"]


@pytest.mark.parametrize("resolution", [1000, None, 200000])
def test_teeth_and_tongue_are_closed_and_sit_on_their_side_of_the_mouth_line(resolution, faces_by_resolution, face):
    f = face if resolution is None else faces_by_resolution[resolution]
    lm = f.landmarks
    line = f.vertices[[lm["mouth_corner_left"], lm["mouth_corner_right"]], 1].mean()
    for name in ("teeth_upper", "teeth_lower", "tongue"):
        part = trimesh.Trimesh(f.vertices, f.faces[f.parts[name]], process=False)
        pieces = part.split(only_watertight=False)
        assert all(p.is_watertight and p.is_winding_consistent and p.volume > 0 for p in pieces), name
        assert len(pieces) >= (1 if name == "tongue" else 6)  # ten a row, the six front ones on coarse grids
        y = f.vertices[f.part_vertices(name), 1]
        if name == "teeth_upper":  # the incisal edges reach a little below the line: they show when the lips part
            assert line - 0.25 < y.min() < line - 0.05
        elif name == "teeth_lower":  # the lower incisors bite behind the upper ones, overlapping them
            assert line < y.max() < line + 0.25
        else:
            assert y.max() < line
    upper = f.vertices[f.part_vertices("teeth_upper")]
    assert upper[:, 2].max() < f.vertices[lm["upper_lip_center"], 2] - 0.3  # behind the lips
    cavity = f.vertices[f.part_vertices("mouth_inner")]
    assert (cavity[:, 1] > line + 0.5).any() and (cavity[:, 1] < line - 0.5).any()  # palate and floor


def test_teeth_and_tongue_are_inside_the_head(face):
    triangles = face.vertices[_skin_faces(face)]
    inner = np.concatenate([face.part_vertices(n) for n in ("teeth_upper", "teeth_lower", "tongue")])
    # skin and cavity close the body: from a point in the mouth (not in the flesh) a ray forward
    # (+z) crosses them an even number of times (0 through the lips' slit, 2 through a lip),
    # and backward (-z) it crosses at least the back of the throat and of the head
    for point in face.vertices[inner[::7]] + [1.3e-4, 0.7e-4, 0.0]:  # off the midline's edges
        assert _forward_crossings(triangles, point) % 2 == 0, point
        assert _forward_crossings(triangles * [1, 1, -1], point * [1, 1, -1]) >= 2, point


def _forward_crossings(triangles, point):
    """How many triangles the ray from `point` along +z passes through (2D point-in-triangle in x, y)."""
    a, b, c = (triangles[:, i, :2] - point[:2] for i in range(3))
    cross = lambda p, q: p[:, 0] * q[:, 1] - p[:, 1] * q[:, 0]  # noqa: E731
    w_a, w_b, w_c = cross(b, c), cross(c, a), cross(a, b)
    inside = ((w_a > 0) & (w_b > 0) & (w_c > 0)) | ((w_a < 0) & (w_b < 0) & (w_c < 0))
    total = w_a + w_b + w_c
    z = (w_a * triangles[:, 0, 2] + w_b * triangles[:, 1, 2] + w_c * triangles[:, 2, 2]) / np.where(total == 0, 1, total)
    return int((inside & (z > point[2])).sum())


def test_eyeballs_sit_under_the_lids(face):
    lm = face.landmarks
    for side, sign in (("left", 1), ("right", -1)):
        centre, radius = face.eyeballs[side]
        assert sign * centre[0] > 0
        inner, outer = (face.vertices[lm[f"eye_{k}_corner_{side}"]] for k in ("inner", "outer"))
        iris = 0.2 * np.linalg.norm(outer - inner)
        upper, lower = face.vertices[lm[f"upper_lid_{side}"]], face.vertices[lm[f"lower_lid_{side}"]]
        # the upper lid crosses the top of the iris, the lower lid sits near its bottom edge
        assert centre[1] + 0.5 * iris < upper[1] < centre[1] + 0.95 * iris
        assert centre[1] - 1.1 * iris < lower[1] < centre[1] - 0.8 * iris
        lids = face.part_vertices(f"eye_{side}")
        distance = np.linalg.norm(face.vertices[lids] - centre, axis=1)
        near = np.abs(face.vertices[lids, 1] - centre[1]) < 0.6
        near &= np.abs(face.vertices[lids, 0] - centre[0]) < 0.8
        assert np.all(distance[near] > radius - 0.04)  # the lid margins touch the eyeball ...
        assert np.median(distance[near]) < radius + 0.1  # ... and the lids lie on it
    moved = face.transformed(np.eye(3), np.array([1.0, 2.0, 3.0]), 2.0)
    np.testing.assert_allclose(moved.eyeballs["left"][0], 2.0 * face.eyeballs["left"][0] + [1, 2, 3])
    assert moved.eyeballs["left"][1] == 2.0 * face.eyeballs["left"][1]


PART_NAMES = ("lips", "eye_left", "eye_right", "lash_left", "lash_right", "brow_left", "brow_right", "hair",
              "nostril_left", "nostril_right", "mouth_inner", "teeth_upper", "teeth_lower", "tongue")


@pytest.mark.parametrize("resolution", [1000, None])
def test_parts_are_named_and_do_not_overlap(resolution, faces_by_resolution, face):
    f = face if resolution is None else faces_by_resolution[resolution]
    for name in PART_NAMES:
        part = f.parts[name]
        assert len(part) > 0 and part.min() >= 0 and part.max() < len(f.faces), name
        assert len(np.unique(part)) == len(part)
    owners = np.zeros(len(f.faces), int)
    for name in PART_NAMES:
        if name not in ("lash_left", "lash_right", "nostril_left", "nostril_right"):
            owners[f.parts[name]] += 1
    assert owners.max() == 1  # lashes lie on the lids, nostrils on the nose; nothing else overlaps
    for side, sign in (("left", 1), ("right", -1)):
        for kind in ("brow", "lash", "eye"):
            x = f.vertices[f.part_vertices(f"{kind}_{side}"), 0]
            assert np.all(sign * x > 0), (kind, side)
    brow_y = f.vertices[f.part_vertices("brow_left"), 1].mean()
    lash_y = f.vertices[f.part_vertices("lash_left"), 1].mean()
    eye_y = f.vertices[f.landmarks["eye_center_left"], 1]
    lower_y = f.vertices[f.landmarks["lower_lid_left"], 1]
    assert brow_y > eye_y + 0.5 and lower_y + 0.2 < lash_y < brow_y - 0.3  # the lashes edge the upper lid
    assert f.part_vertices("nothing").size == 0


def test_lip_edges_are_separate_vertices(face):
    lm = face.landmarks
    upper, lower = lm["upper_lip_center"], lm["lower_lip_center"]
    shared = [t for t in face.faces if upper in t and lower in t]
    assert not shared
    gap = face.vertices[upper] - face.vertices[lower]
    assert 0 < gap[1] < 0.3  # lips a little apart at rest


def test_parts_name_triangles_of_the_lips_and_lids(face):
    for name in ("lips", "eye_left", "eye_right"):
        part = face.parts[name]
        assert len(part) > 50 and part.min() >= 0 and part.max() < len(face.faces)
    lips = face.vertices[face.faces[face.parts["lips"]]].mean(axis=1)
    assert np.all(np.abs(lips[:, 1] - face.vertices[face.landmarks["upper_lip_center"], 1]) < 0.7)


def test_too_small_resolution_is_a_user_error():
    with pytest.raises(FasError, match="resolution"):
        make_default_face(10)


def test_absurd_resolution_is_a_user_error_not_an_out_of_memory_kill():
    with pytest.raises(FasError, match="above the maximum"):
        make_default_face(100_000_000)


# ---------------------------------------------------------------- the rig

EXPECTED_MUSCLES = {
    **{f"{n}_{s}": "linear" for n in ("zygomatic_major", "angular_depressor", "frontalis_inner", "frontalis_major",
                                      "frontalis_outer", "labii_nasi", "inner_labii_nasi", "corrugator",
                                      "secondary_frontalis") for s in ("left", "right")},
    "frontalis_sheet_left": "sheet", "frontalis_sheet_right": "sheet",
    "orbicularis_oris": "sphincter_mouth",
    "orbicularis_oculi_left": "sphincter_eye", "orbicularis_oculi_right": "sphincter_eye",
}
# muscles added for the EMFACS AUs (face-aus, docs/facs.md)
EXPECTED_MUSCLES.update({f"{n}_{s}": "linear" for n in ("risorius", "buccinator", "depressor_labii", "mentalis",
                                                        "orbicularis_orbital", "procerus") for s in ("left", "right")})
EXPECTED_MUSCLES.update({f"frontalis_sheet_{p}_{s}": "sheet" for p in ("medial", "lateral") for s in ("left", "right")})
EXPECTED_MUSCLES.update({f"{n}_{s}": "eyelid" for n in ("eyelid_close", "levator_palpebrae") for s in ("left", "right")})


@pytest.fixture(scope="module")
def rig():
    rig_module = pytest.importorskip("fas_control.model.rig")
    return rig_module.load_rig(RIG_PATH)


@pytest.fixture(scope="module")
def deformer(face, rig):
    model = pytest.importorskip("fas_control.model")
    return model.Deformer(face, rig)


def test_rig_loads_with_the_named_muscles_and_a_jaw(rig):
    assert rig.scale == 1.0
    assert {m.name: m.type for m in rig.muscles} == EXPECTED_MUSCLES
    for m in rig.muscles:
        expected = "centre" if m.name == "orbicularis_oris" else m.name.rsplit("_", 1)[1]
        assert m.side == expected, m.name
    assert rig.jaw is not None


def test_rig_landmarks_are_the_face_landmarks(rig, face):
    reference = landmark_positions()
    assert set(rig.landmarks) == set(reference)
    for name, position in rig.landmarks.items():
        np.testing.assert_allclose(position, reference[name], atol=1e-5, err_msg=name)
    rotation, translation, scale = rig.alignment(face)
    np.testing.assert_allclose(rotation, np.eye(3), atol=1e-5)
    np.testing.assert_allclose(translation, 0.0, atol=1e-4)
    assert abs(scale - 1.0) < 1e-5


# (muscle, landmark, expected sign of (dx, dy), 0 = not checked); dx for the subject's left side.
DIRECTIONS = [
    ("zygomatic_major", "mouth_corner", (+1, +1)),  # up and out
    ("angular_depressor", "mouth_corner", (0, -1)),  # down
    ("frontalis_inner", "brow_inner", (0, +1)),
    ("frontalis_major", "brow_mid", (0, +1)),
    ("frontalis_outer", "brow_outer", (0, +1)),
    ("labii_nasi", "mouth_corner", (0, +1)),  # lifts the upper lip
    ("inner_labii_nasi", "nose_ala", (0, +1)),  # wrinkles the nose
    ("corrugator", "brow_inner", (-1, -1)),  # inner brows together and down
    ("secondary_frontalis", "brow_inner", (0, +1)),
    ("frontalis_sheet", "brow_mid", (0, +1)),
    ("frontalis_sheet", "upper_lid", (0, +1)),
    ("orbicularis_oculi", "upper_lid", (0, -1)),  # lids close
    ("orbicularis_oculi", "lower_lid", (0, +1)),
]


@pytest.mark.parametrize("muscle, landmark, signs", DIRECTIONS)
@pytest.mark.parametrize("side", ["left", "right"])
def test_each_muscle_moves_its_landmark_in_the_anatomical_direction(deformer, face, muscle, landmark, signs, side):
    mirror = 1 if side == "left" else -1
    index = face.landmarks[f"{landmark}_{side}"]
    moved = deformer.deform({f"{muscle}_{side}": 1.0})[index] - face.vertices[index]
    sx, sy = signs
    assert np.linalg.norm(moved) > 0.05
    if sx:
        assert np.sign(moved[0]) == sx * mirror, moved
    if sy:
        assert np.sign(moved[1]) == sy, moved
    other = "right" if side == "left" else "left"
    opposite = face.landmarks[f"{landmark}_{other}"]
    away = deformer.deform({f"{muscle}_{other}": 1.0})[opposite] - face.vertices[opposite]
    np.testing.assert_allclose(away * [-1, 1, 1], moved, atol=1e-9)  # the two sides mirror each other


def test_no_linear_or_sheet_muscle_folds_the_skin_at_full_activation(deformer, face, rig):
    def normals(vertices):
        t = vertices[face.faces]
        return np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])

    rest = normals(face.vertices)
    for muscle in rig.muscles:
        if muscle.type not in ("linear", "sheet"):
            continue
        moved = normals(deformer.deform({muscle.name: 2.0}))
        flipped = int((np.einsum("ij,ij->i", rest, moved) <= 0).sum())
        assert flipped == 0, (muscle.name, flipped)


def test_mouth_sphincter_draws_the_corners_in(deformer, face):
    v = deformer.deform({"orbicularis_oris": 1.0})
    for side, sign in (("left", 1), ("right", -1)):
        i = face.landmarks[f"mouth_corner_{side}"]
        assert sign * (v[i, 0] - face.vertices[i, 0]) < -0.05


def test_jaw_opens_a_gap_between_the_lips_and_keeps_the_corners(deformer, face):
    lm = face.landmarks
    rest_gap = face.vertices[lm["upper_lip_center"], 1] - face.vertices[lm["lower_lip_center"], 1]
    v = deformer.deform({}, jaw=4.0)
    gap = v[lm["upper_lip_center"], 1] - v[lm["lower_lip_center"], 1]
    assert gap > rest_gap + 0.25
    np.testing.assert_allclose(v[lm["upper_lip_center"]], face.vertices[lm["upper_lip_center"]], atol=1e-12)
    lower_drop = face.vertices[lm["lower_lip_center"], 1] - v[lm["lower_lip_center"], 1]
    for side in ("left", "right"):  # the corners go down part of the way (jaw weight.corner_drop), no further
        corner_drop = face.vertices[lm[f"mouth_corner_{side}"], 1] - v[lm[f"mouth_corner_{side}"], 1]
        assert 0.0 <= corner_drop < 0.6 * lower_drop
    assert v[lm["chin"], 1] < face.vertices[lm["chin"], 1] - 0.25
    np.testing.assert_array_equal(deformer.deform({}, jaw=0.0), face.vertices)


def test_rig_serves_the_face_at_every_resolution(rig, faces_by_resolution):
    model = pytest.importorskip("fas_control.model")
    small = faces_by_resolution[1000]
    v = model.Deformer(small, rig).deform({"zygomatic_major_left": 1.0})
    i = small.landmarks["mouth_corner_left"]
    assert v[i, 1] > small.vertices[i, 1] + 0.05


# ---------------------------------------------------------------- the picture

def test_render_at_rest(face, test_output):
    from fas_control import render

    path = test_output / "default-face.png"
    render.render_png(face, face.vertices, path, width=400, height=500)
    from PIL import Image
    image = np.asarray(Image.open(path).convert("RGB")).astype(int)
    background = image[2, 2]
    covered = np.abs(image - background).sum(axis=2) > 30
    assert 0.3 < covered.mean() < 0.9
    assert covered[image.shape[0] // 2, image.shape[1] // 2]


def test_the_cavity_lies_inside_the_skin(face):
    """Just behind every cavity vertex (away from the air of the mouth) is flesh: a ray forward from
    there leaves the closed skin-and-cavity surface an odd number of times, so no wall pokes out."""
    faces = _skin_faces(face)
    normals = trimesh.Trimesh(face.vertices, faces, process=False).vertex_normals
    triangles = face.vertices[faces]
    cavity = face.part_vertices("mouth_inner")
    for i in cavity[::2]:
        point = face.vertices[i] - 0.01 * normals[i] + [1.3e-4, 0.7e-4, 0.0]
        assert _forward_crossings(triangles, point) % 2 == 1, face.vertices[i]


def _crossing_edges(vertices, faces, chunk=400):
    """Edges that pass through a triangle they do not share a vertex with (a self-intersection)."""
    edges = np.unique(np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1), axis=0)
    tri = vertices[faces]
    t_lo, t_hi = tri.min(axis=1), tri.max(axis=1)
    found = []
    for start in range(0, len(edges), chunk):
        e = edges[start:start + chunk]
        p, q = vertices[e[:, 0]], vertices[e[:, 1]]
        lo, hi = np.minimum(p, q), np.maximum(p, q)
        ei, ti = np.nonzero(np.all((lo[:, None] <= t_hi[None]) & (hi[:, None] >= t_lo[None]), axis=2))
        keep = ~(faces[ti] == e[ei, 0:1]).any(axis=1) & ~(faces[ti] == e[ei, 1:2]).any(axis=1)
        ei, ti = ei[keep], ti[keep]
        a, b, c = tri[ti, 0], tri[ti, 1], tri[ti, 2]
        d = q[ei] - p[ei]
        e1, e2 = b - a, c - a
        h = np.cross(d, e2)
        det = np.einsum("ij,ij->i", e1, h)
        ok = np.abs(det) > 1e-12
        inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
        s = p[ei] - a
        u = inv * np.einsum("ij,ij->i", s, h)
        qv = np.cross(s, e1)
        v = inv * np.einsum("ij,ij->i", d, qv)
        t = inv * np.einsum("ij,ij->i", e2, qv)
        hit = ok & (u > 1e-9) & (v > 1e-9) & (u + v < 1 - 1e-9) & (t > 1e-9) & (t < 1 - 1e-9)
        found.extend(start + ei[hit])
    return edges[np.unique(np.asarray(found, dtype=int))] if found else np.zeros((0, 2), int)


@pytest.mark.parametrize("resolution", [1000, 5000])
def test_no_self_intersection_at_rest(resolution, faces_by_resolution):
    f = faces_by_resolution[resolution]
    crossing = _crossing_edges(f.vertices, f.faces)
    assert len(crossing) == 0, f.vertices[crossing[:5].ravel()]


def test_the_crossing_check_finds_a_pierced_triangle():
    vertices = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0.2, 0.2, -1], [0.2, 0.2, 1], [0.3, 0.2, 1]], float)
    assert len(_crossing_edges(vertices, np.array([[0, 1, 2], [3, 4, 5]]))) == 2  # two edges pierce it
    apart = vertices + np.array([[0, 0, 0]] * 3 + [[0, 0, 2]] * 3)  # lifted clear of the first triangle
    assert len(_crossing_edges(apart, np.array([[0, 1, 2], [3, 4, 5]]))) == 0


@pytest.mark.parametrize("resolution", [1000, None])
def test_the_lower_incisors_bite_behind_the_upper_ones(resolution, faces_by_resolution, face):
    """Where the incisors overlap in height (the overbite) the lower ones lie behind the upper ones."""
    f = face if resolution is None else faces_by_resolution[resolution]
    upper = f.vertices[f.part_vertices("teeth_upper")]
    lower = f.vertices[f.part_vertices("teeth_lower")]
    upper, lower = upper[np.abs(upper[:, 0]) < 0.3], lower[np.abs(lower[:, 0]) < 0.3]
    band = upper[upper[:, 1] < lower[:, 1].max()]
    assert len(band) > 0  # they do overlap
    assert lower[:, 2].max() < band[:, 2].min()
