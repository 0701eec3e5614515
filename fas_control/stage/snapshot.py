"""What the stage page shows, as one strict-JSON-ready dict built from the running session."""
from __future__ import annotations

from fas_control.outputs.preview import strict_json


def _span(value, lo, hi):
    """A value in output units as 0..1 of its binding's range (None stays None)."""
    if value is None or hi == lo:
        return None
    return (float(value) - lo) / (hi - lo)


def binding_strips(engine) -> list[dict]:
    """One strip per binding: control, target, input, output, whether the fader has picked up, the ghost."""
    strips = []
    for item in list(getattr(engine, "live", ())):
        b = item.binding
        lo, hi = b.output
        engaged = bool(item.engaged)
        strips.append({
            "control": b.name, "device": b.device, "id": b.control, "target": str(b.target),
            "layer": b.in_layer, "active": engine.active_binding(b.device, b.control) is item,
            "input": engine.last_value(b.device, b.control), "output": float(item.value),
            "range": [lo, hi], "level": _span(item.value, lo, hi), "picked_up": engaged,
            # the fader's own position while it has not picked the value up yet (soft takeover)
            "ghost": None if engaged or item.previous is None else _span(item.previous, lo, hi),
        })
    return strips


def snapshot(session, pipeline, stage_alias: str | None, extra: dict | None = None) -> dict:
    """The whole page state: stats, devices (with reasons), bindings, AU/muscle/jaw meters, lights."""
    status = session.status() if session is not None else {"devices": {}}
    engine = pipeline.engine
    state = pipeline.state
    activations, jaw = pipeline.activations()
    library = getattr(pipeline.resolver, "library", None)
    writer_on = session is not None and getattr(session, "_writer", None) is not None
    logs = list(getattr(session, "_logs", ()) or ())
    actuators = status.get("actuators") or []
    data = {
        "type": "status",
        "stats": {k: v for k, v in status.items() if k not in ("devices", "actuators")},
        "devices": status.get("devices", {}),
        "rec": writer_on, "take": str(logs[-1]) if logs else None,
        "layers": list(getattr(engine, "layers", []) or []),
        "emotions": {k: float(v) for k, v in state.emotions.items()},
        "aus": {k: float(v) for k, v in state.aus.items()},
        "muscles": {k: float(v) for k, v in activations.items()},
        "jaw": float(jaw),
        "armed": [bool(a.get("armed")) for a in actuators],
        "actuators": actuators,
        "bindings": binding_strips(engine) if engine is not None else [],
        "stage_device": stage_alias,
    }
    if extra:
        data.update(extra)
    return strict_json(data)


def library_message(pipeline) -> dict:
    """The AU library for the editor (sent when a page connects and after a save, not every tick)."""
    library = getattr(pipeline.resolver, "library", None)
    return strict_json({
        "type": "library", "path": str(pipeline.library_path) if pipeline.library_path else None,
        "aus": {str(n): {"name": e.name, "muscles": dict(e.muscles), "jaw": float(e.jaw)}
                for n, e in sorted(library.aus.items())} if library is not None else {},
        "emotion_names": sorted(pipeline.emotions or ()), "muscle_names": list(pipeline.deformer.muscle_names)})
