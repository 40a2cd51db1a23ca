"""The import graph reads like the pipeline (docs/conventions.md): model -> trim -> linearize ->
sweep / mpc / analysis -> plots -> cli, each layer importing only its own and earlier layers.

Read from the AST of every module (nothing is imported): no module imports from a later layer,
none imports the package root ``hsv_casadi`` (it is the user's entry point, not a dependency),
there are no import cycles among modules, and the CLI imports only public names. The checker
is itself tested on synthetic bad imports, so that a violation cannot pass unseen.
"""

from __future__ import annotations

import ast
import functools
from collections.abc import Set as AbstractSet
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "hsv_casadi"

#: The layers, earliest first: (name, modules and packages). A module belongs to the layer of its
#: longest listed prefix; every module must have one.
LAYERS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("base", ("hsv_casadi.version", "hsv_casadi.errors", "hsv_casadi.units", "hsv_casadi.frozen",
              "hsv_casadi.parameters", "hsv_casadi.case_file", "hsv_casadi.atmosphere", "hsv_casadi.flight",
              "hsv_casadi.codegen", "hsv_casadi.reciprocals", "hsv_casadi.output", "hsv_casadi.threads",
              "hsv_casadi.names")),
    ("model", ("hsv_casadi.model", "hsv_casadi.analytic")),
    ("trim", ("hsv_casadi.trim", "hsv_casadi.maneuver")),
    ("linearize", ("hsv_casadi.linearize", "hsv_casadi.derivatives", "hsv_casadi.statespace")),
    ("analysis", ("hsv_casadi.analysis", "hsv_casadi.sweep", "hsv_casadi.mpc", "hsv_casadi.schedule",
                  "hsv_casadi.simulate", "hsv_casadi.montecarlo")),
    ("plots", ("hsv_casadi.plots",)),
    ("api", ("hsv_casadi",)),  # the package root: imports the layers below, imported by nothing inside
    ("cli", ("hsv_casadi.cli", "hsv_casadi.__main__")),
)
ROOT = "hsv_casadi"


def package_sources(root: Path = PACKAGE) -> dict[str, str]:
    """Module name -> source of every module of the package (a package is its ``__init__``)."""
    out = {}
    for path in sorted(root.rglob("*.py")):
        parts = list(path.relative_to(root.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        out[".".join(parts)] = path.read_text(encoding="utf-8")
    return out


def layer_of(module: str) -> int:
    best, index = "", -1
    for i, (_, prefixes) in enumerate(LAYERS):
        for prefix in prefixes:
            if (module == prefix or module.startswith(prefix + ".")) and len(prefix) > len(best):
                best, index = prefix, i
    return index


def _type_checking_nodes(tree: ast.AST) -> set[int]:
    """ids of the nodes under ``if TYPE_CHECKING:`` (imports for annotations only, never executed)."""
    out: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            out.update(id(n) for stmt in node.body for n in ast.walk(stmt))
    return out


def imports(module: str, source: str, modules: AbstractSet[str]) -> list[tuple[int, str, str, bool]]:
    """(line, imported module of the package, name imported from it or "", only for type checking)."""
    tree = ast.parse(source)
    typing_only = _type_checking_nodes(tree)
    package = module if source and module in modules and _is_package(module, modules) else module.rpartition(".")[0]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name, "", id(node) in typing_only) for a in node.names
                    if a.name.split(".")[0] == ROOT]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:  # relative: from the module's package upwards
                anchor = package.split(".")
                anchor = anchor[:len(anchor) - node.level + 1]
                base = ".".join([*anchor, base] if base else anchor)
            if base.split(".")[0] != ROOT:
                continue
            for alias in node.names:
                sub = f"{base}.{alias.name}"
                if base == ROOT:  # from hsv_casadi import X runs the package root, submodule X or not
                    out.append((node.lineno, ROOT, alias.name, id(node) in typing_only))
                elif sub in modules:  # from hsv_casadi.sweep import runner: the module runner
                    out.append((node.lineno, sub, "", id(node) in typing_only))
                else:
                    out.append((node.lineno, base, alias.name, id(node) in typing_only))
    return out


@functools.cache
def _imports_of(module: str, source: str, modules: frozenset[str]) -> tuple[tuple[int, str, str, bool], ...]:
    """:func:`imports`, parsed once per module, source and package (the checks below see the same
    sources again and again, each with one module changed)."""
    return tuple(imports(module, source, set(modules)))


def _is_package(module: str, modules: AbstractSet[str]) -> bool:
    return any(m.startswith(module + ".") for m in modules)


def _resolve(name: str, modules: AbstractSet[str]) -> str:
    while name and name not in modules:
        name = name.rpartition(".")[0]
    return name


def violations(sources: dict[str, str]) -> list[str]:
    """Every breach of the layer order, every import of the package root and every import cycle."""
    modules = frozenset(sources)
    found = []
    edges: dict[str, set[str]] = {m: set() for m in modules}
    for module, source in sorted(sources.items()):
        mine = layer_of(module)
        if mine < 0:
            found.append(f"{module}: in no layer; give it one in tests/test_layers.py")
            continue
        for line, target, name, typing_only in _imports_of(module, source, modules):
            where = f"{module}:{line}"
            if target == ROOT and module != ROOT:
                spelled = f"from hsv_casadi import {name}" if name else "import hsv_casadi"
                found.append(f"{where}: imports the package root ({spelled})")
                continue
            target = _resolve(target, modules)
            if not target or target == module:
                continue
            theirs = layer_of(target)
            if theirs > mine:
                found.append(f"{where}: {module} ({LAYERS[mine][0]}) imports {target} ({LAYERS[theirs][0]}), "
                             "a later layer")
            if not typing_only:
                edges[module].add(target)
    found += [f"import cycle: {' -> '.join(c)}" for c in _cycles(edges)]
    return found


