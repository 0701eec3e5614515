"""FACS layer without the face model: library files, expressions, intensities, emotions, resolution, editor ops."""
from __future__ import annotations

import os
import warnings
from pathlib import Path

import numpy as np
import pytest

from fas_control.errors import ConfigError, ConfigErrors, FasError
from fas_control.facs import (AUEntry, AULibrary, ExpressionError, MissingAUWarning, Resolver, delete_au,
                              dumps_library, format_expression, from_openface, intensity, load_emotions,
                              load_library, parse_expression, record_au, resolve, save_library, set_au)
from fas_control.facs import library as library_module
from fas_control.state import FaceState

REPO = Path(__file__).resolve().parent.parent
MUSCLES = ["zyg_left", "zyg_right", "brow_left", "brow_right", "oris"]
SIDES = {"zyg_left": "left", "zyg_right": "right", "brow_left": "left", "brow_right": "right", "oris": "centre"}

LIBRARY_TEXT = """\
rig = "toy"

[au.1]
name = "Inner Brow Raiser"
muscles = { brow_left = 1.0, brow_right = 1.0 }

[au.12]
name = "Lip Corner Puller"
muscles = { zyg_left = 1.5, zyg_right = 1.5 }
jaw = 0.0

[au.23]
name = "Lip Tightener"
muscles = { oris = 1.2 }

[au.26]
name = "Jaw Drop"
jaw = 3.0
"""


@pytest.fixture
def lib_path(tmp_path) -> Path:
    path = tmp_path / "toy.toml"
    path.write_text(LIBRARY_TEXT)
    return path


@pytest.fixture
def library(lib_path) -> AULibrary:
    return load_library(lib_path, MUSCLES)


# --- library files -------------------------------------------------------------------------------

def test_load_library_reads_entries(library, lib_path):
    assert library.rig == "toy" and library.path == lib_path
    assert sorted(library.aus) == [1, 12, 23, 26]
    assert library.aus[12] == AUEntry(12, "Lip Corner Puller", {"zyg_left": 1.5, "zyg_right": 1.5}, 0.0)
    assert library.aus[26].jaw == 3.0 and library.aus[26].muscles == {}


@pytest.mark.parametrize("old, new, line, field", [
    ("[au.12]", "[au.65]", 7, "au.65"),
    ("[au.12]", "[au.0]", 7, "au.0"),
    ("zyg_left = 1.5", "zyg_left = 2.5", 9, "au.12.muscles.zyg_left"),
    ("zyg_left = 1.5", "zyg_left = -0.1", 9, "au.12.muscles.zyg_left"),
    ("zyg_left = 1.5", "zygo_left = 1.0", 9, "au.12.muscles.zygo_left"),
    ("jaw = 3.0", "jaw = 4.5", 18, "au.26.jaw"),
    ('name = "Jaw Drop"', 'name = ""', 17, "au.26.name"),
    ('name = "Jaw Drop"', 'nam = "Jaw Drop"', 17, "au.26.nam"),
])
def test_load_library_rejects_with_file_line_field(lib_path, old, new, line, field):
    lib_path.write_text(LIBRARY_TEXT.replace(old, new))
    with pytest.raises(ConfigError) as info:
        load_library(lib_path, MUSCLES)
    assert info.value.line == line and info.value.field == field
    assert str(info.value).startswith(f"{lib_path}:{line}: {field}: ")


def test_load_library_reports_every_problem_at_once(lib_path):
    lib_path.write_text(LIBRARY_TEXT.replace("zyg_left = 1.5", "zyg_left = 2.5").replace("jaw = 3.0", "jaw = 4.5"))
    with pytest.raises(ConfigErrors) as info:
        load_library(lib_path, MUSCLES)
    assert [(e.line, e.field) for e in info.value.errors] == [(9, "au.12.muscles.zyg_left"), (18, "au.26.jaw")]


def test_load_library_reports_toml_syntax_line(lib_path):
    lib_path.write_text(LIBRARY_TEXT.replace("jaw = 3.0", "jaw = = 3"))
    with pytest.raises(ConfigError) as info:
        load_library(lib_path)
    assert info.value.line == 18


def test_load_library_without_muscle_names_accepts_any_muscle(lib_path):
    lib_path.write_text(LIBRARY_TEXT.replace("zyg_left = 1.5", "other = 1.0"))
    assert load_library(lib_path).aus[12].muscles == {"other": 1.0, "zyg_right": 1.5}


def test_dumps_library_round_trips(library, tmp_path):
    path = tmp_path / "copy.toml"
    path.write_text(dumps_library(library))
    again = load_library(path, MUSCLES)
    assert again.aus == library.aus and again.rig == library.rig


