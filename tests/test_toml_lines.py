"""The one line-aware TOML helper (configfile.KeyLines): inline tables, arrays of tables and dotted keys
get their own lines, every config loader reports file:line: field: message through it, and no other
module looks for lines in TOML text itself."""
from __future__ import annotations

import ast
import textwrap
from pathlib import Path

import pytest

from fas_control.configfile import key_lines
from fas_control.errors import ConfigError, ConfigErrors

REPO = Path(__file__).resolve().parent.parent


def test_inline_tables_arrays_of_tables_and_dotted_keys_have_their_lines():
    text = textwrap.dedent('''\
        top = 1  # a comment with key = 2
        [a]
        inline = { x = 1, y = { z = "}" } }
        dotted.part."q r" = 2
        points = [
          { x = 1 },   # ] and } in a comment
          { x = 2, y = [3, 4] },
        ]
        s = """ [fake]
        fake = 1 """
        [[list]]
        k = 1
        [list.sub]
        k = 2
        [[list]]
        k = 3
        [[list.inner]]
        k = 4
        [[list.inner]]
        k = 5
        [b."c.d"]
        when = 1979-05-27 07:32:00
        'lit' = 6
        ''')
    lines = key_lines(text)
    assert lines[("top",)] == 1
    assert lines[("a", "inline")] == 3 and lines[("a", "inline", "y", "z")] == 3
    assert lines[("a", "dotted")] == 4 and lines[("a", "dotted", "part", "q r")] == 4
    assert lines[("a", "points")] == 5 and lines[("a", "points", 0, "x")] == 6
    assert lines[("a", "points", 1)] == 7 and lines[("a", "points", 1, "y", 1)] == 7
    assert lines[("a", "s")] == 9 and ("fake",) not in lines and ("a", "fake") not in lines
    assert lines[("list", 0)] == 11 and lines[("list", 0, "k")] == 12
    assert lines[("list", 0, "sub", "k")] == 14
    assert lines[("list", 1, "k")] == 16
    assert lines[("list", 1, "inner", 0, "k")] == 18 and lines[("list", 1, "inner", 1, "k")] == 20
    assert lines[("b", "c.d", "when")] == 22 and lines[("b", "c.d", "lit")] == 23
    assert lines.line("list", 1, "inner", 1, "missing") == 19 and lines.line("nothing") is None


LIBRARY = '''\
rig = "r"
[au]
1 = { name = "inner brow", muscles = { frontalis = 2.5 } }
[au.2]
name = "outer brow"
muscles.frontalis = 0.5
muscles.corrugator = 7.0
[au.4]
name = "lowerer"
jaw = 9.0
'''


def test_au_library_errors_name_the_line_of_inline_and_dotted_keys(tmp_path):
    from fas_control.facs.library import parse_library

    with pytest.raises(ConfigErrors) as info:
        parse_library(LIBRARY, tmp_path / "lib.toml")
    messages = str(info.value)
    assert "lib.toml:3: au.1.muscles.frontalis: must be a number" in messages  # in an inline table
    assert "lib.toml:7: au.2.muscles.corrugator: must be a number" in messages  # a dotted key
    assert "lib.toml:10: au.4.jaw: must be a number" in messages
    with pytest.raises(ConfigError, match=r"lib\.toml:3: au\.1: must be a table"):
        parse_library('rig = "r"\n[au]\n1 = 5\n', tmp_path / "lib.toml")


def test_emotion_errors_name_the_line_of_a_dotted_or_inline_preset(tmp_path):
    from fas_control.facs.emotions import load_emotions

    path = tmp_path / "emotions.toml"
    path.write_text('[emotion]\njoy = "6+12"\nsad.aus = "1+4+15"\nodd = { aus = "6+zz" }\n')
    with pytest.raises(ConfigError, match=r"emotions\.toml:4: emotion\.odd: "):
        load_emotions(path)
    path.write_text('emotion.joy = "6+12"\nemotion.bad = "x"\n')
    with pytest.raises(ConfigError, match=r"emotions\.toml:2: emotion\.bad: "):
        load_emotions(path)


