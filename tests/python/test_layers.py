"""The Python package's modules import one another without a circle, at module level or inside
functions (the Rust crates' layers are checked by env/tests/layers.rs): the evaluation's episode
loop lives in ``_episodes``, under both of its backends, ``evaluation`` (local) and
``cluster`` (Ray), which are peers."""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[2] / "bindings" / "python" / "python" / "softpneu"


def imports(path: Path) -> set[str]:
    """The package's modules that ``path`` imports anywhere in it (``from . import x``,
    ``from .x import y``, ``import softpneu.x``, ``from softpneu.x import y``)."""
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            relative = node.level == 1
            absolute = node.level == 0 and node.module is not None and node.module.split(".")[0] == "softpneu"
            if not (relative or absolute):
                continue
            module = node.module if relative else (node.module or "").partition(".")[2]
            if module:
                names.add(module.split(".")[0])
            else:
                names.update(a.name.split(".")[0] for a in node.names)
        elif isinstance(node, ast.Import):
            names.update(a.name.split(".")[1] for a in node.names if a.name.startswith("softpneu."))
    return names


def graph() -> dict[str, set[str]]:
    modules = {p.stem for p in PACKAGE.glob("*.py")}
    return {p.stem: (imports(p) & modules) - {p.stem} for p in PACKAGE.glob("*.py") if p.stem != "__init__"}


def cycle(g: dict[str, set[str]]) -> list[str] | None:
    """A circle of imports in ``g``, or None."""
    state: dict[str, int] = {}

    def visit(m: str, path: list[str]) -> list[str] | None:
        state[m] = 1
        for n in sorted(g.get(m, ())):
            if state.get(n) == 1:
                return path[path.index(n) :] + [n] if n in path else [m, n]
            if n not in state:
                found = visit(n, path + [n])
                if found:
                    return found
        state[m] = 2
        return None

    for m in sorted(g):
        if m not in state:
            found = visit(m, [m])
            if found:
                return found
    return None


def test_the_package_has_no_import_circle():
    g = graph()
    assert len(g) >= 10, f"the scan found only {sorted(g)}: is it reading the package?"
    assert cycle(g) is None, f"import circle: {' -> '.join(cycle(g) or [])}"


def test_the_backends_are_peers_over_the_episode_loop():
    g = graph()
    assert "_episodes" in g["evaluation"] and "_episodes" in g["cluster"]
    assert "evaluation" not in g["cluster"], "cluster imports evaluation"
    assert "cluster" not in g["_episodes"] and "evaluation" not in g["_episodes"]


def test_the_circle_finder_finds_one():
    assert cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert cycle({"a": {"b"}, "b": set()}) is None
