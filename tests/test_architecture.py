"""The package's shape: its import graph from the source has no cycle, and data flows one way.

The graph counts every ``import``: at module level, inside functions and under ``if TYPE_CHECKING:``
(a type-only cycle is a cycle too: the two modules cannot be read apart). A package's ``__init__``
that re-exports its submodules is an edge like any other, so a submodule that imports its own
package's ``__init__`` while that ``__init__`` imports it back is a cycle too.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import dynshape

ROOT = Path(dynshape.__file__).parent
PKG = "dynshape"
#: The layers in the order data flows (docs/design.md §1); a module may import only from its own layer or
#: the layers before it.
LAYERS = [
    {"errors", "validation", "fileio", "progress", "paper", "ahead", "cpus", "lazy", "numba_cache"},
    {"model", "urdf"},
    {"trajectory", "noise", "dynamics", "control"},
    {"motion", "analysis", "task", "path"},
    {"planning", "simulation"},
    {"experiments", "ahead.build"},
    {"report"},
    {"bench", "bench_report", "bench_timing", "cli"},
]


def _modules() -> dict[str, Path]:
    out = {}
    for f in ROOT.rglob("*.py"):
        parts = list(f.relative_to(ROOT.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = f
    return out


def _imports(mods: dict[str, Path], name: str, path: Path) -> set[str]:
    here = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    found: set[str] = set()

    def visit(node: ast.AST) -> None:
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = here.split(".")[: len(here.split(".")) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            for a in node.names:
                sub = f"{mod}.{a.name}"
                found.add(sub if sub in mods else mod)
        for child in ast.iter_child_nodes(node):
            visit(child)

    visit(ast.parse(path.read_text(encoding="utf-8")))
    out = set()
    for m in found:
        while m and m not in mods:
            m = m.rsplit(".", 1)[0] if "." in m else ""
        if m and m != name:
            out.add(m)
    return out


@pytest.fixture(scope="module")
def graph() -> dict[str, set[str]]:
    mods = _modules()
    return {name: _imports(mods, name, path) for name, path in mods.items()}


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []

    def strong(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                strong(w)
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

    for v in graph:
        if v not in index:
            strong(v)
    return out


def test_the_cycle_finder_finds_a_planted_cycle():
    planted = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert _cycles(planted) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []


def test_the_graph_sees_type_only_imports(tmp_path):
    (tmp_path / "a.py").write_text("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    import pkg.b\n")
    (tmp_path / "b.py").write_text("import pkg.a\n")
    mods = {"pkg.a": tmp_path / "a.py", "pkg.b": tmp_path / "b.py"}
    planted = {name: _imports(mods, name, path) for name, path in mods.items()}
    assert _cycles(planted) == [["pkg.a", "pkg.b"]]


def test_the_graph_sees_imports_inside_functions(graph):
    # monte_carlo's engines are imported inside the registry's factories
    assert "dynshape.simulation.numba_engine" in graph["dynshape.simulation.engines"]


def test_no_import_cycle(graph):
    assert _cycles(graph) == []


def _layer(module: str) -> int:
    parts = module.split(".")[1:]
    for key in (".".join(parts[:2]), parts[0] if parts else ""):
        for i, layer in enumerate(LAYERS):
            if key in layer:
                return i
    raise AssertionError(f"module {module} is in no layer; add it to LAYERS")


def test_data_flows_one_way(graph):
    backward = [
        f"{src} -> {dst}"
        for src, dsts in graph.items() if src != PKG
        for dst in dsts if dst.startswith(PKG + ".") and _layer(dst) > _layer(src)
    ]
    assert backward == []


def test_no_private_name_is_read_across_modules():
    """A ``_private`` module or name is imported only from within its own folder, or by the
    compile-ahead builder (:mod:`dynshape.ahead.build`), whose one job is to call the kernels."""
    mods = _modules()

    def folder(module: str) -> str:
        is_pkg = mods[module].name == "__init__.py"
        return module if is_pkg else module.rsplit(".", 1)[0]

    bad = []
    for name in mods:
        for node in ast.walk(ast.parse(mods[name].read_text(encoding="utf-8"))):
            if not (isinstance(node, ast.ImportFrom) and node.module and node.module.startswith(PKG)):
                continue
            for a in node.names:
                sub = f"{node.module}.{a.name}"
                target = sub if sub in mods else node.module
                private = any(part.startswith("_") for part in target.split(".")[1:]) or (
                    target != sub and a.name.startswith("_"))
                if private and folder(target) != folder(name) and name != "dynshape.ahead.build":
                    bad.append(f"{name}: from {node.module} import {a.name}")
    assert bad == []