def test_shipped_emotions_file_parses():
    emotions = load_emotions(REPO / "configs" / "emotions.toml")
    assert emotions["happiness"] == {"6": 1.0, "12": 1.0, "25": 1.0}
    assert emotions["surprise"] == {"1": 1.0, "2": 1.0, "5": 0.4, "26": 1.0}
    assert emotions["contempt"] == {"R12": 0.6, "R14": 0.8}
    assert set(emotions) == {"happiness", "sadness", "surprise", "fear", "anger", "disgust", "contempt"}


# --- expressions and intensities -----------------------------------------------------------------

@pytest.mark.parametrize("text, expected", [
    ("6+12", {"6": 1.0, "12": 1.0}),
    ("1+2+5B+26", {"1": 1.0, "2": 1.0, "5": 0.4, "26": 1.0}),
    ("R12A+R14A", {"R12": 0.2, "R14": 0.2}),
    (" L12C + 26E ", {"L12": 0.6, "26": 1.0}),
    ("L12+R12D", {"L12": 1.0, "R12": 0.8}),
    ("{12: 0.8, 26: 0.3}", {"12": 0.8, "26": 0.3}),
    ("{L12: 'B', 26: 0.3}", {"L12": 0.4, "26": 0.3}),
    ('{"12": 0.5}', {"12": 0.5}),
    ("64", {"64": 1.0}),
])
def test_parse_expression_forms(text, expected):
    assert parse_expression(text) == expected


def test_parse_expression_mapping_and_openface_scale():
    assert parse_expression({12: 0.8, "R14": "A", "26": 0}) == {"12": 0.8, "R14": 0.2, "26": 0.0}
    assert parse_expression({12: 2.5, 26: 5}, scale="openface") == {"12": 0.5, "26": 1.0}
    assert parse_expression("{12: 2.5, L6: 'B'}", scale="openface") == {"12": 0.5, "L6": 0.4}
    assert parse_expression("6+12B", scale="openface") == {"6": 1.0, "12": 0.4}


@pytest.mark.parametrize("bad", ["6++12", "12Z", "99", "", "+6", "6+", "0", "65", "L", "X12", "12AB", "12a",
                                 "6+6", "{12: 1.5}", "{99: 0.5}", "{12: 0.5", "6 12", "1.5"])
def test_parse_expression_rejects_malformed(bad):
    with pytest.raises(ExpressionError):
        parse_expression(bad)


def test_parse_expression_message_says_where():
    with pytest.raises(ExpressionError, match="character 2"):
        parse_expression("6++12")
    with pytest.raises(ExpressionError, match="'Z'"):
        parse_expression("12Z")


def test_intensity_scales():
    assert [intensity(c) for c in "ABCDE"] == [0.2, 0.4, 0.6, 0.8, 1.0]
    assert intensity("0.25") == 0.25 and intensity(1) == 1.0
    assert from_openface(0) == 0.0 and from_openface(4) == pytest.approx(0.8)
    assert intensity(3, scale="openface") == pytest.approx(0.6)
    for bad, scale in [(1.2, "unit"), (-0.1, "unit"), ("F", "unit"), (5.5, "openface"), (float("nan"), "unit"),
                       (True, "unit"), (0.5, "percent")]:
        with pytest.raises(ExpressionError):
            intensity(bad, scale)


def test_format_expression_round_trips():
    for text in ["6+12", "1+2+5B+26", "R12A+R14A"]:
        assert parse_expression(format_expression(parse_expression(text))) == parse_expression(text)
    odd = {"12": 0.35, "L6": 1.0}
    assert parse_expression(format_expression(odd)) == odd


# --- emotions ------------------------------------------------------------------------------------

def test_load_emotions_warns_about_and_drops_missing_aus(library):
    with pytest.warns(MissingAUWarning) as caught:
        emotions = load_emotions(REPO / "configs" / "emotions.toml", library)
    messages = [str(w.message) for w in caught]
    assert any("'happiness'" in m and "AU 6" in m for m in messages)
    assert emotions["happiness"] == {"12": 1.0}   # 6 and 25 are not in the test library
    assert emotions.missing["surprise"] == ["2", "5"]
    assert emotions["surprise"] == {"1": 1.0, "26": 1.0}
    assert emotions.missing["contempt"] == ["R14"] and emotions["contempt"] == {"R12": 0.6}


def test_load_emotions_rejects_bad_expression_with_line(tmp_path):
    path = tmp_path / "e.toml"
    path.write_text('[emotion]\nhappy = "6+12"\nodd = "6++12"\n')
    with pytest.raises(ConfigError) as info:
        load_emotions(path)
    assert info.value.line == 3 and info.value.field == "emotion.odd"


