"""The rooms and which way knowledge flows between them (docs/architecture.md), read from the source with
:mod:`ast`: every ``import`` and ``from ... import`` statement, deferred imports inside functions included.

- the engine (``pardem/``, its command line included) imports none of ``decomposition``, ``scenarios``,
  ``postproc``: they plug into it through :mod:`pardem.plugins`;
- ``decomposition`` imports only the engine; ``postproc`` imports none of the three: pure functions on run
  output;
- no module imports itself back through others: the graph of modules has no cycle.

The checks are functions of a source tree, so that a test can show them failing on a copy given one bad
import.
"""
from __future__ import annotations

import ast
import shutil
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("pardem", "decomposition", "scenarios", "postproc")
#: room -> the rooms it may import (besides itself)
ALLOWED = {"pardem": set(), "decomposition": {"pardem"}, "postproc": set(),
           "scenarios": {"pardem", "decomposition", "postproc"}}


def modules(root: Path) -> dict[str, Path]:
    """Dotted module name -> file, for every module of the four packages under ``root``."""
    out = {}
    for pkg in PACKAGES:
        for f in sorted((root / pkg).rglob("*.py")):
            parts = list(f.relative_to(root).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = f
    return out


def _targets(name: str, f: Path, node, mods) -> list[str]:
    """The project modules an import statement in module ``name`` (file ``f``) loads."""
    if isinstance(node, ast.Import):
        return [a.name for a in node.names]
    if node.level:  # relative: from the package of this module, up level - 1
        base = name.split(".") if f.name == "__init__.py" else name.split(".")[:-1]
        base = base[:len(base) - (node.level - 1)]
        base = ".".join(base + ([node.module] if node.module else []))
    else:
        base = node.module or ""
    subs = [f"{base}.{a.name}" for a in node.names if f"{base}.{a.name}" in mods]
    # ``from pkg import submodule`` loads the submodule; any other name comes from ``base`` itself
    return subs + ([base] if len(subs) < len(node.names) else [])


def import_graph(root: Path) -> dict[str, set[str]]:
    """Module -> the project modules it imports (each import resolved to the longest known module)."""
    mods = modules(root)
    graph = {}
    for name, f in mods.items():
        deps = set()
        for node in ast.walk(ast.parse(f.read_text(), str(f))):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                for t in _targets(name, f, node, mods):
                    parts = t.split(".")
                    while parts and ".".join(parts) not in mods:
                        parts.pop()
                    if parts and ".".join(parts) != name:
                        deps.add(".".join(parts))
        graph[name] = deps
    return graph


def upward_imports(graph) -> list[str]:
    """Every import of a room that its room may not import, as "a -> b"."""
    bad = []
    for name, deps in sorted(graph.items()):
        room = name.split(".")[0]
        for d in sorted(deps):
            other = d.split(".")[0]
            if other != room and other not in ALLOWED[room]:
                bad.append(f"{name} -> {d}")
    return bad


def cycles(graph) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan), each sorted."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_the_engine_imports_no_room_above_it_and_postproc_is_pure():
    assert upward_imports(import_graph(ROOT)) == []


def test_no_import_cycles():
    assert cycles(import_graph(ROOT)) == []


def test_the_checks_fail_on_an_engine_module_given_an_import_of_scenarios(tmp_path):
    """The same checks on a copy of the tree where pardem/simulation.py imports scenarios inside a function:
    an upward import, and a cycle through the scenario kinds that import the simulation."""
    for pkg in PACKAGES:
        shutil.copytree(ROOT / pkg, tmp_path / pkg, ignore=shutil.ignore_patterns("__pycache__"))
    sim = tmp_path / "pardem" / "simulation.py"
    sim.write_text(sim.read_text() + "\n\ndef _kinds():\n    import scenarios.base\n    return scenarios.base.KINDS\n")
    graph = import_graph(tmp_path)
    assert "pardem.simulation -> scenarios.base" in upward_imports(graph)
    assert any("pardem.simulation" in c and "scenarios.base" in c for c in cycles(graph))


def test_the_checks_see_a_relative_deferred_import_in_postproc(tmp_path):
    for pkg in PACKAGES:
        shutil.copytree(ROOT / pkg, tmp_path / pkg, ignore=shutil.ignore_patterns("__pycache__"))
    grid = tmp_path / "postproc" / "grid.py"
    grid.write_text(grid.read_text() + "\n\ndef _x():\n    from pardem.config import load_toml\n    return load_toml\n")
    assert "postproc.grid -> pardem.config" in upward_imports(import_graph(tmp_path))


def test_the_graph_resolves_relative_and_package_imports():
    g = import_graph(ROOT)
    assert "pardem.plugins" in g["pardem.cli"]          # from . import log, plugins
    assert "pardem.errors" in g["pardem.cli"]            # from .errors import ...
    assert "scenarios.base" in g["scenarios.post"]       # from .base import KINDS
    assert "postproc.post" in g["scenarios.post"]        # from postproc import post as _post
