"""Rig loading, validation errors (file:line: muscle: field), alignment, and the Deformer on a synthetic face."""
from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from fas_control.errors import ConfigError, ConfigErrors, FasError
from fas_control.model import Deformer, Face, load_rig, parse_rig, umeyama

REPO = Path(__file__).resolve().parent.parent

LANDMARK_POINTS = {
    "forehead_center": (0, 5.2), "nose_tip": (0, 0.0), "chin": (0, -4.6),
    "mouth_corner_left": (1.6, -2.2), "mouth_corner_right": (-1.6, -2.2),
    "upper_lip_center": (0, -2.1), "lower_lip_center": (0, -2.3),
    "eye_inner_corner_left": (1.0, 2.4), "eye_outer_corner_left": (3.0, 2.4),
    "eye_inner_corner_right": (-1.0, 2.4), "eye_outer_corner_right": (-3.0, 2.4),
    "brow_inner_left": (1.0, 3.6), "brow_outer_left": (3.2, 3.6),
}


def synthetic_face(n=61) -> Face:
    """A curved grid 'face' (z bulges toward +z) with landmarks on grid vertices."""
    xs, ys = np.linspace(-5, 5, n), np.linspace(-7, 7, int(n * 1.4))
    xx, yy = np.meshgrid(xs, ys)
    zz = 8.0 - 0.08 * xx ** 2 - 0.02 * yy ** 2
    vertices = np.column_stack([xx.ravel(), yy.ravel(), zz.ravel()])
    w = len(xs)
    i, j = np.meshgrid(np.arange(len(ys) - 1), np.arange(w - 1), indexing="ij")
    a = (i * w + j).ravel()
    faces = np.vstack([np.column_stack([a, a + 1, a + w + 1]), np.column_stack([a, a + w + 1, a + w])])
    landmarks = {k: int(np.argmin(np.linalg.norm(vertices[:, :2] - p, axis=1))) for k, p in LANDMARK_POINTS.items()}
    return Face("synthetic", vertices, faces, landmarks)


def rig_text(face: Face, rotation=np.eye(3), translation=np.zeros(3), scale=1.0) -> str:
    """A rig with one muscle of each type; its landmark table is the face's landmarks moved by the similarity."""
    lm = "\n".join(f"{k} = [{', '.join(f'{c:.12g}' for c in scale * rotation @ face.landmark_position(k) + translation)}]"
                   for k in face.landmarks)
    return textwrap.dedent("""\
        name = "synthetic"
        scale = 1.0

        [landmarks]
        {lm}

        [[muscle]]
        name = "zygomatic_left"
        type = "linear"
        side = "left"
        head = {{ landmark = "mouth_corner_left" }}
        tail = {{ landmark = "mouth_corner_left", offset = [1.8, 2.8, -1.0] }}
        fall_start = 0.5
        fall_end = 4.5
        zone = 40.0

        [[muscle]]
        name = "frontalis_left"
        type = "sheet"
        side = "left"
        attachment = [{{ landmark = "brow_inner_left", offset = [0, 2.5, -0.5] }}, {{ landmark = "brow_outer_left", offset = [0, 2.5, -0.6] }}]
        insertion = [{{ landmark = "brow_inner_left" }}, {{ landmark = "brow_outer_left" }}]
        length = 4.5
        width = 2.6

        [[muscle]]
        name = "oris"
        type = "sphincter_mouth"
        side = "centre"
        centre = {{ landmark = ["upper_lip_center", "lower_lip_center"] }}
        major_axis = [1.0, 0.0, 0.0]
        semi_major = 2.2
        semi_minor = 1.2
        bulge = 10.0

        [[muscle]]
        name = "oculi_left"
        type = "sphincter_eye"
        side = "left"
        centre = {{ landmark = ["eye_inner_corner_left", "eye_outer_corner_left"] }}
        major_axis = [1.0, 0.0, 0.0]
        semi_major = 1.4
        semi_minor = 0.9
        bulge = 30.0

        [jaw]
        pivot = {{ landmark = "nose_tip", offset = [0, -1.0, -6.0] }}
        axis = [1.0, 0.0, 0.0]
        degrees_per_unit = 1.0
        region = {{ below = "mouth_opening", margin = 0.0 }}
        weight = {{ corners = ["mouth_corner_left", "mouth_corner_right"], falloff = 1.5 }}
        overrides = []
        """).format(lm=lm)


@pytest.fixture(scope="module")
def face():
    return synthetic_face()


