"""A dependency whose private API we use (a `_module` imported, private members implemented or
subclassed) has an upper bound in pyproject.toml, so a release that changes it cannot install under us."""
from __future__ import annotations

import ast
import importlib.metadata
import re
import tomllib
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
# used through private members that no import shows: pyrender2's renderer is subclassed
# (fas_control/render/renderer.py), mido's BaseOutput _open/_send/_close are implemented
PRIVATE_BY_HAND = {"pyrender2", "mido"}


def _requirements() -> dict[str, str]:
    deps = tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))["project"]["dependencies"]
    return {re.split(r"[<>=!~\[; ]", d, maxsplit=1)[0].lower(): d for d in deps}


def _private_imports() -> dict[str, list[str]]:
    """Top-level module -> where one of its `_private` modules is imported (our own packages left out)."""
    found: dict[str, list[str]] = {}
    for root in ("fas_control", "devices", "sim"):
        for path in (REPO / root).rglob("*.py"):
            for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
                names = ([node.module] if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module
                         else [a.name for a in node.names] if isinstance(node, ast.Import) else [])
                for name in names:
                    top, *rest = name.split(".")
                    if any(part.startswith("_") for part in rest) and top not in ("fas_control", "devices", "sim"):
                        found.setdefault(top, []).append(f"{path.relative_to(REPO)}:{node.lineno}")
    return found


def test_every_dependency_used_through_private_api_has_an_upper_bound():
    requirements = _requirements()
    distributions = importlib.metadata.packages_distributions()
    private = {dist.lower(): [f"private members ({dist})"] for dist in PRIVATE_BY_HAND}
    for module, where in _private_imports().items():
        for dist in distributions.get(module, [module]):
            private.setdefault(dist.lower(), []).extend(where)
    unbounded = {dist: where for dist, where in private.items()
                 if dist in requirements and "<" not in requirements[dist]}
    assert unbounded == {}, f"give these an upper bound in pyproject.toml: {unbounded}"