def test_load_emotions_reports_every_bad_preset(tmp_path):
    path = tmp_path / "e.toml"
    path.write_text('[emotion]\nodd = "6++12"\nhappy = "6+12"\nworse = "12Z"\n')
    with pytest.raises(ConfigErrors) as info:
        load_emotions(path)
    assert [(e.line, e.field) for e in info.value.errors] == [(2, "emotion.odd"), (4, "emotion.worse")]


# --- resolution ----------------------------------------------------------------------------------

def test_resolve_adds_contributions_and_limits(library):
    resolver = Resolver(library, MUSCLES, SIDES, {"smile": {"12": 0.5}})
    acts, jaw = resolver.resolve(FaceState(aus={"12": 0.4, "26": 0.5}, emotions={"smile": 1.0},
                                           muscles={"zyg_left": 0.1}, jaw=0.25))
    assert acts["zyg_left"] == pytest.approx(0.9 * 1.5 + 0.1)
    assert acts["zyg_right"] == pytest.approx(0.9 * 1.5)
    assert acts["brow_left"] == 0.0 and set(acts) == set(MUSCLES)
    assert jaw == pytest.approx(0.5 * 3.0 + 0.25)
    acts, jaw = resolver.resolve(FaceState(aus={"12": 1.0}, emotions={"smile": 1.0}, muscles={"zyg_left": 2.0},
                                           jaw=4.0))
    assert acts["zyg_left"] == 2.0 and acts["zyg_right"] == 2.0 and jaw == 4.0


def test_resolve_side_rule_uses_only_that_sides_muscles(library):
    resolver = Resolver(library, MUSCLES, SIDES)
    left, _ = resolver.resolve(FaceState(aus={"L12": 1.0}))
    right, _ = resolver.resolve(FaceState(aus={"R12": 1.0}))
    both, _ = resolver.resolve(FaceState(aus={"12": 1.0}))
    assert left["zyg_left"] == 1.5 and left["zyg_right"] == 0.0
    assert right["zyg_right"] == 1.5 and right["zyg_left"] == 0.0
    assert {m: left[m] + right[m] for m in MUSCLES} == both
    centre, jaw = resolver.resolve(FaceState(aus={"L23": 1.0, "R26": 1.0}))
    assert centre["oris"] == 0.0 and jaw == 0.0


def test_resolve_side_comes_from_sides_not_names(library):
    swapped = {m: {"left": "right", "right": "left"}.get(s, s) for m, s in SIDES.items()}
    acts, _ = Resolver(library, MUSCLES, swapped).resolve(FaceState(aus={"L12": 1.0}))
    assert acts["zyg_right"] == 1.5 and acts["zyg_left"] == 0.0


def test_resolve_never_leaves_ranges(library):
    rng = np.random.default_rng(0)
    resolver = Resolver(library, MUSCLES, SIDES, {"e": {"12": 1.0, "26": 1.0}})
    keys = ["1", "12", "L12", "R12", "23", "26"]
    for _ in range(200):
        state = FaceState(aus={k: float(v) for k, v in zip(keys, rng.uniform(-1, 2, len(keys)))},
                          emotions={"e": float(rng.uniform(-1, 2))},
                          muscles={m: float(v) for m, v in zip(MUSCLES, rng.uniform(-3, 3, len(MUSCLES)))},
                          jaw=float(rng.uniform(-5, 9)))
        acts, jaw = resolver.resolve(state)
        values = np.array(list(acts.values()))
        assert values.min() >= 0.0 and values.max() <= 2.0 and 0.0 <= jaw <= 4.0


def test_resolve_ignores_unknown_keys_with_one_warning(library):
    resolver = Resolver(library, MUSCLES, SIDES)
    with pytest.warns(UserWarning, match="'14'"):
        acts, _ = resolver.resolve(FaceState(aus={"14": 1.0, "12": 0.5}))
    assert acts["zyg_left"] == pytest.approx(0.75)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        resolver.resolve(FaceState(aus={"14": 1.0}))


def test_resolve_is_pure(library):
    resolver = Resolver(library, MUSCLES, SIDES)
    state = FaceState(aus={"12": 0.5}, muscles={"oris": 0.3})
    before = state.copy()
    assert resolver.resolve(state) == resolver.resolve(state)
    assert state == before and library.aus[12].muscles == {"zyg_left": 1.5, "zyg_right": 1.5}


