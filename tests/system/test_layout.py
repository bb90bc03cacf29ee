"""The package's layout (docs/design/layout.md), checked on the source: import graph, module
sizes, where scipy and matplotlib are imported, and the type check.

Imports are read with ``ast``, not by importing. "Module level" means the statements a
module runs when it is imported (``if TYPE_CHECKING:`` blocks excluded); an import inside
a function runs only when it is called and may point anywhere.
"""

from __future__ import annotations

import ast
import os
from collections.abc import Iterator
from pathlib import Path

import pytest
from conftest import ROOT

PACKAGE = ROOT / "odinc"
MAX_LINES = 600


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


MODULES = {_module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}
TREES = {name: ast.parse(path.read_text(encoding="utf-8"), str(path)) for name, path in MODULES.items()}


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _module_level(stmts: list[ast.stmt]) -> Iterator[ast.stmt]:
    """The statements run on import: into if/try/with blocks, not into functions or classes'
    methods, and not into ``if TYPE_CHECKING:``."""
    for s in stmts:
        yield s
        if isinstance(s, ast.If):
            if not _is_type_checking(s.test):
                yield from _module_level(s.body)
            yield from _module_level(s.orelse)
        elif isinstance(s, ast.Try):
            for block in (s.body, s.orelse, s.finalbody, *(h.body for h in s.handlers)):
                yield from _module_level(block)
        elif isinstance(s, (ast.With, ast.ClassDef)):
            yield from _module_level(s.body)


def _imported(node: ast.stmt) -> list[str]:
    """The modules an import statement names (``from a import b`` names ``a`` and, when it
    is one, the module ``a.b``)."""
    if isinstance(node, ast.Import):
        return [a.name for a in node.names]
    if isinstance(node, ast.ImportFrom) and node.module:
        return [node.module] + [f"{node.module}.{a.name}" for a in node.names]
    return []


def _internal_imports(name: str) -> set[str]:
    """The odinc modules that ``name`` imports at module level."""
    out = set()
    for node in _module_level(TREES[name].body):
        out.update(m for m in _imported(node) if m in MODULES and m != name)
    return out


GRAPH = {name: _internal_imports(name) for name in MODULES}


def test_no_import_cycles():
    """Depth-first search for a back edge in the module-level import graph."""
    state: dict[str, int] = {}  # 1 on the path, 2 done
    path: list[str] = []
    cycles = []

    def visit(m: str) -> None:
        state[m] = 1
        path.append(m)
        for d in sorted(GRAPH[m]):
            if state.get(d) == 1:
                cycles.append(" -> ".join(path[path.index(d):] + [d]))
            elif d not in state:
                visit(d)
        path.pop()
        state[m] = 2

    for m in sorted(GRAPH):
        if m not in state:
            visit(m)
    assert cycles == []


def test_no_module_over_600_lines():
    sizes = {str(p.relative_to(ROOT)): p.read_text(encoding="utf-8").count("\n") for p in MODULES.values()}
    assert {f: n for f, n in sizes.items() if n > MAX_LINES} == {}


def test_init_holds_the_version_only():
    body = TREES["odinc"].body
    imports = [n for n in ast.walk(TREES["odinc"]) if isinstance(n, (ast.Import, ast.ImportFrom))]
    assert imports == []
    names = set()
    for node in body:
        if isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant):
            continue  # the docstring
        assert isinstance(node, ast.Assign), ast.dump(node)
        names.update(t.id for t in node.targets if isinstance(t, ast.Name))
    assert names == {"__version__", "FORMAT_VERSION"}


def _imports_of(root_module: str) -> Iterator[tuple[str, ast.stmt, bool]]:
    """(module, statement, at module level) for every import of ``root_module`` or below."""
    for name, tree in TREES.items():
        top = {id(n) for n in _module_level(tree.body)}
        for node in ast.walk(tree):
            if any(m == root_module or m.startswith(root_module + ".") for m in _imported(node)):
                yield name, node, id(node) in top


def test_matplotlib_only_in_the_plots_inside_functions():
    found = list(_imports_of("matplotlib"))
    assert found, "report/plots.py draws with matplotlib"
    assert {(m, top) for m, _, top in found} == {("odinc.report.plots", False)}


def test_scipy_only_inside_functions():
    assert [(m, node.lineno) for m, node, top in _imports_of("scipy") if top] == []


# --- dependencies point one way ---------------------------------------------------------
#
# Layers, lowest first; a module imports, at module level, only modules of a lower layer
# or of its own. The simulator is two layers: its integrator (dop853, vehicle_rhs, the
# flown controls, the kernel, the thrusters' on-board chain) works on the model and on
# arrays, below the compiler, whose shooting refinement flies schedules with it; its
# flight level (flight, montecarlo, compare) takes a CompiledMission, above the compiler.
SIM_FLIGHT = {"odinc.sim.flight", "odinc.sim.montecarlo", "odinc.sim.compare"}
LAYERS = ("base", "spec", "model", "sim-integrator", "compiler", "sim-flight", "report", "cli",
          "api")
#: spec, the file boundary, is read only by these layers (and itself).
SPEC_READERS = {"spec", "compiler", "report", "cli", "api"}
#: Edges known to break the rule, kept here so that the test fails on a new one and on a
#: fixed one (remove it from this set then): the model reads the vehicle's radius from the
#: spec's presets.
KNOWN_WRONG_WAY = {
    ("odinc.model.bulb", "odinc.spec.presets"),
    ("odinc.model.camera", "odinc.spec.presets"),
}


def _layer(name: str) -> str:
    parts = name.split(".")
    if len(parts) == 1 or parts[1] in ("_numeric", "_record", "errors"):
        return "base"
    if parts[1] == "sim":
        return "sim-flight" if name in SIM_FLIGHT else "sim-integrator"
    if parts[1] == "__main__":
        return "api"
    return parts[1]


def test_every_module_has_a_layer():
    assert {_layer(m) for m in MODULES} == set(LAYERS)


def test_dependencies_point_one_way():
    wrong = set()
    for m, deps in GRAPH.items():
        for d in deps:
            lm, ld = LAYERS.index(_layer(m)), LAYERS.index(_layer(d))
            if ld > lm or (_layer(d) == "spec" and _layer(m) not in SPEC_READERS):
                wrong.add((m, d))
    assert wrong == KNOWN_WRONG_WAY


def test_the_spec_imports_no_stage():
    assert {d for m in MODULES if _layer(m) == "spec" for d in GRAPH[m]
            if _layer(d) not in ("base", "spec")} == set()


# --- the type check ---------------------------------------------------------------------


def test_mypy_reports_no_error(monkeypatch):
    """``mypy`` from the repository root, with pyproject.toml's [tool.mypy], is clean."""
    api = pytest.importorskip("mypy.api")
    monkeypatch.chdir(ROOT)
    out, err, status = api.run(["--config-file", os.fspath(ROOT / "pyproject.toml")])
    assert status == 0, out + err
