"""The stage's sliders in the mapping: one plain binding per target that the mapping leaves unbound.

The added bindings are written into the mapping text itself, so the take embeds them and a replay
maps the `web:` events exactly as live did; a binding the user wrote for the stage device (a curve,
a range, soft takeover) is kept as written."""
from __future__ import annotations

from pathlib import Path

import tomlkit

from fas_control.mapping.config import parse_mapping

DEFAULT_ALIAS = "stage"


def stage_alias(doc) -> str | None:
    """The alias of the mapping's `web:` device, if it has one."""
    for alias, entry in (doc.get("devices") or {}).items():
        spec = entry if isinstance(entry, str) else entry.get("spec", "") if hasattr(entry, "get") else ""
        if str(spec).lower().startswith("web:"):
            return str(alias)
    return None


def stage_controls(muscles, aus, emotions, layers=()) -> list[tuple[str, str]]:
    """(control id, target) for every slider and button the page offers."""
    controls = [(f"AU{n}", f"AU{n}") for n in sorted(aus)]
    controls += [(f"muscle:{m}", f"muscle:{m}") for m in muscles]
    controls.append(("jaw", "jaw"))
    controls += [(f"emotion:{e}", f"emotion:{e}") for e in sorted(emotions)]
    controls += [("record", "action:record_toggle"), ("reset", "action:reset")]
    controls += [(f"layer:{name}", "action:layer") for name in layers]
    return controls


def with_stage(text: str, muscles, aus, emotions) -> tuple[str, str]:
    """The mapping text with the stage device and its missing bindings added; returns (text, alias)."""
    doc = tomlkit.parse(text)
    alias = stage_alias(doc)
    if alias is None:
        alias = DEFAULT_ALIAS
        while alias in (doc.get("devices") or {}):
            alias += "_"
        if "devices" not in doc:
            doc["devices"] = tomlkit.table()
        doc["devices"][alias] = "web:"
    if "binding" not in doc:
        doc["binding"] = tomlkit.aot()
    bound = {str(b.get("control", "")) for b in doc["binding"] if "in_layer" not in b}
    layers = sorted({str(b["layer"]) for b in doc["binding"] if "layer" in b})
    for control, target in stage_controls(muscles, aus, emotions, layers):
        name = f"{alias}.{control}"
        if name in bound:
            continue
        table = tomlkit.table()
        table["control"] = name
        table["target"] = target
        if target == "action:layer":
            table["layer"] = control.partition(":")[2]
        doc["binding"].append(table)
    return tomlkit.dumps(doc), alias


def install(pipeline, mapping_path) -> tuple[str, str]:
    """Give the pipeline a mapping with the stage's bindings; returns (mapping text, stage alias)."""
    from fas_control.mapping import MappingEngine

    library = getattr(pipeline.resolver, "library", None)
    aus = set(library.aus) if library is not None else set()
    emotions = set(pipeline.emotions or ())
    muscles = list(pipeline.deformer.muscle_names)
    text, alias = with_stage(Path(mapping_path).read_text(encoding="utf-8"), muscles, aus, emotions)
    mapping = parse_mapping(text, Path(mapping_path), muscles=set(muscles), aus=aus or None,
                            emotions=emotions or None)
    pipeline.mapping = mapping
    pipeline.engine = MappingEngine(mapping)
    return text, alias
