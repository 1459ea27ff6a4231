"""No import cycles inside raildyn_core.

The graph is read from the source (ast), not from an import: every ``import`` counts, also the ones
deferred into a function body, since a deferred import hides a cycle without removing it. Imports
under ``if TYPE_CHECKING:`` are left out (they never run). An edge goes to the most specific module
named: ``from .track import base`` is an edge to ``track.base``, ``from .track import Irregularity``
one to the package ``track`` (its ``__init__``).
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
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


def import_nodes(f: Path) -> Iterator[ast.Import | ast.ImportFrom]:
    """Every import statement of a file, deferred ones in functions too, those under TYPE_CHECKING aside."""
    pending: list[ast.AST] = [ast.parse(f.read_text(), filename=str(f))]
    while pending:
        node = pending.pop()
        if isinstance(node, ast.If) and _is_type_checking(node.test):
            pending.extend(node.orelse)
            continue
        if isinstance(node, ast.Import | ast.ImportFrom):
            yield node
        pending.extend(ast.iter_child_nodes(node))


def import_graph(root: Path, package: str) -> dict[str, set[str]]:
    """Module -> the modules of the same package it imports (anywhere but under TYPE_CHECKING)."""
    files = {_module_name(root, package, f): f for f in root.rglob("*.py")}
    modules = set(files)
    graph: dict[str, set[str]] = {}
    for name, f in files.items():
        graph[name] = {t for node in import_nodes(f) for t in _targets(name, f.name == "__init__.py", node, modules)
                       if t in modules and t != name}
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
    for name in ("contact", "models", "vehicle", "analysis", "simulation", "post", "report", "schema", "cli"):
        assert f"raildyn_core.{name}" in folded
    assert "raildyn_core.contact" in folded["raildyn_core.vehicle"]  # the walk sees the edges it checks
    assert "raildyn_core.simulation" in folded["raildyn_core.analysis"]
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


CORE_TABLE, SERVICE_TABLE = "## raildyn_core, package by package", "## service, app and worker"


def _layers(section: str = CORE_TABLE) -> dict[str, set[str]]:
    """The table of docs/architecture.md under the heading ``section``: package -> what it may import."""
    doc = Path(__file__).resolve().parents[1] / "docs" / "architecture.md"
    lines = doc.read_text().splitlines()
    start = lines.index(section) + 1
    end = next((i for i in range(start, len(lines)) if lines[i].startswith("## ")), len(lines))
    rows: dict[str, set[str]] = {}
    for line in lines[start:end]:
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 2 and cells[0].startswith("`") and cells[0].endswith("`"):
            rows[cells[0].strip("`")] = {c.strip() for c in cells[1].split(",") if c.strip()}
    return rows


def _forbidden(folded: dict[str, set[str]], layers: dict[str, set[str]]) -> dict[str, list[str]]:
    def short(m: str) -> str:
        return "raildyn_core" if m == "raildyn_core" else m.removeprefix("raildyn_core.")

    out = {short(k): sorted(short(d) for d in deps if short(d) not in layers.get(short(k), set()))
           for k, deps in folded.items()}
    return {k: v for k, v in out.items() if v}


def test_every_package_imports_only_what_docs_architecture_allows():
    layers = _layers()
    folded = package_graph(import_graph(CORE, "raildyn_core"), "raildyn_core")
    children = {"raildyn_core" if k == "raildyn_core" else k.removeprefix("raildyn_core.") for k in folded}
    assert children == set(layers), "docs/architecture.md's table and the package's children differ"
    extra = _forbidden(folded, layers)
    assert not extra, f"imports that docs/architecture.md does not allow: {extra}"


def test_the_layer_check_sees_a_forbidden_edge():
    layers = _layers()
    folded = package_graph(import_graph(CORE, "raildyn_core"), "raildyn_core")
    folded["raildyn_core.contact"] = folded["raildyn_core.contact"] | {"raildyn_core.models"}
    assert _forbidden(folded, layers) == {"contact": ["models"]}


def test_at_most_ten_top_level_modules_in_raildyn_core():
    top = sorted(p.name for p in CORE.glob("*.py"))
    assert len(top) <= 10, top


def test_the_documented_library_paths_are_the_moved_objects():
    # README's example and users' scripts import from raildyn_core.scenario and raildyn_core.simulate
    from raildyn_core import scenario, simulate
    from raildyn_core.schema import scenario as schema_scenario
    from raildyn_core.simulation import simulate as simulation_simulate

    assert scenario.Scenario is schema_scenario.Scenario
    assert scenario.HarmonicTrack is schema_scenario.HarmonicTrack
    assert set(scenario.__all__) == set(schema_scenario.__all__)
    assert simulate.simulate is simulation_simulate.simulate


# the web layer and its dependencies: the core runs, and is installed, without any of them
WEB = ("service", "app", "worker", "fastapi", "starlette", "redis", "rq", "httpx", "uvicorn")

_IMPORT_ALL = """
import importlib, json, sys
web, modules = json.loads(sys.argv[1])
for name in modules:
    importlib.import_module(name)
