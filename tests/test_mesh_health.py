"""Mesh health (fas_control/model/health.py, bench/mesh_health.py): the metrics themselves, and the
default face under every AU at E and every emotion preset: no flipped triangles and no lip or
lid crossing; the seams this branch smoothed stay under the 15-degree crease target."""
from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from fas_control.model import Deformer, Face, load_face
from fas_control.model.health import HealthCheck, interior_edges

REPO = Path(__file__).resolve().parents[1]
RESOLUTION = 5000
TARGET = 15.0          # issue 10: worst new crease on the default face


def _bench():
    spec = importlib.util.spec_from_file_location("mesh_health", REPO / "bench" / "mesh_health.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _strip(n=5):
    xs = np.linspace(0, 1, n)
    xx, yy = np.meshgrid(xs, xs)
    v = np.column_stack([xx.ravel(), yy.ravel(), np.zeros(n * n)])
    i, j = np.meshgrid(np.arange(n - 1), np.arange(n - 1), indexing="ij")
    a = (i * n + j).ravel()
    f = np.vstack([np.column_stack([a, a + 1, a + n + 1]), np.column_stack([a, a + n + 1, a + n])])
    return Face("strip", v, f, {})


def test_metrics_see_a_flip_and_a_fold():
    face = _strip()
    check = HealthCheck(face)
    assert check.check(face.vertices).flipped == 0 and check.check(face.vertices).crease == 0.0
    folded = face.vertices.copy()
    right = folded[:, 0] > 0.5
    folded[right, 2] = (folded[right, 0] - 0.5) * np.tan(np.radians(40))   # a 40-degree fold at x = 0.5
    health = check.check(folded)
    assert health.flipped == 0 and health.crease == pytest.approx(40.0, abs=1e-6)
    flipped = face.vertices.copy()
    flipped[12, :2] = [0.95, 0.95]                                            # drag a vertex over its neighbours
    assert check.check(flipped).flipped > 0
    assert len(interior_edges(face.faces)) == 3 * 16 - 2 * 4                # interior edges of a 4x4 quad grid


def test_crossing_is_counted_only_for_new_crossings():
    face, rig = load_face("default", resolution=3000)
    check = HealthCheck(face)
    assert set(check.margins) == {"mouth", "eye_left", "eye_right"}
    assert check.crossings(face.vertices) == 0
    upper, lower, _, _ = check.margins["eye_left"]
    moved = face.vertices.copy()
    mid = upper[len(upper) // 2]
    moved[mid, 1] -= 2.0                                                    # the upper lid through the lower
    assert check.crossings(moved) == 1


@pytest.fixture(scope="module")
def default_rows():
    face, rows, notes = _bench().evaluate("default", RESOLUTION, n_random=0)
    return rows


def test_every_au_and_preset_has_no_flip_and_no_crossing(default_rows):
    assert len(default_rows) >= 20
    for label, smooth, paper in default_rows:
        assert smooth.flipped == 0, f"{label}: {smooth.flipped} flipped triangles"
        assert smooth.crossings == 0, f"{label}: {smooth.crossings} margin crossings"
    assert sum(p.flipped for _, _, p in default_rows) > 0      # the paper variant does fold (the baseline)


# Regression ceilings (degrees, default face at RESOLUTION) for the cases whose creases were
# brought down (frontalis sheet tapers over the whole half width, tails of the orbital,
# angular_depressor, depressor_labii and inner_labii_nasi under the skin); the target stays TARGET: these only stop a regression.
CREASE_CEILINGS = {"AU1": 27.0, "AU2": 12.0, "AU6": 33.0, "AU9": 27.5, "AU15": 18.0, "AU16": 26.0,
                   "happiness": 33.0, "sadness": 25.0, "fear": 24.0}
CREASE_CEILINGS.update({"AU1": 23.0, "AU4": 16.0, "AU5": 15.0, "AU6": 16.0, "AU7": 11.0, "AU43": 21.5, "AU45": 21.5,
                        "AU46": 21.5, "happiness": 16.0, "sadness": 22.0, "fear": 15.0, "anger": 15.5})  # eyes branch
CREASE_CEILINGS.update({"AU9": 14.5, "AU10": 15.0, "AU12": 10.0, "AU14": 13.5, "AU15": 11.0, "contempt": 15.0})  # cheeks branch


def test_brought_down_creases_stay_down(default_rows):
    worst = {label: smooth.crease for label, smooth, _ in default_rows}
    for label, ceiling in CREASE_CEILINGS.items():
        assert worst[label] < ceiling, f"{label}: worst new crease {worst[label]:.1f} >= {ceiling} degrees"


CREASE_CEILINGS.update({"AU16": 25.5, "AU17": 9.5, "AU23": 9.0, "AU24": 15.0, "AU25": 9.5, "AU26": 18.5, "AU27": 33.5, "surprise": 18.5})  # mouth branch (read at import, before the test runs)
CREASE_CEILINGS.update({"AU16": 13.0, "disgust": 14.5, "AU20": 7.5})  # lips2 branch (AU20: cr3-mouth)
CREASE_CEILINGS.update({"AU1": 16.5, "AU4": 11.0, "sadness": 15.0, "fear": 13.0, "anger": 11.0})  # cr4-brow


# The seams issue 10 names, each driven as hard as the old AUs drove it.
SEAM_CASES = {
    "mouth inner ring (AU23)": ({"orbicularis_oris": 1.0}, 0.0),
    "mouth inner ring (AU24)": ({"orbicularis_oris": 1.6}, 0.0),
    "eye ellipse in 6+12": ({"orbicularis_oculi_left": 0.5, "orbicularis_oculi_right": 0.5, "labii_nasi_left": 0.9,
                             "labii_nasi_right": 0.9, "zygomatic_major_left": 1.0, "zygomatic_major_right": 1.0}, 0.0),
    "cheek cone edges (AU12)": ({"zygomatic_major_left": 1.0, "zygomatic_major_right": 1.0}, 0.0),
    "forehead cone edges": ({"frontalis_major_left": 1.0, "frontalis_major_right": 1.0,
                             "frontalis_outer_left": 1.5, "frontalis_outer_right": 1.5}, 0.0),
}
# The jaw band on the whole head: 8.7 degrees at 5k for jaw 1.0 (16-19 before the corner share and
# the lowered pivot, docs/model.md); it must stay under the target.
JAW_BAND_CEILING = TARGET


@pytest.mark.parametrize("case", list(SEAM_CASES))
def test_smoothed_seams_stay_under_the_crease_target(case):
    acts, jaw = SEAM_CASES[case]
    face, rig = load_face("default", resolution=RESOLUTION)
    check = HealthCheck(face)
    smooth = check.check(Deformer(face, rig).deform(acts, jaw))
    assert smooth.flipped == 0 and smooth.crossings == 0
    assert smooth.crease < TARGET, f"{case}: worst new crease {smooth.crease:.1f} degrees"


def test_jaw_band_stays_under_its_ceiling():
    face, rig = load_face("default", resolution=RESOLUTION)
    smooth = HealthCheck(face).check(Deformer(face, rig).deform({}, 1.0))
    assert smooth.flipped == 0 and smooth.crossings == 0
    assert smooth.crease < JAW_BAND_CEILING, f"jaw 1.0: worst new crease {smooth.crease:.1f} degrees"


def test_bench_runs_on_waters(waters_dir):
    face, rows, notes = _bench().evaluate(f"waters:{waters_dir}", None, n_random=2, aus=[12, 43], presets=["happiness"])
    assert [r[0] for r in rows][:3] == ["AU12", "AU43", "happiness"]
    assert all(r[1].flipped == 0 for r in rows)


def test_the_neck_end_stays_when_the_jaw_opens_wide():
    """The jaw's motion dies out above the neck's open end: at jaw 4.0 the bottom 0.3 of the neck
    stays put and the bottom 1.5 moves under 0.5, the neck's skin stretching toward the chin (the
    least-bend extension, bend.py; it moved 0.55-1.75 there before the fade, a step under the head)."""
    for resolution in (RESOLUTION, 30000):
        face, rig = load_face("default", resolution=resolution)
        moved = np.linalg.norm(Deformer(face, rig).deform({}, 4.0) - face.vertices, axis=1)
        height = face.vertices[:, 1] - face.vertices[:, 1].min()
        assert moved[height < 0.3].max() < 1e-9, f"{resolution}: the neck's end moves {moved[height < 0.3].max():.3f}"
        assert moved[height < 1.5].max() < 0.5, f"{resolution}: the neck's bottom moves {moved[height < 1.5].max():.3f}"
        assert moved.max() > 2.0                                   # the chin does move
