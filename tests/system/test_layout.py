"""The package's layout (docs/design/layout.md), checked on the source: import graph, module
sizes, where scipy and matplotlib are imported, and the type check.

Imports are read with ``ast``, not by importing. The import graph counts every import a
module can run: at module level and inside functions and methods, but not the ones under
``if TYPE_CHECKING:`` (they never run), and the modules a module names by string for
``importlib.import_module`` (the facade's homes, the CLI's commands, the presets'
builders). "Module level" (for where scipy and matplotlib may be imported) means the
statements a module runs when it is imported.
"""

from __future__ import annotations

import ast
import functools
import re
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path

from conftest import ROOT

PACKAGE = ROOT / "odinc"
MAX_LINES = 600


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


class _Lazy(Mapping):
    """A mapping made on first use: every xdist worker collects this module, and only the
    one that runs its tests needs the parsed package (about 1.5 s of collection)."""

    def __init__(self, make: Callable[[], dict]) -> None:
        self._make, self._data = make, None

    def _made(self) -> dict:
        if self._data is None:
            self._data = self._make()
        return self._data

    def __getitem__(self, key):
        return self._made()[key]

    def __iter__(self):
        return iter(self._made())

    def __len__(self) -> int:
        return len(self._made())


MODULES = {_module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}
TREES = _Lazy(lambda: {name: ast.parse(path.read_text(encoding="utf-8"), str(path))
                       for name, path in MODULES.items()})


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


def _runnable(node: ast.AST) -> Iterator[ast.AST]:
    """Every node of ``node`` that can run: all of it (function bodies included) except the
    bodies of ``if TYPE_CHECKING:``. In source order, walked with a stack of its own (the
    recursive generator cost a second of the suite's collection)."""
    stack = [node]
    while stack:
        node = stack.pop()
        yield node
        if isinstance(node, ast.If) and _is_type_checking(node.test):
            stack.extend(reversed(node.orelse))
        else:
            stack.extend(reversed(list(ast.iter_child_nodes(node))))


def _imported(node: ast.AST) -> list[str]:
    """The modules an import statement names (``from a import b`` names ``a`` and, when it
    is one, the module ``a.b``)."""
    if isinstance(node, ast.Import):
        return [a.name for a in node.names]
    if isinstance(node, ast.ImportFrom) and node.module:
        return [node.module] + [f"{node.module}.{a.name}" for a in node.names]
    return []


#: A string that names an odinc module for import_module: "odinc.a.b" or "odinc.a.b:function".
_MODULE_STRING = re.compile(r"(odinc(?:\.\w+)+)(?::\w+)?")


def _named_by_string(tree: ast.Module) -> set[str]:
    """The modules a module that calls ``import_module`` names in its string constants."""
    if not any(isinstance(n, ast.Attribute | ast.Name) and getattr(n, "attr", getattr(n, "id", None))
               == "import_module" for n in ast.walk(tree)):
        return set()
    found = set()
    for n in ast.walk(tree):
        if isinstance(n, ast.Constant) and isinstance(n.value, str):
            m = _MODULE_STRING.fullmatch(n.value)
            if m:
                found.add(m.group(1))
    return found


#: The modules each module's import statements name, anywhere but ``if TYPE_CHECKING:``.
IMPORTED = _Lazy(lambda: {name: {m for node in _runnable(tree) for m in _imported(node)}
                          for name, tree in TREES.items()})


def _internal_imports(name: str) -> set[str]:
    """The odinc modules that ``name`` may import: anywhere in it but ``if TYPE_CHECKING:``."""
    out = _named_by_string(TREES[name]) | IMPORTED[name]
    return {m for m in out if m in MODULES and m != name}


GRAPH = _Lazy(lambda: {name: _internal_imports(name) for name in MODULES})


def test_the_graph_counts_imports_inside_functions():
    """The graph is not only the module-level one: pipeline imports replan inside
    compile_mission, and the facade names its homes by string."""
    assert "odinc.compiler.failures.replan" in GRAPH["odinc.compiler.pipeline"]
    assert "odinc.flight.montecarlo" in GRAPH["odinc.api"]
    assert "odinc.model.bulb" in GRAPH["odinc.mission.presets"]


def test_no_import_cycles():
    """Depth-first search for a back edge in the import graph."""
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


MAX_FUNCTION_LINES = 100