RIG = '''\
name = "r"
landmarks = { nose_tip = [0, 0, 0], chin = [0, -1, "x"] }

muscle = [
  { name = "a", type = "linear", head = [0, 0, 0], tail = [1, 0, 0], fall_start = 0.5, fall_end = 4.0, zone = 99 },
  { name = "b", type = "linear", head = [0, 0, 0], tail = [1, 0, 0], fall_start = 0.5, fall_end = 0.1, zone = 40 },
]

[jaw]
pivot = [0, 0, 0]
region.margin = -1
'''

RIG_TABLES = '''\
name = "r"

[[muscle]]
name = "a"
type = "linear"
head = [0, 0, 0]
tail = [1, 0, 0]
fall_start = 0.5
fall_end = 4.0
zone = 40.0

[[muscle]]
name = "b"
type = "sheet"
attachment = [[0, 0, 0], [1, 0, 0]]
insertion = [[0, 1, 0], [1, 1, 0]]
length = 2.0
width = -1.0

[jaw]
pivot = [0, 0, 0]

[jaw.weight]
falloff = 0
'''


def test_rig_errors_name_the_line_of_inline_arrays_and_sub_tables():
    from fas_control.model import parse_rig

    with pytest.raises(ConfigErrors) as info:
        parse_rig(RIG, "rig.toml")
    messages = str(info.value).splitlines()
    assert any(m.startswith("rig.toml:2: landmarks: chin:") for m in messages), messages
    assert any(m.startswith("rig.toml:5: muscle 'a': zone:") for m in messages), messages
    assert any(m.startswith("rig.toml:6: muscle 'b': fall_end:") for m in messages), messages
    assert any(m.startswith("rig.toml:11: jaw: region.margin:") for m in messages), messages
    with pytest.raises(ConfigErrors) as info:
        parse_rig(RIG_TABLES, "rig.toml")
    messages = str(info.value).splitlines()
    assert any(m.startswith("rig.toml:18: muscle 'b': width:") for m in messages), messages
    assert any(m.startswith("rig.toml:23: jaw: weight.falloff:") for m in messages), messages


# ------------------------------------------------------------ no other line finders

OWNER = REPO / "fas_control" / "configfile.py"
TOML_READERS = {"tomllib", "tomlkit", "configfile"}


def _line_finding(source: str) -> list[str]:
    """What, in a module that reads TOML, looks for lines in TOML text: a regex for a `[header]` or a
    `key =` line, text split into lines and kept for searching, or newlines counted."""
    tree = ast.parse(source)
    reads_toml = any(
        (isinstance(node, ast.Import) and any(a.name.split(".")[-1] in TOML_READERS for a in node.names))
        or (isinstance(node, ast.ImportFrom) and (node.module or "").split(".")[-1] in TOML_READERS)
        for node in ast.walk(tree))
    found = []
    for node in ast.walk(tree) if reads_toml else ():
        if isinstance(node, ast.Constant) and isinstance(node.value, str):
            if any(p in node.value for p in (r"\s*\[", r"^\[", r"\[\[", r"\s*=")):
                found.append(f"line {node.lineno}: regex {node.value!r}")
        if isinstance(node, ast.Assign) and isinstance(node.value, ast.Call) and _is_call_to(node.value, "splitlines"):
            found.append(f"line {node.lineno}: text.splitlines() kept")
        if (isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "enumerate"
                and node.args and isinstance(node.args[0], ast.Call) and _is_call_to(node.args[0], "splitlines")):
            found.append(f"line {node.lineno}: enumerate(text.splitlines())")
        if (isinstance(node, ast.Call) and _is_call_to(node, "count") and node.args
                and isinstance(node.args[0], ast.Constant) and node.args[0].value in ("\n", b"\n")):
            found.append(f"line {node.lineno}: counts newlines")
    return found


def _is_call_to(call: ast.Call, method: str) -> bool:
    return isinstance(call.func, ast.Attribute) and call.func.attr == method


def test_the_detector_finds_a_line_finder():
    finder = textwrap.dedent('''\
        import re
        from ..configfile import parse_toml

        def finder(text, key):
            lines = text.splitlines()
            for i, line in enumerate(text.splitlines(), 1):
                if re.match(rf"^\\s*[\\"']?{re.escape(key)}[\\"']?\\s*=", line):
                    return i
            header = re.compile(r"^\\s*\\[\\s*([^\\[\\]]+?)\\s*\\]")
        ''')
    found = _line_finding(finder)
    assert len(found) == 4, found
    assert _line_finding("import re\nx = 'a'.splitlines()\n") == []  # not a TOML reader: not counted


