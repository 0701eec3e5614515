"""Overlap blend of linear muscles (rig field `blend`, smooth variant; docs/model.md, Combination modes)."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from fas_control.errors import ConfigError
from fas_control.model import Deformer, load_face, parse_rig
from fas_control.model.deformer import overlap_factor
from fas_control.model.health import HealthCheck

RESOLUTION = 5000
NOSE = ("inner_labii_nasi_left", "inner_labii_nasi_right", "labii_nasi_left", "labii_nasi_right")
SMILE = ("zygomatic_major_left", "zygomatic_major_right")


def test_overlap_factor_is_one_for_one_group_and_the_p_norm_share_for_several():
    sizes = np.array([[0.0, 0.3, 0.2, 0.0], [0.0, 0.0, 0.2, 0.4]])
    f = overlap_factor(sizes, p=3.0)
    assert f[0] == 1.0 and f[1] == 1.0 and f[3] == 1.0          # nothing or one group: unchanged
    assert f[2] == pytest.approx(2 ** (1 / 3) / 2)             # two equal pulls
    assert overlap_factor(np.array([[0.5], [1e-9]]), p=3.0)[0] == pytest.approx(1.0, abs=1e-8)  # continuous


@pytest.fixture(scope="module")
def deformers():
    face, rig = load_face("default", resolution=RESOLUTION)
    assert {m.name for m in rig.muscles if m.blend} == set(NOSE + SMILE)
    plain = dataclasses.replace(rig, muscles=[dataclasses.replace(m, blend="") for m in rig.muscles])
    return face, rig, Deformer(face, rig), Deformer(face, plain), Deformer(face, rig, variant="paper")


def _acts(d, names, value=1.0):
    return {n: value for n in names if n in d.muscle_names}


def test_one_group_alone_is_exactly_the_plain_sum(deformers):
    _, _, blended, plain, _ = deformers
    for names in (NOSE, SMILE):
        a = _acts(blended, names, 1.5)
        for jaw in (0.0, 2.2):
            assert np.array_equal(blended.deform(a, jaw), plain.deform(a, jaw))


def test_two_groups_pull_less_than_the_sum_only_where_both_reach(deformers):
    face, _, blended, plain, paper = deformers
    a = {**_acts(blended, NOSE, 1.5), **_acts(blended, SMILE, 1.9)}
    rest = face.vertices
    b, s = blended.deform(a, 0.0), plain.deform(a, 0.0)
    moved_b, moved_s = np.linalg.norm(b - rest, axis=1), np.linalg.norm(s - rest, axis=1)
    differs = np.flatnonzero(np.linalg.norm(b - s, axis=1) > 1e-12)
    assert len(differs) > 0
    assert (moved_b[differs] <= moved_s[differs] + 1e-12).all()
    # where only one group reaches, the vertex moves as before
    nose = np.linalg.norm(plain.deform(_acts(blended, NOSE, 1.5)) - rest, axis=1) > 0
    smile = np.linalg.norm(plain.deform(_acts(blended, SMILE, 1.9)) - rest, axis=1) > 0
    alone = (nose ^ smile)
    assert alone.sum() > 100 and np.array_equal(b[alone], s[alone])
    assert set(differs) <= set(np.flatnonzero(nose & smile))
    # the paper variant has no blend
    paper_plain = Deformer(face, dataclasses.replace(blended.rig, muscles=[dataclasses.replace(m, blend="")
                                                                             for m in blended.rig.muscles]), variant="paper")
    assert np.array_equal(paper.deform(a, 2.2), paper_plain.deform(a, 2.2))


def test_the_blend_lowers_the_crease_where_nose_wrinkle_and_smile_overlap(deformers):
    face, rig, blended, plain, _ = deformers
    check = HealthCheck(face, up=rig.jaw.up, forward=rig.jaw.forward)
    a = {**_acts(blended, NOSE, 2.0), **_acts(blended, SMILE, 1.9)}
    with_blend, without = check.check(blended.deform(a, 2.2)), check.check(plain.deform(a, 2.2))
    assert with_blend.flipped == 0
    assert with_blend.crease < without.crease - 2.0


@pytest.mark.parametrize("line, words", [
    ("blend = 3", ["blend", "string"]),
])
def test_blend_must_be_a_string(line, words):
    text = ('[[muscle]]\nname = "z"\ntype = "linear"\nhead = [0.0, 0.0, 0.0]\ntail = [1.0, 0.0, 0.0]\n'
            f'fall_start = 0.5\nfall_end = 2.0\nzone = 30.0\n{line}\n')
    with pytest.raises(ConfigError) as info:
        parse_rig(text, "b.toml")
    for w in words:
        assert w in str(info.value)


def test_blend_is_a_linear_muscle_field_only():
    text = ('[[muscle]]\nname = "s"\ntype = "sphincter_mouth"\ncentre = [0.0, 0.0, 0.0]\nmajor_axis = [1.0, 0.0, 0.0]\n'
            'semi_major = 2.0\nsemi_minor = 1.0\nbulge = 1.0\nblend = "nose"\n')
    with pytest.raises(ConfigError) as info:
        parse_rig(text, "b.toml")
    assert "unknown field" in str(info.value)