def test_no_function_body_over_100_lines():
    """A function's body, from its first statement after the docstring to its end, is at
    most 100 lines (issue #26: a long function runs several phases; split it by phase)."""
    long = {}
    for name, tree in TREES.items():
        for node in ast.walk(tree):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                body = node.body
                first = body[1] if len(body) > 1 and ast.get_docstring(node) is not None else body[0]
                lines = (node.end_lineno or node.lineno) - first.lineno + 1
                if lines > MAX_FUNCTION_LINES:
                    long[f"{name}.{node.name}"] = lines
    assert long == {}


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
# Layers, lowest first; a module imports only modules of a lower layer or of its own, with
# no exception. "base" is the package's root modules (the version, errors, _numeric,
# _record, _defaults); "api" is the facade and ``python -m odinc``. The model knows no file; the
# mission file is validated against the model's geometry (bulb, camera); the integrator
# knows the model only; the compiler flies schedules with the integrator; the flight level
# flies a CompiledMission; the report views results; the command line wires them up.
LAYERS = ("base", "model", "mission", "integrate", "compiler", "flight", "report", "cli", "api")
#: What each layer may import besides itself and base, where that is fewer than every lower
#: layer: the integrator knows the model only, the mission file no stage.
ONLY = {"integrate": {"model"}, "mission": {"model"}, "model": set()}


def _layer(name: str) -> str:
    parts = name.split(".")
    if len(parts) == 1 or parts[1] in ("_defaults", "_numeric", "_record", "errors"):
        return "base"
    if parts[1] in ("__main__", "api"):
        return "api"
    return parts[1]


def test_every_module_has_a_layer():
    assert {_layer(m) for m in MODULES} == set(LAYERS)


def test_dependencies_point_one_way():
    wrong = set()
    for m, deps in GRAPH.items():
        for d in deps:
            lm, ld = _layer(m), _layer(d)
            allowed = ONLY.get(lm, set(LAYERS)) | {lm, "base"}
            if LAYERS.index(ld) > LAYERS.index(lm) or ld not in allowed:
                wrong.add((m, d))
    assert wrong == set()


def test_no_two_subpackages_import_each_other():
    edges = {(m.split(".")[1], d.split(".")[1]) for m, deps in GRAPH.items() for d in deps
             if _layer(m) != "base" and _layer(d) != "base"}
    assert {(a, b) for a, b in edges if a != b and (b, a) in edges} == set()


def _imports_pydantic(name: str) -> bool:
    """Whether a module can run an import of pydantic or pydantic_core itself."""
    return any(m.split(".")[0] in ("pydantic", "pydantic_core") for m in IMPORTED[name])


@functools.cache
def _reaching_pydantic() -> frozenset[str]:
    """The modules that can import pydantic when they run: themselves, or through any
    odinc module they import (the closure of :data:`GRAPH`)."""
    reached = {m for m in MODULES if _imports_pydantic(m)}
    grown = True
    while grown:
        more = {m for m, deps in GRAPH.items() if m not in reached and deps & reached}
        reached |= more
        grown = bool(more)
    return frozenset(reached)


#: The file boundary of the compiler (docs/design/layout.md): build.py turns a Mission into
#: records, and the pipeline, whose compile_mission takes a Mission, hands it to build.py.
BUILD, PIPELINE = "odinc.compiler.build", "odinc.compiler.pipeline"


def test_only_build_reads_the_mission_models():
    """Every import counts, as in :data:`GRAPH` (functions too; not ``if TYPE_CHECKING:``):

    - of the compiler's modules, only build.py imports a mission module that can import
      pydantic (its models, their helpers): the others import from ``odinc.mission`` only
      modules that never import pydantic (``odinc.mission.limits``);
    - only the pipeline imports build.py;
    - so no compiler module but those two can reach pydantic at all, through any chain
      of imports.
    """
    compiler = {m for m in MODULES if _layer(m) == "compiler"}
    reaching = _reaching_pydantic()
    assert BUILD in reaching and "odinc.mission.schema" in reaching  # not vacuous
    assert "odinc.mission.limits" not in reaching
    assert {(m, d) for m in compiler for d in GRAPH[m]
            if _layer(d) == "mission" and d in reaching} <= {(BUILD, d) for d in GRAPH[BUILD]}
    assert {m for m in MODULES if BUILD in GRAPH[m] and _layer(m) == "compiler"} == {PIPELINE}
    assert sorted(compiler & reaching) == [BUILD, PIPELINE]


