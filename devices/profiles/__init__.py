"""Device profiles: TOML files naming a box's controls (friendly name -> device-layer control id).

    name = "Korg nanoKONTROL2"
    transport = "midi"                     # midi | hid | serial
    match = "nanoKONTROL2"                 # midi: port-name substring; hid: "VID:PID"; serial: "VID:PID" or ""
    [controls]
    fader1 = { id = "ch1.cc0" }
    solo1 = { id = "ch1.cc32", kind = "button" }
    enc1 = { id = "ch1.cc16", kind = "rel", encoding = "twos_complement" }
    motor1 = { id = "ch1.pb", range = "unipolar" }

`load_profile(name_or_path)` reads one (shipped name, file stem or path); `list_profiles()` names the
shipped ones. Problems raise ConfigError as `file:line: field: message`.
"""
from __future__ import annotations

import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from fas_control.configfile import key_lines, parse_toml
from fas_control.errors import ConfigError, FasError

PROFILES_DIR = Path(__file__).resolve().parent
TRANSPORTS = ("midi", "hid", "serial")
KINDS = ("abs", "rel", "button")
ENCODINGS = ("twos_complement", "binary_offset", "sign_magnitude")
RANGES = ("unipolar", "bipolar")
CONTROL_KEYS = ("id", "kind", "encoding", "range")



@dataclass(frozen=True)
class ControlSpec:
    """How to read one control: its device-layer id, kind (abs|rel|button), rel encoding, abs range."""

    id: str
    kind: str = "abs"
    encoding: str | None = None
    range: str | None = None
    name: str = ""


@dataclass
class Profile:
    """A device profile: `controls` maps friendly names to ControlSpec."""

    name: str
    transport: str
    match: str = ""
    controls: dict[str, ControlSpec] = field(default_factory=dict)
    path: Path | None = None

    def __post_init__(self):
        self._by_id: dict[str, ControlSpec] = {}
        for spec in self.controls.values():
            self._by_id.setdefault(spec.id, spec)

    def by_id(self, control_id: str) -> ControlSpec | None:
        """The spec of the first control with this device-layer id, or None."""
        return self._by_id.get(control_id)


def list_profiles() -> list[str]:
    """Names (file stems) of the shipped profiles."""
    return sorted(p.stem for p in PROFILES_DIR.glob("*.toml"))


def profile_path(name_or_path: str | Path) -> Path:
    """A shipped profile by stem or display name, or a path to a TOML file."""
    text = str(name_or_path)
    path = Path(text).expanduser()
    if path.suffix == ".toml" or path.exists() or "/" in text:
        if not path.is_file():
            raise FasError(f"device profile {text}: file not found")
        return path
    shipped = PROFILES_DIR / f"{text}.toml"
    if shipped.is_file():
        return shipped
    wanted = text.casefold()
    for candidate in sorted(PROFILES_DIR.glob("*.toml")):
        try:
            display = tomllib.loads(candidate.read_text(encoding="utf-8")).get("name", "")
        except (OSError, tomllib.TOMLDecodeError):
            continue
        if str(display).casefold() == wanted:
            return candidate
    raise FasError(f"device profile {text!r}: not found (shipped: {', '.join(list_profiles()) or 'none'})")


def load_profile(name_or_path: str | Path) -> Profile:
    """Read and check a profile; raises ConfigError file:line: field: message."""
    path = profile_path(name_or_path)
    text = path.read_text(encoding="utf-8")
    data = parse_toml(text, path)
    lines = key_lines(text)

    def fail(key: str, message: str, section: str | None = None):
        where = (key,) if section is None else (section, key)
        raise ConfigError(path, lines.get(where), key if section is None else f"{section}.{key}", message)

    for key in data:
        if key not in ("name", "transport", "match", "controls"):
            fail(key, "unknown field (expected name, transport, match, controls)")
    name = data.get("name")
    if not isinstance(name, str) or not name.strip():
        fail("name", "missing or empty (a string naming the box)")
    transport = data.get("transport")
    if transport not in TRANSPORTS:
        fail("transport", f"{transport!r}: expected one of {', '.join(TRANSPORTS)}")
    match = data.get("match", "")
    if not isinstance(match, str):
        fail("match", "must be a string")
    if transport == "hid" and match and not re.fullmatch(r"[0-9a-fA-F]{4}:[0-9a-fA-F]{4}", match):
        fail("match", f"{match!r}: expected \"VID:PID\" in hex, e.g. \"046d:c216\"")
    raw_controls = data.get("controls", {})
    if not isinstance(raw_controls, dict):
        fail("controls", "must be a table of name = { id = \"...\" }")
    controls = {}
    for friendly, entry in raw_controls.items():
        controls[friendly] = _control_spec(friendly, entry, transport, lambda m, k=friendly: fail(k, m, "controls"))
    return Profile(name=name, transport=transport, match=match, controls=controls, path=path)


def _control_spec(friendly: str, entry, transport: str, fail) -> ControlSpec:
    """One [controls] entry, checked."""
    if isinstance(entry, str):
        entry = {"id": entry}
    if not isinstance(entry, dict):
        fail("expected an inline table like { id = \"ch1.cc0\" }")
    for key in entry:
        if key not in CONTROL_KEYS:
            fail(f"unknown key {key!r} (expected {', '.join(CONTROL_KEYS)})")
    control_id = entry.get("id")
    if not isinstance(control_id, str) or not control_id:
        fail("missing id")
    kind = entry.get("kind", "abs")
    if kind not in KINDS:
        fail(f"kind {kind!r}: expected one of {', '.join(KINDS)}")
    encoding = entry.get("encoding")
    if encoding is not None and encoding not in ENCODINGS:
        fail(f"encoding {encoding!r}: expected one of {', '.join(ENCODINGS)}")
    if kind == "rel" and encoding is None and transport == "midi":
        fail("kind \"rel\" needs an encoding (twos_complement, binary_offset or sign_magnitude)")
    if encoding is not None and kind != "rel":
        fail("encoding is only for kind \"rel\"")
    value_range = entry.get("range")
    if value_range is not None and value_range not in RANGES:
        fail(f"range {value_range!r}: expected one of {', '.join(RANGES)}")
    if transport == "midi":
        control_id = _check_midi_id(control_id, kind, fail)
    return ControlSpec(control_id, kind, encoding, value_range, friendly)


def _check_midi_id(control_id: str, kind: str, fail) -> str:
    """The id in its canonical form (devices/midi/ids.py), or fail with the reason."""
    from ..midi.ids import MidiControlId

    try:
        cid = MidiControlId.parse(control_id)
    except ValueError as exc:
        fail(str(exc))
    if kind == "rel" and cid.kind != "cc":
        fail(f"id {control_id!r}: kind \"rel\" needs a 7-bit CC id")
    return str(cid)
