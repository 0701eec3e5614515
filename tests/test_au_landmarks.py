"""Each shipped AU moves the face's landmarks the FACS way, on both shipped faces (vertex positions)."""
from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from fas_control.facs import Resolver, load_emotions, load_library
from fas_control.state import FaceState

REPO = Path(__file__).resolve().parent.parent
SHIPPED = [1, 2, 4, 5, 6, 7, 9, 10, 12, 14, 15, 16, 17, 20, 23, 24, 25, 26, 27, 43, 45, 46]
PRESET_AUS = [1, 2, 4, 5, 6, 7, 9, 10, 12, 14, 15, 16, 17, 20, 23, 24, 25, 26, 27, 43, 45, 46]  # issue 10
VISIBLE = 0.01  # smallest movement that counts, as a fraction of the distance between the eyes


class Posed:
    """Rest and deformed landmark positions of one face, for AU keys at full intensity."""

    def __init__(self, face_spec: str, library_name: str):
        from fas_control.model import Deformer, load_face

        self.face, rig = load_face(face_spec)
        self.deformer = Deformer(self.face, rig)
        self.library = load_library(REPO / "configs" / "au" / f"{library_name}.toml", self.deformer.muscle_names)
        self.resolver = Resolver(self.library, self.deformer.muscle_names, self.deformer.sides)
        self.rest = np.asarray(self.face.vertices, dtype=float)
        left, right = (self.rest[self.face.landmarks[f"eye_center_{s}"]] for s in ("left", "right"))
        self.unit = float(np.linalg.norm(left - right))
        self._cache: dict[str, np.ndarray] = {}

    def vertices(self, key: str) -> np.ndarray:
        if key not in self._cache:
            activations, jaw = self.resolver.resolve(FaceState(aus={key: 1.0}))
            self._cache[key] = np.asarray(self.deformer.deform(activations, jaw=jaw), dtype=float)
        return self._cache[key]

    def at(self, key: str | None, landmark: str) -> np.ndarray:
        vertices = self.rest if key is None else self.vertices(key)
        return vertices[self.face.landmarks[landmark]]

    def move(self, key: str, landmark: str) -> np.ndarray:
        """Displacement of a landmark, in eye-distance units."""
        return (self.at(key, landmark) - self.at(None, landmark)) / self.unit

    def lid_gap(self, key: str | None, side: str) -> float:
        """Vertical opening of the eye (upper lid edge above the lower one)."""
        return float(self.at(key, f"upper_lid_{side}")[1] - self.at(key, f"lower_lid_{side}")[1])

    def lip_gap(self, key: str | None) -> float:
        return float(self.at(key, "upper_lip_center")[1] - self.at(key, "lower_lip_center")[1])

    def mouth_width(self, key: str | None) -> float:
        return float(np.linalg.norm(self.at(key, "mouth_corner_left") - self.at(key, "mouth_corner_right")))


@pytest.fixture(scope="module", params=["default", "waters"])
def posed(request):
    spec = "default" if request.param == "default" else f"waters:{request.getfixturevalue('waters_dir')}"
    return Posed(spec, request.param)


SIDES = ("left", "right")


def test_library_has_every_shipped_au(posed):
    assert sorted(posed.library.aus) == SHIPPED


def test_au1_raises_inner_brow_more_than_outer(posed):
    for s in SIDES:
        inner, outer = posed.move("1", f"brow_inner_{s}")[1], posed.move("1", f"brow_outer_{s}")[1]
        assert inner > VISIBLE and inner > outer + VISIBLE / 2


def test_au2_raises_outer_brow_more_than_inner(posed):
    for s in SIDES:
        inner, outer = posed.move("2", f"brow_inner_{s}")[1], posed.move("2", f"brow_outer_{s}")[1]
        assert outer > VISIBLE and outer > inner + VISIBLE / 2


def test_au4_lowers_brows_and_draws_them_together(posed):
    for s in SIDES:
        assert posed.move("4", f"brow_inner_{s}")[1] < -VISIBLE
    rest_gap = posed.at(None, "brow_inner_left")[0] - posed.at(None, "brow_inner_right")[0]
    gap = posed.at("4", "brow_inner_left")[0] - posed.at("4", "brow_inner_right")[0]
    assert gap < rest_gap - VISIBLE * posed.unit


def test_au6_raises_cheek_and_narrows_the_eye_from_below(posed):
    for s in SIDES:
        assert posed.move("6", f"cheek_{s}")[1] > VISIBLE
        assert posed.move("6", f"lower_lid_{s}")[1] > VISIBLE / 2      # the lower lid pushed up
        assert posed.lid_gap("6", s) < posed.lid_gap(None, s) * 0.95