print(json.dumps(sorted({m.split(".")[0] for m in sys.modules} & set(web))))
"""


def test_importing_every_core_module_loads_nothing_of_the_web_layer():
    import json
    import subprocess
    import sys

    # every file of the package (__main__ runs the command line), in a fresh interpreter
    modules = sorted(m for m in import_graph(CORE, "raildyn_core") if not m.endswith(".__main__"))
    out = subprocess.run([sys.executable, "-c", _IMPORT_ALL, json.dumps([WEB, modules])], capture_output=True,
                         text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout) == [], f"importing raildyn_core's modules loaded {out.stdout.strip()}"


def test_the_fresh_interpreter_check_sees_a_web_import():
    import json
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-c", _IMPORT_ALL, json.dumps([WEB, ["raildyn_core.errors", "httpx"]])],
                         capture_output=True, text=True, timeout=60)
    assert json.loads(out.stdout) == ["httpx"], out.stderr


def external_imports(root: Path, package: str) -> dict[str, set[str]]:
    """Module -> the top-level names of what it imports from outside the package, anywhere in its body
    (a deferred import in a function counts: it runs when the function does), TYPE_CHECKING aside."""
    out: dict[str, set[str]] = {}
    for f in root.rglob("*.py"):
        names: set[str] = set()
        for node in import_nodes(f):
            if isinstance(node, ast.Import):
                names.update(a.name.split(".")[0] for a in node.names)
            elif not node.level and node.module:
                names.add(node.module.split(".")[0])
        out[_module_name(root, package, f)] = names
    return out


def test_no_core_module_imports_the_web_layer_even_in_a_function():
    found = {m: sorted(names & set(WEB)) for m, names in external_imports(CORE, "raildyn_core").items()
             if names & set(WEB)}
    assert not found, f"the core imports the web layer: {found}"


def test_the_web_layer_check_sees_a_deferred_import(tmp_path):
    root = _package(tmp_path, {"__init__.py": "", "cli.py": "def main():\n    from app.client import main\n",
                               "t.py": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    import redis\n"})
    assert external_imports(root, "pkg") == {"pkg": set(), "pkg.cli": {"app"}, "pkg.t": {"typing"}}


# ---------------------------------------------------------------- service, app and worker

ROOT = Path(__file__).resolve().parents[1]
SERVICE_SIDE = ("service", "app", "worker")


def _third_party(names: set[str]) -> set[str]:
    import sys

    return names - set(sys.stdlib_module_names) - {"__future__"}


def side_imports(root: Path, package: str) -> set[str]:
    """The top-level names a package imports besides itself and the standard library, deferred imports
    included (``external_imports``)."""
    return _third_party(set().union(*external_imports(root, package).values())) - {package}


def _side_forbidden(found: dict[str, set[str]], layers: dict[str, set[str]]) -> dict[str, list[str]]:
    return {p: sorted(names - layers.get(p, set())) for p, names in found.items() if names - layers.get(p, set())}


def test_service_app_and_worker_import_only_what_docs_architecture_allows():
    layers = _layers(SERVICE_TABLE)
    assert set(layers) == set(SERVICE_SIDE)
    # the rules themselves: the shared package knows no web code and no side; neither side the other
    assert not layers["service"] & {"app", "worker", "fastapi", "starlette"}
    assert "app" not in layers["worker"] and "worker" not in layers["app"]
    found = {p: side_imports(ROOT / p, p) for p in SERVICE_SIDE}
    assert "service" in found["app"] and "service" in found["worker"]  # the walk sees the edges it checks
    extra = _side_forbidden(found, layers)
    assert not extra, f"imports that docs/architecture.md does not allow: {extra}"


def test_the_side_check_sees_a_forbidden_edge(tmp_path):
    layers = _layers(SERVICE_TABLE)
    root = _package(tmp_path, {"__init__.py": "", "jobs.py": "import os\nfrom .x import y\n",
                               "late.py": "def f():\n    from app.problems import ProblemError\n"})
    found = {"service": side_imports(root, "pkg")}
    assert _side_forbidden(found, layers) == {"service": ["app"]}


def test_no_import_cycle_in_service_app_or_worker():
    for p in SERVICE_SIDE:
        graph = import_graph(ROOT / p, p)
        assert len(graph) >= 5, p
        assert not cycles(graph), f"import cycles in {p}: {cycles(graph)}"


def test_importing_service_and_worker_loads_no_web_code():
    import json
    import subprocess
    import sys

    # what a worker process loads: no FastAPI, no Starlette, nothing of the API
    for package, banned in (("service", ["app", "worker", "fastapi", "starlette"]),
                            ("worker", ["app", "fastapi", "starlette"])):
        modules = sorted(m for m in import_graph(ROOT / package, package) if not m.endswith(".__main__"))
        out = subprocess.run([sys.executable, "-c", _IMPORT_ALL, json.dumps([banned, modules])], capture_output=True,
                             text=True, timeout=300, cwd=ROOT)
        assert out.returncode == 0, out.stderr
        assert json.loads(out.stdout) == [], f"importing {package}'s modules loaded {out.stdout.strip()}"