def write(tmp_path, text, name="rig.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


# ------------------------------------------------------------------ validation
def test_loads_the_documented_example_schema(tmp_path):
    doc = (REPO / "docs" / "rig-format.md").read_text()
    example = doc.split("```toml\n", 1)[1].split("```", 1)[0]
    rig = load_rig(write(tmp_path, example))
    assert [m.type for m in rig.muscles] == ["linear", "sheet", "sphincter_mouth", "sphincter_eye", "eyelid"]
    assert rig.jaw is not None and rig.jaw.corners == ("mouth_corner_left", "mouth_corner_right")
    assert rig.jaw.roundness == 0.6
    lid = rig.muscles[-1].params
    assert lid["corners"] == ("eye_inner_corner_left", "eye_outer_corner_left") and lid["direction"] == "close"


def test_rig_types_module_breaks_the_waters_import_cycle():
    """faces/waters.py needs the rig's data types only; rig.py re-exports them."""
    import ast
    from fas_control.model import rig, rig_types
    source = (REPO / "fas_control" / "model" / "faces" / "waters.py").read_text()
    imported = {n.module for n in ast.walk(ast.parse(source)) if isinstance(n, ast.ImportFrom)}
    assert "rig" not in imported and "rig_types" in imported
    assert rig.Muscle is rig_types.Muscle and rig.PointRef is rig_types.PointRef


@pytest.mark.parametrize("weight, words", [
    ("roundness = 1.5", ["roundness", "<= 1"]),
    ('shape = "round"', ["weight", "roundness"]),
])
def test_jaw_roundness_is_validated(tmp_path, weight, words):
    text = ('[jaw]\npivot = [0.0, 0.0, 0.0]\n'
            f'weight = {{ corners = ["a", "b"], falloff = 1.5, {weight} }}\n')
    with pytest.raises(ConfigError) as info:
        parse_rig(text, "jaw.toml")
    assert str(info.value).startswith("jaw.toml:3: jaw")
    for w in words:
        assert w in str(info.value)


@pytest.mark.parametrize("old, new, line_key, field, words", [
    ("zone = 40.0", "zone = 95.0", "zone = 95.0", "muscle 'zygomatic_left': zone", "< 90"),
    ("fall_end = 4.5", "fall_end = 0.2", "fall_end = 0.2", "muscle 'zygomatic_left': fall_end", "greater than fall_start"),
    ('type = "sheet"', 'type = "sheeet"', 'type = "sheeet"', "muscle 'frontalis_left': type", "must be one of"),
    ('side = "centre"', 'side = "middle"', 'side = "middle"', "muscle 'oris': side", "must be one of"),
    ("semi_minor = 0.9", "semi_minor = 1.9", "semi_minor = 1.9", "muscle 'oculi_left': semi_minor", "semi_major"),
    ("bulge = 10.0", "bulge = -1", "bulge = -1", "muscle 'oris': bulge", "> 0"),
    ("zone = 40.0", "zone = 40.0\nedge_blend = 2.0", "edge_blend = 2.0", "muscle 'zygomatic_left': edge_blend", "1.5"),
    ("bulge = 10.0", "bulge = 10.0\nstrenght = 2", "strenght = 2", "muscle 'oris': strenght", "unknown field"),
    ("major_axis = [1.0, 0.0, 0.0]\nsemi_major = 2.2", "major_axis = [1.0, 0.0]\nsemi_major = 2.2",
     "major_axis = [1.0, 0.0]", "muscle 'oris': major_axis", "three numbers"),
    ("falloff = 1.5", "falloff = 0", "weight = {", "jaw: weight.falloff", "> 0"),
    ("degrees_per_unit = 1.0", "degrees_per_unit = 1.0\nsphincter_give = 1.5", "sphincter_give = 1.5",
     "jaw: sphincter_give", "1"),
])
def test_validation_error_names_file_line_muscle_field(tmp_path, face, old, new, line_key, field, words):
    text = rig_text(face)
    assert old in text
    bad = text.replace(old, new, 1)
    path = write(tmp_path, bad)
    with pytest.raises(ConfigError) as info:
        load_rig(path)
    line = next(i + 1 for i, l in enumerate(bad.splitlines()) if l.strip().startswith(line_key))
    message = str(info.value)
    assert message.startswith(f"{path}:{line}: {field}: "), message
    assert words in message
    assert "\n" not in message


def test_sheet_length_is_checked_once_landmarks_are_resolved(tmp_path, face):
    bad = rig_text(face).replace("length = 4.5", "length = 1.0")
    path = write(tmp_path, bad)
    rig = load_rig(path)
    line = bad.splitlines().index("length = 1.0") + 1
    with pytest.raises(ConfigError, match=rf"^{path}:{line}: muscle 'frontalis_left': length: must be at least"):
        Deformer(face, rig)


def test_missing_field_and_several_errors_are_all_reported(tmp_path, face):
    text = rig_text(face).replace("fall_start = 0.5\n", "").replace("width = 2.6", "width = -2")
    path = write(tmp_path, text)
    with pytest.raises(ConfigErrors) as info:
        load_rig(path)
    lines = str(info.value).splitlines()
    assert any("muscle 'zygomatic_left': fall_start: missing" in l for l in lines)
    assert any("muscle 'frontalis_left': width:" in l for l in lines)
    assert all(l.startswith(f"{path}:") for l in lines)


def test_duplicate_names_and_bad_toml(tmp_path, face):
    text = rig_text(face).replace('name = "oris"', 'name = "zygomatic_left"')
    with pytest.raises(ConfigError, match="muscle 'zygomatic_left': name: defined twice"):
        parse_rig(text, "r.toml")
    with pytest.raises(ConfigError, match=r"^r\.toml:3: not valid TOML"):
        parse_rig('name = "x"\nscale = 1\nbroken = = 2\n', "r.toml")
    with pytest.raises(FasError, match="rig file not found"):
        load_rig(tmp_path / "nope.toml")


def test_unknown_landmark_is_reported_at_alignment(face):
    rig = parse_rig(rig_text(face).replace('landmark = "nose_tip", offset', 'landmark = "nose_tipp", offset'), "r.toml")
    with pytest.raises(FasError, match="unknown landmark 'nose_tipp'.*jaw"):
        Deformer(face, rig)


# ------------------------------------------------------------------ alignment
def test_umeyama_recovers_a_similarity():
    rng = np.random.default_rng(1)
    src = rng.normal(size=(8, 3))
    rot = Rotation.random(random_state=2).as_matrix()
    r, t, s = umeyama(src, 2.5 * src @ rot.T + [1, 2, 3])
    np.testing.assert_allclose(r, rot, atol=1e-12)
    np.testing.assert_allclose(t, [1, 2, 3], atol=1e-12)
    assert s == pytest.approx(2.5)


def test_rig_in_another_frame_aligns_to_the_same_deformation(face):
    """A rig written in a rotated, scaled frame (with scale adjusted) deforms exactly like the mesh-frame rig."""
    rot = Rotation.from_euler("xyz", [20, -35, 50], degrees=True).as_matrix()
    base = parse_rig(rig_text(face), "a.toml")
    other = parse_rig(rig_text(face), "b.toml").transformed(rot, [3.0, -1.0, 2.0], 0.5)
    acts = {"zygomatic_left": 1.2, "frontalis_left": 0.7, "oris": 1.5, "oculi_left": 2.0}
    for combine in ("sum", "sequential", "average"):
        np.testing.assert_allclose(Deformer(face, other, combine).deform(acts, jaw=3.0),
                                   Deformer(face, base, combine).deform(acts, jaw=3.0), atol=1e-9)


@pytest.mark.parametrize("variant", ["smooth", "paper"])
def test_deformer_equivariance_mesh_only_and_mesh_with_rig(face, variant):
    rot = Rotation.random(random_state=5).as_matrix()
    t, s = np.array([0.5, -2.0, 7.0]), 1.7
    rig = parse_rig(rig_text(face), "r.toml")
    moved_face = face.transformed(rot, t, s)
    for name in ["zygomatic_left", "frontalis_left", "oris", "oculi_left", None]:
        acts = {name: 1.6} if name else {}
        jaw = 0.0 if name else 4.0
        ref = Deformer(face, rig, variant=variant).deform(acts, jaw)
        expected = s * ref @ rot.T + t
        got_mesh_only = Deformer(moved_face, rig, variant=variant).deform(acts, jaw)
        got_both = Deformer(moved_face, rig.transformed(rot, t, s), variant=variant).deform(acts, jaw)
        np.testing.assert_allclose(got_mesh_only, expected, atol=1e-9)
        np.testing.assert_allclose(got_both, expected, atol=1e-9)
        assert np.abs(ref - face.vertices).max() > 1e-2


# ------------------------------------------------------------------ deformer on the synthetic face
@pytest.mark.parametrize("combine", ["sum", "sequential", "average"])
@pytest.mark.parametrize("variant", ["smooth", "paper"])
def test_zero_activations_give_rest_exactly(face, combine, variant):
    d = Deformer(face, parse_rig(rig_text(face), "r.toml"), combine, variant)
    assert np.array_equal(d.deform({}), face.vertices)
    assert np.array_equal(d.deform({n: 0.0 for n in d.muscle_names}, jaw=0.0), face.vertices)
    assert np.array_equal(d.deform_vector(np.zeros(len(d.muscle_names))), face.vertices)


def test_sum_is_linear_and_deform_vector_matches(face):
    d = Deformer(face, parse_rig(rig_text(face), "r.toml"))
    rng = np.random.default_rng(0)
    a, b = rng.uniform(0, 1, 4), rng.uniform(0, 1, 4)
    rest = face.vertices
    lhs = d.deform_vector(0.6 * a + 0.9 * b) - rest
    np.testing.assert_allclose(lhs, 0.6 * (d.deform_vector(a) - rest) + 0.9 * (d.deform_vector(b) - rest), atol=1e-12)
    np.testing.assert_array_equal(d.deform(dict(zip(d.muscle_names, a))), d.deform_vector(a))
    assert d.sides == {"zygomatic_left": "left", "frontalis_left": "left", "oris": "centre", "oculi_left": "left"}


def test_sequential_and_average_differ_from_sum_where_muscles_overlap(face):
    rig = parse_rig(rig_text(face), "r.toml")
    acts = {"zygomatic_left": 2.0, "oris": 2.0}
    out = {c: Deformer(face, rig, c).deform(acts) for c in ("sum", "sequential", "average")}
    assert np.abs(out["sum"] - out["sequential"]).max() > 1e-3
    assert np.abs(out["sum"] - out["average"]).max() > 1e-3
    single = {"oris": 1.3}
    np.testing.assert_allclose(Deformer(face, rig, "average").deform(single), Deformer(face, rig).deform(single),
                               atol=1e-12)


def test_average_is_continuous_when_a_second_muscle_leaves_zero(face):
    d = Deformer(face, parse_rig(rig_text(face), "r.toml"), "average")
    base = d.deform({"oris": 1.5})
    for eps in (1e-4, 1e-6):
        step = np.abs(d.deform({"oris": 1.5, "zygomatic_left": eps}) - base).max()
        assert step < 50 * eps


@pytest.mark.parametrize("acts, jaw, words", [
    ({"oris": 2.5}, 0.0, "muscle 'oris': value 2.5 is outside the range 0.0-2.0"),
    ({"oris": -0.1}, 0.0, "muscle 'oris': value -0.1 is outside the range 0.0-2.0"),
    ({"oris": float("nan")}, 0.0, "muscle 'oris'"),
    ({}, 4.5, "jaw: value 4.5 is outside the range 0.0-4.0"),
    ({"orbis": 1.0}, 0.0, "unknown muscle 'orbis'"),
])
def test_out_of_range_and_unknown_raise_never_clamp(face, acts, jaw, words):
    d = Deformer(face, parse_rig(rig_text(face), "r.toml"))
    with pytest.raises(FasError) as info:
        d.deform(acts, jaw)
    assert words in str(info.value)
    vec = np.zeros(len(d.muscle_names))
    vec[2] = 2.0001
    with pytest.raises(FasError, match="muscle 'oris'.*0.0-2.0"):
        d.deform_vector(vec)


def test_jaw_overrides_replace_rule_weights(face):
    text = rig_text(face)
    rig = parse_rig(text, "r.toml")
    idx, w = Deformer(face, rig).jaw_weights
    chosen = int(idx[np.argmax(w)])
    top = int(np.argmax(face.vertices[:, 1]))
    rig2 = parse_rig(text.replace("overrides = []", f"overrides = [[{chosen}, 0.0], [{top}, 0.5]]"), "r.toml")
    idx2, w2 = Deformer(face, rig2).jaw_weights
    assert chosen not in idx2 and dict(zip(idx2.tolist(), w2))[top] == 0.5
    bad = parse_rig(text.replace("overrides = []", "overrides = [[999999, 1.0]]"), "r.toml")
    with pytest.raises(FasError, match="overrides: vertex 999999 out of range"):
        Deformer(face, bad)


@pytest.mark.parametrize("variant", ["smooth", "paper"])
def test_one_muscle_with_jaw_is_the_same_in_every_mode(face, variant):
    """With a single muscle nothing interacts, so the fast sum path (and its jaw) must equal the others."""
    rig = parse_rig(rig_text(face), "r.toml")
    modes = {c: Deformer(face, rig, c, variant) for c in ("sum", "sequential", "average")}
    for name in modes["sum"].muscle_names:
        outs = [d.deform({name: 1.8}, jaw=3.5) for d in modes.values()]
        np.testing.assert_allclose(outs[0], outs[1], atol=1e-12)
        np.testing.assert_allclose(outs[0], outs[2], atol=1e-12)
        assert np.abs(outs[0] - face.vertices).max() > 1e-2