@pytest.mark.parametrize("key, closes", [("7", False), ("43", True), ("45", True)])
def test_lid_aus_narrow_the_eye(posed, key, closes):
    for s in SIDES:
        rest, gap = posed.lid_gap(None, s), posed.lid_gap(key, s)
        assert -0.02 * rest < gap < rest * (0.15 if closes else 0.9)  # the lids meet, they do not pass
        if not closes:
            assert gap > rest * 0.15  # a tightened lid is still open


def test_au5_raises_the_upper_lid_and_widens_the_eye(posed):
    for s in SIDES:
        assert posed.move("5", f"upper_lid_{s}")[1] > VISIBLE
        assert posed.lid_gap("5", s) > posed.lid_gap(None, s) * 1.1
        assert abs(posed.move("5", f"lower_lid_{s}")[1]) < VISIBLE / 2   # the lower lid stays


def test_au9_raises_skin_beside_nose_and_the_upper_lip_centre(posed):
    for s in SIDES:
        assert posed.move("9", f"nose_ala_{s}")[1] > 2 * VISIBLE
    assert posed.move("9", "upper_lip_center")[1] > VISIBLE / 2


def test_au10_raises_upper_lip(posed):
    assert posed.move("10", "upper_lip_center")[1] > VISIBLE


def test_au12_pulls_mouth_corners_up_and_outward(posed):
    left, right = posed.move("12", "mouth_corner_left"), posed.move("12", "mouth_corner_right")
    assert left[1] > VISIBLE and right[1] > VISIBLE
    assert left[0] > VISIBLE and right[0] < -VISIBLE  # +x is the subject's left
    assert left[2] < 0 and right[2] < 0                # and back, into the cheek


def test_au15_pulls_mouth_corners_down(posed):
    for s in SIDES:
        assert posed.move("15", f"mouth_corner_{s}")[1] < -2 * VISIBLE


def test_au14_draws_the_corners_back_without_opening_the_mouth(posed):
    for s in SIDES:
        corner = posed.move("14", f"mouth_corner_{s}")
        assert corner[2] < -VISIBLE / 2                      # back into the cheek
        assert abs(corner[2]) > abs(corner[1])               # back more than up or down
    assert abs(posed.lip_gap("14") - posed.lip_gap(None)) < VISIBLE * posed.unit


def test_au16_lowers_the_lower_lip_more_than_the_upper(posed):
    lower, upper = posed.move("16", "lower_lip_center")[1], posed.move("16", "upper_lip_center")[1]
    assert lower < -VISIBLE and lower < upper - VISIBLE


def test_au17_pushes_the_chin_up_and_not_the_lower_lip_down(posed):
    assert posed.move("17", "chin")[1] > VISIBLE
    assert posed.move("17", "lower_lip_center")[1] > -VISIBLE / 4


def test_au20_stretches_the_lips_sideways(posed):
    assert posed.mouth_width("20") > posed.mouth_width(None) + 2 * VISIBLE * posed.unit
    for s, outward in (("left", 1.0), ("right", -1.0)):
        corner = posed.move("20", f"mouth_corner_{s}")
        assert outward * corner[0] > VISIBLE and abs(corner[0]) > abs(corner[1])  # sideways, not up


@pytest.mark.parametrize("key", ["23", "24"])
def test_au23_24_narrow_the_mouth_and_keep_it_closed(posed, key):
    assert posed.mouth_width(key) < posed.mouth_width(None) - VISIBLE * posed.unit
    assert posed.lip_gap(key) < posed.lip_gap(None) + VISIBLE * posed.unit / 2


def test_au25_26_27_open_a_lip_gap_in_order(posed):
    rest, g25, g26, g27 = (posed.lip_gap(k) for k in (None, "25", "26", "27"))
    assert g25 > rest + VISIBLE * posed.unit
    assert g26 > g25 + VISIBLE * posed.unit
    assert g27 > g26


def test_au25_parts_with_little_jaw_26_moderate_27_near_the_top(posed):
    from fas_control.facs import JAW_MAX
    j25, j26, j27 = (posed.library.aus[n].jaw for n in (25, 26, 27))
    assert j25 <= 0.25 * JAW_MAX and 0.4 * JAW_MAX <= j26 <= 0.75 * JAW_MAX and j27 >= 0.9 * JAW_MAX


def test_au46_closes_one_eye_only(posed):
    for key, closed, open_ in [("46", posed.library.aus[46].unilateral or "left", None),
                               ("L46", "left", "right"), ("R46", "right", "left")]:
        open_ = open_ or ("right" if closed == "left" else "left")
        assert -0.02 * posed.lid_gap(None, closed) < posed.lid_gap(key, closed) < 0.15 * posed.lid_gap(None, closed)
        assert posed.lid_gap(key, open_) > 0.9 * posed.lid_gap(None, open_)  # the other eye stays open