def _cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """One cycle through each strongly connected component of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(edges[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                components.append(sorted(component))

    for v in sorted(edges):
        if v not in index:
            visit(v)
    cycles = []
    for component in components:  # the shortest way inside the component from its first module back
        members, start = set(component), component[0]
        came_from: dict[str, str] = {}  # breadth first: module -> the module that imports it
        frontier = [start]
        while start not in came_from:
            reached = []
            for v in frontier:
                for w in sorted(edges[v] & members):
                    if w not in came_from:
                        came_from[w] = v
                        reached.append(w)
            frontier = reached
        path = [start]
        while came_from[path[-1]] != start:
            path.append(came_from[path[-1]])
        cycles.append([start, *reversed(path[1:]), start])
    return cycles


def _public_names(source: str) -> set[str] | None:
    """The module's ``__all__`` (None: it has none)."""
    for node in ast.parse(source).body:
        if isinstance(node, (ast.Assign, ast.AnnAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            if any(isinstance(t, ast.Name) and t.id == "__all__" for t in targets) and node.value is not None:
                return {ast.literal_eval(e) for e in node.value.elts}  # type: ignore[attr-defined]
    return None


def private_imports(sources: dict[str, str], importer: str = "hsv_casadi.cli") -> list[str]:
    """Names the ``importer`` package takes from elsewhere in the package that are not public:
    a leading underscore, or missing from the source module's ``__all__``."""
    modules = frozenset(sources)
    found = []
    for module, source in sorted(sources.items()):
        if not (module == importer or module.startswith(importer + ".")):
            continue
        for line, target, name, _ in _imports_of(module, source, modules):
            if not name or target.startswith(importer):
                continue
            public = _public_names(sources.get(target, ""))
            if (name not in public) if public is not None else name.startswith("_"):
                found.append(f"{module}:{line}: imports {target}.{name}, not a public name of {target}")
    return found


# --- the package --------------------------------------------------------------------------

def test_every_module_has_a_layer_and_imports_follow_the_pipeline():
    assert violations(package_sources()) == []


def test_the_cli_imports_only_public_names():
    assert private_imports(package_sources()) == []


# --- the checker, on synthetic bad imports -------------------------------------------------

@pytest.fixture(scope="module")
def sources():
    return package_sources()


def _with(sources: dict[str, str], module: str, line: str) -> dict[str, str]:
    return {**sources, module: sources[module] + "\n" + line + "\n"}


def test_checker_sees_a_later_layer(sources):
    bad = _with(sources, "hsv_casadi.trim.spec", "from hsv_casadi.cli import main")
    found = violations(bad)
    assert any("hsv_casadi.trim.spec" in v and "hsv_casadi.cli (cli), a later layer" in v for v in found), found


def test_checker_sees_a_function_local_import_of_a_later_layer(sources):
    local = "def f():\n    from hsv_casadi.sweep import runner\n    return runner"
    bad = _with(sources, "hsv_casadi.model.aero", local)
    assert any("hsv_casadi.model.aero" in v and "hsv_casadi.sweep.runner (analysis)" in v for v in violations(bad))


def test_checker_sees_an_import_of_the_package_root(sources):
    for line in ("import hsv_casadi", "from hsv_casadi import trim", "import hsv_casadi as hsv"):
        bad = _with(sources, "hsv_casadi.linearize", line)
        assert any("hsv_casadi.linearize" in v and "package root" in v for v in violations(bad)), line


def test_checker_sees_a_cycle_within_a_layer(sources):
    bad = _with(sources, "hsv_casadi.units", "from hsv_casadi.case_file import load_case")
    bad = _with(bad, "hsv_casadi.case_file", "from hsv_casadi.units import parse_quantity")
    cycles = [v for v in violations(bad) if v.startswith("import cycle")]
    assert any("hsv_casadi.case_file" in c and "hsv_casadi.units" in c for c in cycles), cycles


def test_checker_ignores_type_checking_imports_for_cycles_but_not_for_layers(sources):
    guarded = "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from hsv_casadi.plots.figures import new_figure"
    bad = _with(sources, "hsv_casadi.output.atomic", guarded)
    assert any("hsv_casadi.output.atomic" in v and "(plots), a later layer" in v for v in violations(bad))


def test_checker_wants_a_layer_for_every_module(sources):
    assert layer_of("hsv_casadi.somewhere_new") == LAYERS.index(("api", ("hsv_casadi",)))  # the root's prefix
    assert layer_of("elsewhere") == -1
    assert violations({**sources, "elsewhere": ""}) == ["elsewhere: in no layer; give it one in tests/test_layers.py"]


def test_checker_sees_private_names_in_the_cli(sources):
    bad = _with(sources, "hsv_casadi.cli.trim", "from hsv_casadi.plots.figures import _private")
    assert any("hsv_casadi.plots.figures._private" in v for v in private_imports(bad))
    bad = _with(sources, "hsv_casadi.cli.trim", "from hsv_casadi.plots.envelope import _HATCHES, Path")
    found = private_imports(bad)
    assert any("._HATCHES" in v for v in found) and any(".Path, not a public name" in v for v in found), found