def test_resolve_convenience_matches_resolver(library):
    state = FaceState(aus={"12": 0.5, "1": 0.2}, jaw=1.0)
    assert resolve(state, library, sides=SIDES, muscle_names=MUSCLES) == Resolver(library, MUSCLES, SIDES).resolve(state)
    acts, jaw = resolve(state, library)
    assert acts["zyg_left"] == 0.75 and jaw == 1.0
    with pytest.raises(FasError, match="L12"):
        resolve(FaceState(aus={"L12": 1.0}), library)


def test_resolver_rejects_library_muscle_missing_from_rig(library):
    with pytest.raises(FasError, match="oris"):
        Resolver(library, MUSCLES[:-1], SIDES)


# --- editor operations ---------------------------------------------------------------------------

def test_record_au_stores_state_and_keeps_backup(lib_path):
    before = lib_path.read_text()
    entry = record_au(lib_path, 12, {"zyg_left": 0.7, "zyg_right": 0.7, "oris": 0.0}, 0.5, muscle_names=MUSCLES)
    assert entry == AUEntry(12, "Lip Corner Puller", {"zyg_left": 0.7, "zyg_right": 0.7}, 0.5)
    assert load_library(lib_path, MUSCLES).aus[12] == entry
    assert Path(str(lib_path) + ".bak").read_text() == before
    new = record_au(lib_path, 46, {"brow_left": 1.0}, muscle_names=MUSCLES)
    assert new.name == "Wink" and load_library(lib_path).aus[46] == new


def test_record_au_creates_new_library(tmp_path):
    path = tmp_path / "new.toml"
    with pytest.raises(FasError, match="not found"):
        record_au(path, 1, {"brow_left": 1.0}, muscle_names=MUSCLES)
    record_au(path, 1, {"brow_left": 1.0}, muscle_names=MUSCLES, rig="toy")
    assert load_library(path).rig == "toy" and not Path(str(path) + ".bak").exists()


def test_set_au_modifies_only_given_fields(lib_path):
    entry = set_au(lib_path, 12, {"zyg_left": 1.0, "zyg_right": 0}, name="Smile", muscle_names=MUSCLES)
    assert entry == AUEntry(12, "Smile", {"zyg_left": 1.0}, 0.0)
    entry = set_au(lib_path, 26, jaw=2.0, muscle_names=MUSCLES)
    assert entry.jaw == 2.0 and entry.name == "Jaw Drop"
    assert load_library(lib_path).aus[12].name == "Smile"


def test_delete_au(lib_path):
    removed = delete_au(lib_path, 23)
    assert removed.number == 23 and 23 not in load_library(lib_path).aus
    with pytest.raises(FasError, match="AU 23 is not in the library"):
        delete_au(lib_path, 23)


@pytest.mark.parametrize("call", [
    lambda p: record_au(p, 65, {"zyg_left": 1.0}, muscle_names=MUSCLES),
    lambda p: record_au(p, 0, {"zyg_left": 1.0}, muscle_names=MUSCLES),
    lambda p: record_au(p, "x", {"zyg_left": 1.0}, muscle_names=MUSCLES),
    lambda p: record_au(p, 12, {"zyg_left": 2.1}, muscle_names=MUSCLES),
    lambda p: record_au(p, 12, {"zyg_left": -0.5}, muscle_names=MUSCLES),
    lambda p: record_au(p, 12, {"zyg_left": float("nan")}, muscle_names=MUSCLES),
    lambda p: record_au(p, 12, {"zyg_left": 1.0}, jaw=4.5, muscle_names=MUSCLES),
    lambda p: record_au(p, 12, {"nose": 1.0}, muscle_names=MUSCLES),
    lambda p: set_au(p, 12, {"nose": 1.0}, muscle_names=MUSCLES),
    lambda p: set_au(p, 12, jaw=-1, muscle_names=MUSCLES),
    lambda p: set_au(p, 12, name=" ", muscle_names=MUSCLES),
    lambda p: delete_au(p, 99),
])
def test_editor_rejects_bad_input_and_writes_nothing(lib_path, call):
    before = lib_path.read_bytes()
    with pytest.raises(FasError):
        call(lib_path)
    assert lib_path.read_bytes() == before
    assert sorted(p.name for p in lib_path.parent.iterdir()) == [lib_path.name]