def test_the_integrator_works_without_a_mission():
    """The integrator level imports no mission, compiler or flight module (it flies arrays),
    and nothing below the flight level imports the flight level."""
    assert {d for m in MODULES if _layer(m) == "integrate" for d in GRAPH[m]
            if _layer(d) not in ("base", "model", "integrate")} == set()
    assert {(m, d) for m in MODULES for d in GRAPH[m] if _layer(d) == "flight"
            and LAYERS.index(_layer(m)) < LAYERS.index("flight")} == set()


# --- the layout note ---------------------------------------------------------------------


def _tree_in_the_layout_note() -> set[str]:
    """The module files the tree of docs/design/layout.md lists ("## The tree": an indented
    block, two spaces a level, a name ending in ``/`` or ``.py`` opening each entry)."""
    text = (ROOT / "docs" / "design" / "layout.md").read_text(encoding="utf-8")
    block = text.split("## The tree", 1)[1].split("\n## ", 1)[0]
    stack: list[str] = []
    files = set()
    for line in block.splitlines():
        if not line.startswith("    ") or not line.strip():
            continue
        body = line[4:]
        depth, token = (len(body) - len(body.lstrip(" "))) // 2, body.split()[0]
        if not token.endswith(("/", ".py")):
            continue  # a description's second line
        del stack[depth:]
        if token.endswith("/"):
            stack.append(token.rstrip("/"))
        else:
            files.add("/".join(stack + [token]))
    return files


def test_the_layout_note_lists_every_module_and_no_other():
    listed = _tree_in_the_layout_note()
    actual = {str(p.relative_to(ROOT)) for p in MODULES.values()
              if p.name != "__init__.py" or p.parent == PACKAGE}
    assert sorted(actual - listed) == [], "modules missing from docs/design/layout.md"
    assert sorted(listed - actual) == [], "docs/design/layout.md lists modules that do not exist"


#: Modules without a test file of their own, each with the reason (none carries logic that
#: its callers' tests would not reach more directly). Empty: every module has one.
WITHOUT_A_TEST_FILE: dict[str, str] = {}


def _test_files() -> dict[str, Path]:
    return {p.stem: p for p in (ROOT / "tests").rglob("test_*.py")}


def _own_test_file(module: Path, tests: dict[str, Path]) -> Path | None:
    """``tests/**/test_<stem>.py`` (a leading underscore dropped), or, where two modules
    share a stem, ``test_<package>_<stem>.py``, whose docstring names the module."""
    stem = module.stem.lstrip("_")
    for name in (f"test_{module.parent.name}_{stem}", f"test_{stem}"):
        if name in tests:
            return tests[name]
    return None


def test_every_module_has_a_test_file_named_after_it():
    """Issue #26, item 5: a maintainer who changes a module finds its tests in the file named
    after it (tests/unit/), besides the pipeline's in paper/ and system/. Every module but
    ``__init__``/``__main__`` (the version, the entry point) has one, or is listed with its
    reason in :data:`WITHOUT_A_TEST_FILE`; and the file names the module in its docstring
    (by path, dotted name or file name), so that a file of the same name about something
    else (tests/system/test_layout.py, this file, for compiler/shooting/layout.py) does not
    count."""
    tests = _test_files()
    missing, unnamed = [], []
    for module in sorted(PACKAGE.rglob("*.py")):
        rel = module.relative_to(ROOT).as_posix()
        if module.name in ("__init__.py", "__main__.py") or rel in WITHOUT_A_TEST_FILE:
            continue
        found = _own_test_file(module, tests)
        if found is None:
            missing.append(rel)
        else:
            dotted = ".".join(module.relative_to(ROOT).with_suffix("").parts)
            doc = ast.get_docstring(ast.parse(found.read_text(encoding="utf-8"))) or ""
            if rel not in doc and dotted not in doc and module.name not in doc:
                unnamed.append(f"{found.relative_to(ROOT)} does not name {rel}")
    assert missing == [], "modules without a test file named after them"
    assert unnamed == []
    stale = [m for m in WITHOUT_A_TEST_FILE if not (ROOT / m).exists()
             or _own_test_file(ROOT / m, tests) is not None]
    assert stale == [], "WITHOUT_A_TEST_FILE lists modules that are gone or have a file now"


# --- the type check ---------------------------------------------------------------------


def test_mypy_reports_no_error(mypy_run):
    """``mypy`` from the repository root, with pyproject.toml's [tool.mypy], is clean.

    In its own process (tests/conftest.py starts it when collection ends): run in this one
    (``mypy.api.run``), a first run without a cache left some 1.6 million objects alive,
    which every later full garbage collection of the suite walked (about 1 s each) and
    which took 5 s more to free when pytest ended."""
    status, output = mypy_run
    assert status == 0, output