def test_l12_moves_only_the_subjects_left_corner(posed):
    left, right = posed.move("L12", "mouth_corner_left"), posed.move("L12", "mouth_corner_right")
    assert left[1] > VISIBLE and left[0] > VISIBLE
    assert np.linalg.norm(right) < np.linalg.norm(left) * 0.1
    right_only = posed.move("R12", "mouth_corner_right")
    assert right_only[1] > VISIBLE and right_only[0] < -VISIBLE


def test_emotion_presets_use_only_aus_the_library_has(posed):
    with warnings.catch_warnings():
        warnings.simplefilter("error")   # a MissingAUWarning fails the test
        emotions = load_emotions(REPO / "configs" / "emotions.toml", posed.library)
    assert emotions.missing == {}


def test_happiness_preset_smiles(posed):
    emotions = load_emotions(REPO / "configs" / "emotions.toml", posed.library)
    resolver = Resolver(posed.library, posed.deformer.muscle_names, posed.deformer.sides, emotions)
    activations, jaw = resolver.resolve(FaceState(emotions={"happiness": 1.0}))
    happy = np.asarray(posed.deformer.deform(activations, jaw=jaw))
    for s in SIDES:
        corner = posed.face.landmarks[f"mouth_corner_{s}"]
        cheek = posed.face.landmarks[f"cheek_{s}"]
        assert (happy[corner, 1] - posed.rest[corner, 1]) / posed.unit > 3 * VISIBLE
        assert (happy[cheek, 1] - posed.rest[cheek, 1]) / posed.unit > VISIBLE


@pytest.fixture(scope="module")
def default_posed():
    return Posed("default", "default")


@pytest.mark.parametrize("number", [1, 2])
def test_default_au1_au2_use_the_frontalis_sheets(default_posed, number):
    types = {m.name: m.type for m in default_posed.deformer.rig.muscles}
    used = default_posed.library.aus[number].muscles
    assert used and all(types[m] == "sheet" for m in used)


def test_default_library_has_every_au_the_presets_need(default_posed):
    assert set(PRESET_AUS) - {5} <= set(default_posed.library.aus)


def _preset(posed, name):
    """Landmark displacements (eye-distance units) of an emotion preset at full amount."""
    emotions = load_emotions(REPO / "configs" / "emotions.toml", posed.library)
    resolver = Resolver(posed.library, posed.deformer.muscle_names, posed.deformer.sides, emotions)
    activations, jaw = resolver.resolve(FaceState(emotions={name: 1.0}))
    moved = np.asarray(posed.deformer.deform(activations, jaw=jaw))

    def move(landmark):
        i = posed.face.landmarks[landmark]
        return (moved[i] - posed.rest[i]) / posed.unit

    gap = (moved[posed.face.landmarks["upper_lip_center"], 1] - moved[posed.face.landmarks["lower_lip_center"], 1])
    return move, gap - posed.lip_gap(None)


def test_presets_show_their_emotions_signature(posed):
    """The cues a viewer reads each preset by (Ekman & Friesen), as landmark movements."""
    move, _ = _preset(posed, "sadness")
    for s in SIDES:   # inner brows up, corners down
        assert move(f"brow_inner_{s}")[1] > VISIBLE and move(f"mouth_corner_{s}")[1] < -VISIBLE
    move, opened = _preset(posed, "surprise")
    assert opened > 3 * VISIBLE * posed.unit
    for s in SIDES:   # the whole brow up, the upper lid up
        assert move(f"brow_inner_{s}")[1] > VISIBLE and move(f"brow_outer_{s}")[1] > VISIBLE
        assert move(f"upper_lid_{s}")[1] > VISIBLE / 2
    move, opened = _preset(posed, "fear")
    assert opened > VISIBLE * posed.unit
    for s, inward in (("left", -1.0), ("right", 1.0)):   # brows up and drawn together, lips stretched
        assert move(f"brow_inner_{s}")[1] > VISIBLE / 2 and inward * move(f"brow_inner_{s}")[0] > VISIBLE / 2
        assert -inward * move(f"mouth_corner_{s}")[0] > VISIBLE
    move, _ = _preset(posed, "anger")
    for s in SIDES:   # brows down, lids narrowed from below
        assert move(f"brow_inner_{s}")[1] < -VISIBLE and move(f"lower_lid_{s}")[1] > VISIBLE / 2
    move, _ = _preset(posed, "disgust")
    for s in SIDES:   # nose wrinkled, upper lip up, corners down
        assert move(f"nose_ala_{s}")[1] > VISIBLE and move(f"mouth_corner_{s}")[1] < 0
    assert move("upper_lip_center")[1] > VISIBLE / 2
    move, _ = _preset(posed, "contempt")   # one corner (the subject's right) up and back, the other not
    right, left = move("mouth_corner_right"), move("mouth_corner_left")
    assert right[1] > VISIBLE and right[1] > 3 * abs(left[1])