def test_only_the_helper_finds_lines_in_toml_text():
    offenders = {}
    for root in ("fas_control", "devices", "sim"):
        for path in sorted((REPO / root).rglob("*.py")):
            if path == OWNER:
                continue
            found = _line_finding(path.read_text(encoding="utf-8"))
            if found:
                offenders[str(path.relative_to(REPO))] = found
    assert offenders == {}, f"use fas_control.configfile.key_lines instead: {offenders}"


def _paths(value, prefix=()):
    """Every table, key and array element path of a parsed TOML document."""
    items = value.items() if isinstance(value, dict) else enumerate(value) if isinstance(value, list) else ()
    for key, item in items:
        yield prefix + (key,)
        yield from _paths(item, prefix + (key,))


def _shipped_configs():
    return sorted([*(REPO / "configs").rglob("*.toml"), *(REPO / "devices" / "profiles").rglob("*.toml")])


@pytest.mark.parametrize("path", _shipped_configs(), ids=lambda p: str(p.relative_to(REPO)))
def test_every_path_of_a_shipped_config_has_its_line(path):
    import tomllib

    text = path.read_text(encoding="utf-8")
    lines, source = key_lines(text), text.splitlines()
    for where in _paths(tomllib.loads(text)):
        assert where in lines, where
        name = next((str(part) for part in reversed(where) if isinstance(part, str)), None)
        if isinstance(where[-1], str):  # the key's own name is written on its line (or its header's)
            assert name.split(".")[0] in source[lines[where] - 1], (where, lines[where])


@pytest.mark.parametrize("seed", range(40))
def test_every_path_of_a_written_document_has_its_line(seed):
    """Documents as tomlkit writes them (tables, arrays of tables, inline arrays, quoted keys)."""
    import random
    import tomllib

    import tomlkit

    rng = random.Random(seed)

    def table(depth):
        out = {}
        for _ in range(rng.randint(1, 4)):
            key = rng.choice(["a", "b-c", "d e", "f.g", "h\"i", "9"]) + str(rng.randint(0, 9))
            kind = rng.random()
            if depth < 3 and kind < 0.3:
                out[key] = table(depth + 1)
            elif depth < 3 and kind < 0.45:
                out[key] = [table(depth + 1) for _ in range(rng.randint(1, 3))]
            elif kind < 0.65:
                out[key] = [rng.randint(-5, 5), "x]}#", [1.5, 2]]
            else:
                out[key] = rng.choice([1, -2.5, True, "s = [t]", "multi\nline", "q\"uote"])
        return out

    text = tomlkit.dumps(table(0))
    lines = key_lines(text)
    missing = [where for where in _paths(tomllib.loads(text)) if where not in lines]
    assert missing == [], text


def test_a_non_finite_number_is_reported_at_its_own_key():
    from fas_control.configfile import parse_toml

    text = 'note = """\nnan or inf in a text\n"""\n[[binding]]\nscale = 1\n[[binding]]\npoints = [\n  0.5,\n  nan,\n]\n'
    with pytest.raises(ConfigError, match=r"^m\.toml:9: binding\[1\]\.points\[1\]: must be a finite number"):
        parse_toml(text, "m.toml")


def test_mapping_bindings_written_as_an_inline_array_name_their_own_lines():
    from fas_control.mapping import parse_mapping

    text = ('binding = [\n'
            '  { control = "box.ch1.cc1", target = "AU12" },\n'
            '  { control = "box.ch1.cc2", target = "AU12", curv = "gamma" },\n'
            ']\n'
            '[devices]\nbox = { spec = "sim:midi" }\n')
    with pytest.raises(ConfigErrors) as info:
        parse_mapping(text, "m.toml")
    assert str(info.value).startswith("m.toml:3: binding 'box.ch1.cc2': curv: unknown key"), str(info.value)


@pytest.mark.parametrize("text", ["x = " + "{a = " * 3000 + "1" + "}" * 3000, "x = " + "[" * 3000,
                                  'a = "no end\n[t\nk = { q = \n', "= 1\n[[]]\n'", "\x00\x01 = = ]]"])
def test_text_that_is_not_toml_gives_lines_without_raising(text):
    assert isinstance(key_lines(text), dict)
