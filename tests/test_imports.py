"""No import cycles inside raildyn_core.

The graph is read from the source (ast), not from an import: every ``import`` counts, also the ones
deferred into a function body, since a deferred import hides a cycle without removing it. Imports
under ``if TYPE_CHECKING:`` are left out (they never run). An edge goes to the most specific module
named: ``from .track import base`` is an edge to ``track.base``, ``from .track import Irregularity``
one to the package ``track`` (its ``__init__``).
"""

from __future__ import annotations

import ast
from pathlib import Path

import raildyn_core

CORE = Path(raildyn_core.__file__).parent


def _module_name(root: Path, package: str, f: Path) -> str:
    parts = f.relative_to(root).with_suffix("").parts
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join((package, *parts))


def _targets(module: str, is_package: bool, node: ast.Import | ast.ImportFrom, modules: set[str]) -> list[str]:
    if isinstance(node, ast.Import):
        return [a.name for a in node.names]
    if node.level:
        base = module.split(".") if is_package else module.split(".")[:-1]
        base = base[: len(base) - node.level + 1]
        target = ".".join(base + ([node.module] if node.module else []))
    else:
        target = node.module or ""
    return [f"{target}.{a.name}" if f"{target}.{a.name}" in modules else target for a in node.names]


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def import_graph(root: Path, package: str) -> dict[str, set[str]]:
    """Module -> the modules of the same package it imports (anywhere but under TYPE_CHECKING)."""
    files = {_module_name(root, package, f): f for f in root.rglob("*.py")}
    modules = set(files)
    graph: dict[str, set[str]] = {}
    for name, f in files.items():
        deps: set[str] = set()
        pending: list[ast.AST] = [ast.parse(f.read_text(), filename=str(f))]
        while pending:
            node = pending.pop()
            if isinstance(node, ast.If) and _is_type_checking(node.test):
                pending.extend(node.orelse)
                continue
            if isinstance(node, ast.Import | ast.ImportFrom):
                deps.update(t for t in _targets(name, f.name == "__init__.py", node, modules)
                            if t in modules and t != name)
            pending.extend(ast.iter_child_nodes(node))
        graph[name] = deps
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_no_import_cycle_in_raildyn_core():
    graph = import_graph(CORE, "raildyn_core")
    assert len(graph) > 40  # the walk found the package (not an empty folder)
    found = cycles(graph)
    detail = "; ".join(" <-> ".join(c) + " (" + ", ".join(f"{v} -> {sorted(graph[v] & set(c))}" for v in c) + ")"
                       for c in found)
    assert not found, f"import cycles: {detail}"


def package_graph(graph: dict[str, set[str]], package: str) -> dict[str, set[str]]:
    """The module graph folded onto the package's direct children (``raildyn_core.contact`` for every
    module under contact/, ``raildyn_core.vehicle`` for vehicle.py)."""
    depth = package.count(".") + 2

    def top(m: str) -> str:
        return ".".join(m.split(".")[:depth])

    folded: dict[str, set[str]] = {}
    for m, deps in graph.items():
        folded.setdefault(top(m), set()).update(top(d) for d in deps if top(d) != top(m))
    return folded


def test_no_package_level_cycle_in_raildyn_core():
    # two there were: vehicle -> contact -> models.params -> vehicle (the contact kernels now read the
    # parameter record by field name and import nothing of models), and simulate -> analysis.modes ->
    # ... -> simulate (the mode labels now live in models.modal)
    folded = package_graph(import_graph(CORE, "raildyn_core"), "raildyn_core")
    for name in ("contact", "models", "vehicle", "analysis", "simulate"):
        assert f"raildyn_core.{name}" in folded
    assert "raildyn_core.contact" in folded["raildyn_core.vehicle"]  # the walk sees the edges it checks
    assert "raildyn_core.simulation.simulate" in folded["raildyn_core.analysis"]
    found = cycles(folded)
    assert not found, f"package-level import cycles: {found}"


def test_the_package_level_check_sees_a_cycle_between_subpackages(tmp_path):
    root = _package(tmp_path, {"__init__.py": "", "a/__init__.py": "", "a/x.py": "from ..b import y\n",
                               "b/__init__.py": "", "b/y.py": "from ..a.z import f\n", "a/z.py": "f = 1\n"})
    graph = import_graph(root, "pkg")
    assert cycles(graph) == []  # no module-level cycle: x -> y -> z
    assert cycles(package_graph(graph, "pkg")) == [["pkg.a", "pkg.b"]]


def test_track_types_import_the_base_module_not_the_package():
    graph = import_graph(CORE, "raildyn_core")
    for kind in ("harmonic", "isolated", "random", "measured"):
        assert "raildyn_core.track.base" in graph[f"raildyn_core.track.{kind}"]
        assert "raildyn_core.track" not in graph[f"raildyn_core.track.{kind}"]


def _package(tmp_path: Path, files: dict[str, str]) -> Path:
    root = tmp_path / "pkg"
    for rel, text in files.items():
        p = root / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text)
    return root


def test_the_check_sees_a_cycle_through_a_deferred_import(tmp_path):
    root = _package(tmp_path, {
        "__init__.py": "",
        "a.py": "from .sub import c\n",
        "sub/__init__.py": "",
        "sub/c.py": "def f():\n    from ..b import g\n    return g\n",
        "b.py": "from . import a\n",
    })
    assert cycles(import_graph(root, "pkg")) == [["pkg.a", "pkg.b", "pkg.sub.c"]]


def test_the_check_sees_a_package_importing_its_own_submodule_back(tmp_path):
    # the shape track/__init__.py had: the package imports a submodule that imports the package
    root = _package(tmp_path, {"__init__.py": "from .child import C\nclass Base: ...\n",
                               "child.py": "from . import Base\nclass C(Base): ...\n"})
    assert cycles(import_graph(root, "pkg")) == [["pkg", "pkg.child"]]


def test_the_check_leaves_out_type_checking_imports(tmp_path):
    root = _package(tmp_path, {
        "__init__.py": "",
        "a.py": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from .b import B\n",
        "b.py": "from .a import x\n",
    })
    assert cycles(import_graph(root, "pkg")) == []