def test_interrupted_save_leaves_old_library_readable(lib_path, monkeypatch):
    before = lib_path.read_bytes()

    def half_then_crash(fh, text):
        fh.write(text.encode()[: len(text) // 2])
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(library_module, "_write_file", half_then_crash)
    with pytest.raises(OSError, match="No space"):
        record_au(lib_path, 12, {"zyg_left": 0.1}, muscle_names=MUSCLES)
    assert lib_path.read_bytes() == before
    assert load_library(lib_path, MUSCLES).aus[12].muscles == {"zyg_left": 1.5, "zyg_right": 1.5}
    assert sorted(p.name for p in lib_path.parent.iterdir()) == [lib_path.name]


def test_crash_before_rename_keeps_old_file(lib_path, monkeypatch):
    before = lib_path.read_bytes()
    real_replace = os.replace

    def replace(src, dst):
        if Path(dst) == lib_path:
            raise KeyboardInterrupt  # killed between writing the temp file and the rename
        return real_replace(src, dst)

    monkeypatch.setattr(library_module.os, "replace", replace)
    with pytest.raises(KeyboardInterrupt):
        delete_au(lib_path, 1)
    assert lib_path.read_bytes() == before
    assert load_library(lib_path).aus.keys() == {1, 12, 23, 26}


def test_save_library_refuses_invalid_library(tmp_path):
    bad = AULibrary("toy", {3: AUEntry(3, "x", {"zyg_left": 3.0}, 0.0)})
    with pytest.raises(FasError, match="nothing written"):
        save_library(bad, tmp_path / "bad.toml")
    assert not any(tmp_path.iterdir())


def test_unilateral_au_means_its_default_side(tmp_path):
    path = tmp_path / "wink.toml"
    path.write_text('rig = "toy"\n[au.46]\nname = "Wink"\nmuscles = { brow_left = 1.0, brow_right = 1.0 }\n'
                    'unilateral = "left"\n')
    library = load_library(path, MUSCLES)
    assert library.aus[46].unilateral == "left"
    resolver = Resolver(library, MUSCLES, SIDES)
    plain, _ = resolver.resolve(FaceState(aus={"46": 1.0}))
    right, _ = resolver.resolve(FaceState(aus={"R46": 1.0}))
    assert (plain["brow_left"], plain["brow_right"]) == (1.0, 0.0)
    assert (right["brow_left"], right["brow_right"]) == (0.0, 1.0)
    with pytest.raises(FasError, match="46"):
        resolve(FaceState(aus={"46": 1.0}), library)
    assert load_library(path).aus == parse_library_text(dumps_library(library), tmp_path).aus
    set_au(path, 46, unilateral="both", muscle_names=MUSCLES)
    assert load_library(path).aus[46].unilateral is None
    path.write_text(path.read_text() + 'unilateral = "middle"\n')
    with pytest.raises(ConfigError, match="unilateral"):
        load_library(path)


def parse_library_text(text, folder):
    path = folder / "again.toml"
    path.write_text(text)
    return load_library(path)


def test_save_keeps_comments_and_untouched_aus(lib_path):
    lib_path.write_text("# my notes\n" + LIBRARY_TEXT.replace("[au.23]", "# tight lips\n[au.23]"))
    set_au(lib_path, 12, {"zyg_left": 0.9}, muscle_names=MUSCLES)
    delete_au(lib_path, 1)
    text = lib_path.read_text()
    assert text.startswith("# my notes\n") and "# tight lips\n[au.23]" in text
    assert "[au.1]" not in text and 'name = "Jaw Drop"\njaw = 3.0' in text
    library = load_library(lib_path, MUSCLES)
    assert library.aus[12].muscles == {"zyg_left": 0.9, "zyg_right": 1.5} and sorted(library.aus) == [12, 23, 26]


def test_record_au_accepts_numpy_values_from_the_live_loop(lib_path):
    entry = record_au(lib_path, 12, {"zyg_left": np.float32(0.5), "zyg_right": np.float64(0.25)}, np.float32(1.0),
                      muscle_names=MUSCLES)
    assert entry.muscles == {"zyg_left": 0.5, "zyg_right": 0.25} and entry.jaw == 1.0
    assert type(load_library(lib_path).aus[12].jaw) is float


@pytest.mark.parametrize("face", ["default", "waters"])
def test_pipeline_on_shipped_files_warns_about_no_missing_au(request, face):
    """live, replay and demo build their pipeline this way: no missing-AU warning for shipped files."""
    import warnings

    from fas_control.pipeline import Pipeline

    spec = face if face == "default" else f"waters:{request.getfixturevalue('waters_dir')}"
    mappings = sorted((REPO / "configs" / "mappings").glob("*.toml"))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for mapping in mappings:
            if face == "waters" and mapping.stem == "expression-editor":
                continue   # binds the default rig's muscle names
            pipeline = Pipeline.build(spec, mapping_path=mapping)
            assert pipeline.resolver is not None
