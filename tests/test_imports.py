"""Where the package's modules meet: every module stands on its floor and imports only from the
floors below it (docs/architecture.md, "The floors"), no private name crosses a module boundary,
the private modules keep to their roles, and the import graph has no cycle.

The sources are parsed (``ast``), not imported, so a test here cannot be fooled by what a module
does at import time, and every finding names the file and line.

Rules, as the developers' guide states them:

* The floors of docs/architecture.md ("The floors", "What each floor may import"): ``FLOORS``
  below lists them from the bottom up, each with its modules in order.  A module imports only
  from a lower floor, or from a module listed before it on its own floor; the modules of one
  subpackage (``dynamics``, ``figures``, ``report``) import one another freely, the cycle rule
  keeping them in order.  A module of the package that no floor names fails the test, so a new
  module is placed on its floor when it is written.
* A name with a leading underscore (``_search``, ``_Search``; dunders such as ``__version__``
  are public) belongs to the module that defines it.  No other bumpyline module imports it
  (``from .phase import _Search``) or reaches it as an attribute of the module
  (``phase._Search``, ``getattr(phase, "_Search")``).
* A module whose own name starts with an underscore is private to the *package*: any
  bumpyline module may import it and use its public names (``from ._kernel import advance``,
  ``from .figures import _common``), but nothing outside the package should, and its own
  underscored names are private to it like any other module's.  Two families have a fixed
  role:

  - ``_kernel*.py`` hold the compiled (numba) code.  They import nothing from the package but
    one another (a 3D kernel reuses the pieces of the 2D one by their public names), so the
    hot loop never depends on the Python layer above it.
  - ``_cli_*.py`` are the parts of the ``bumpyline`` command.  Only ``cli.py``, which builds
    the parser in one place, imports them, and they import nothing from ``cli.py`` (shared
    option helpers live in ``_cli_common.py``), so the command has no import cycle.
* The package's import graph (module-level and function-level imports alike) has no cycle.
* A subpackage that keeps its code in private modules (``dynamics/_orbits.py``,
  ``report/_claims.py``) is reached through the package: every public name those modules
  define is in the package's ``__all__`` or is a helper another module of the subpackage
  imports.  The studies of ``dynamics`` read the section through the engine
  (``engine.section_rows``), never through a kernel's column constants.
* A module fits on a reader's screen in a few pages: none is over 1200 lines (the compiled
  kernels excepted while they are being split into shared pieces).
"""

from __future__ import annotations

import ast
import functools
from dataclasses import dataclass
from pathlib import Path

import bumpyline

PACKAGE = "bumpyline"
ROOT = Path(bumpyline.__file__).resolve().parent


def _module_name(path: Path) -> str:
    rel = path.relative_to(ROOT.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


MODULES = {_module_name(p): p for p in sorted(ROOT.rglob("*.py"))}


@functools.cache
def _tree(path: Path) -> ast.Module:
    """The parsed source of a module (each file is parsed once per session: the rules below
    walk every module several times)."""
    return ast.parse(path.read_text(), filename=str(path))


def _is_private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def _is_package(module: str) -> bool:
    return MODULES[module].name == "__init__.py"


def _resolve(current: str, level: int, target: str | None) -> str:
    """The absolute name of ``from <level dots><target> import ...`` written in `current`."""
    if level == 0:
        return target or ""
    base = current.split(".")
    if not _is_package(current):
        base = base[:-1]
    base = base[: len(base) - (level - 1)]
    return ".".join(base + ([target] if target else []))


@dataclass(frozen=True)
class Finding:
    module: str
    line: int
    text: str

    def __str__(self) -> str:
        return f"{MODULES[self.module].relative_to(ROOT.parent)}:{self.line}: {self.text}"


@dataclass(frozen=True)
class Import:
    """One imported bumpyline module (``module``) or name from one (``name``)."""

    importer: str
    line: int
    module: str
    name: str | None  # None: the module itself was imported


def imports_of(module: str) -> list[Import]:
    """Every import of a bumpyline module or name by `module`, wherever it is written."""
    tree = _tree(MODULES[module])
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.name == PACKAGE or a.name.startswith(PACKAGE + "."):
                    out.append(Import(module, node.lineno, a.name, None))
        elif isinstance(node, ast.ImportFrom):
            source = _resolve(module, node.level, node.module)
            if not (source == PACKAGE or source.startswith(PACKAGE + ".")):
                continue
            for a in node.names:
                sub = f"{source}.{a.name}"
                if sub in MODULES:  # `from . import phase`: a module, not a name
                    out.append(Import(module, node.lineno, sub, None))
                else:
                    out.append(Import(module, node.lineno, source, a.name))
    return out


def _module_aliases(module: str) -> dict[str, str]:
    """Local names bound to bumpyline modules in `module` (``from . import phase as ph``:
    {"ph": "bumpyline.phase"}), from every import in the file."""
    tree = _tree(MODULES[module])
    names = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.name in MODULES and a.asname:
                    names[a.asname] = a.name
        elif isinstance(node, ast.ImportFrom):
            source = _resolve(module, node.level, node.module)
            for a in node.names:
                if f"{source}.{a.name}" in MODULES:
                    names[a.asname or a.name] = f"{source}.{a.name}"
    return names


def private_crossings() -> list[Finding]:
    """Every underscored name one bumpyline module takes from another."""
    found = []
    for module in MODULES:
        for imp in imports_of(module):
            if imp.name is not None and _is_private(imp.name) and imp.module != module:
                found.append(Finding(module, imp.line,
                                     f"imports {imp.name} from {imp.module}"))
        aliases = _module_aliases(module)
        tree = _tree(MODULES[module])
        for node in ast.walk(tree):
            target = attr = None
            if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name):
                target, attr = node.value.id, node.attr
            elif (isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
                  and node.func.id in ("getattr", "hasattr", "setattr") and len(node.args) >= 2
                  and isinstance(node.args[0], ast.Name)
                  and isinstance(node.args[1], ast.Constant)
                  and isinstance(node.args[1].value, str)):
                target, attr = node.args[0].id, node.args[1].value
            if target in aliases and _is_private(attr) and aliases[target] != module \
                    and f"{aliases[target]}.{attr}" not in MODULES:
                found.append(Finding(module, node.lineno,
                                     f"uses {target}.{attr} ({aliases[target]})"))
    return found


def graph() -> dict[str, set[str]]:
    """module -> the bumpyline modules it imports (a package's ``__init__`` counts as the
    package; importing a name from a package counts as importing the package)."""
    return {m: {i.module for i in imports_of(m)} - {m} for m in MODULES}


def find_cycle(edges: dict[str, set[str]]) -> list[str] | None:
    """One cycle of the graph as a list of modules (first = last), or None."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m):
        state[m] = 1
        stack.append(m)
        for n in sorted(edges.get(m, ())):
            if state.get(n) == 1:
                return stack[stack.index(n):] + [n]
            if n not in state:
                got = visit(n)
                if got:
                    return got
        stack.pop()
        state[m] = 2
        return None

    for m in sorted(edges):
        if m not in state:
            got = visit(m)
            if got:
                return got
    return None


def _short(m: str) -> str:
    return m.rsplit(".", 1)[-1]


#: The floors of docs/architecture.md, from the bottom up: (floor, its modules in order).  A
#: name ending in ``.*`` stands for a subpackage and every module in it.  ``_kernel_physics``
#: (the numba pieces both kernels share) and ``_driver`` (the chunk loop of both geometries)
#: have their floors before they exist.
FLOORS = (
    ("foundations", ("_version", "_json", "scenario")),
    ("kernel", ("_kernel_physics", "_kernel_pool", "_kernel_entry", "_kernel", "_kernel3d",
                "_kernel_dense", "_kernel_tables", "_kernel_warm")),
    ("record", ("line", "record", "_stats", "analysis", "theory")),
    ("engine", ("_driver", "codec", "plane", "engine")),
    ("views", ("plotting", "animate")),
    ("store", ("store",)),
    ("sweep", ("sweep", "phase")),
    ("dynamics", ("dynamics.*",)),
    ("figures", ("figures.*",)),
    ("report", ("report.*",)),
    ("cli", ("_cli_common", "_cli_run", "_cli_sweep", "_cli_dynamics", "_cli_figures", "cli")),
    ("package", ("",)),  # bumpyline/__init__.py: the names it re-exports, loaded on first use
)


def floor_of(module: str, floors=FLOORS) -> tuple[int, int, str] | None:
    """(floor, position on the floor, subpackage or "") of a bumpyline module, or None."""
    rel = module[len(PACKAGE) + 1:] if module.startswith(PACKAGE + ".") else ""
    if module != PACKAGE and not rel:
        return None
    for f, (_, names) in enumerate(floors):
        for k, name in enumerate(names):
            if name.endswith(".*"):
                pkg = name[:-2]
                if rel == pkg or rel.startswith(pkg + "."):
                    return f, k, pkg
            elif rel == name:
                return f, k, ""
    return None


def floor_violations(edges: dict[str, set[str]], floors=FLOORS) -> list[str]:
    """Every import of `edges` (module -> the modules it imports) that does not go down, and
    every module on no floor."""
    bad = [f"{m} is on no floor of docs/architecture.md" for m in sorted(edges)
           if floor_of(m, floors) is None]
    for m in sorted(edges):
        here = floor_of(m, floors)
        for n in sorted(edges[m]):
            there = floor_of(n, floors)
            if here is None or there is None:
                continue
            if there[2] and there[2] == here[2]:
                continue  # one subpackage's modules among themselves
            if there[:2] >= here[:2]:
                bad.append(f"{m} ({floors[here[0]][0]} floor) imports {n} "
                           f"({floors[there[0]][0]} floor)")
    return bad


# ---------------------------------------------------------------------- the checker itself
def test_the_floor_rule_fires_on_an_import_that_goes_up():
    floors = (("low", ("a", "b")), ("high", ("c", "sub.*")))
    edges = {"bumpyline.a": set(), "bumpyline.b": {"bumpyline.a"},
             "bumpyline.c": {"bumpyline.a", "bumpyline.b"},
             "bumpyline.sub": {"bumpyline.sub.x"}, "bumpyline.sub.x": {"bumpyline.sub"}}
    assert floor_violations(edges, floors) == []
    edges["bumpyline.a"] = {"bumpyline.b"}          # up its own floor's order
    edges["bumpyline.b"] = {"bumpyline.c"}          # up a floor
    edges["bumpyline.c"] = {"bumpyline.sub.x"}      # sideways, out of the subpackage
    edges["bumpyline.d"] = set()                    # on no floor
    assert floor_violations(edges, floors) == [
        "bumpyline.d is on no floor of docs/architecture.md",
        "bumpyline.a (low floor) imports bumpyline.b (low floor)",
        "bumpyline.b (low floor) imports bumpyline.c (high floor)",
        "bumpyline.c (high floor) imports bumpyline.sub.x (high floor)"]


def test_the_checker_sees_every_kind_of_crossing(tmp_path, monkeypatch):
    """The rules fire on a made-up package with one crossing of each kind (so a test that
    finds nothing in the real sources is not a test that cannot fail)."""
    pkg = tmp_path / PACKAGE
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("from .a import public\n__all__ = ['public']\n")
    (pkg / "a.py").write_text("def public(): pass\ndef _hidden(): pass\nclass _Hidden: pass\n"
                              "from . import b\n")
    (pkg / "b.py").write_text("from .a import _hidden\nfrom . import a as mod\n"
                              "def f():\n    from .sub import c\n    return mod._Hidden, "
                              "getattr(mod, '_hidden'), mod.public, c\n")
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "sub" / "c.py").write_text("from .. import a\nfrom ..a import __doc__\n"
                                      "x = a._Hidden\n")
    monkeypatch.setattr(f"{__name__}.ROOT", pkg)
    monkeypatch.setattr(f"{__name__}.MODULES", {_module_name(p): p
                                                for p in sorted(pkg.rglob("*.py"))})
    found = sorted(str(f).split(": ", 1)[1] for f in private_crossings())
    assert found == ["imports _hidden from bumpyline.a", "uses a._Hidden (bumpyline.a)",
                     "uses mod._Hidden (bumpyline.a)", "uses mod._hidden (bumpyline.a)"]
    cycle = find_cycle(graph())
    assert cycle is not None and cycle[0] == cycle[-1] and "bumpyline.a" in cycle


# ---------------------------------------------------------------------- the rules
def test_every_module_imports_only_from_the_floors_below_it():
    """docs/architecture.md, "The floors": the kernel at the bottom, the command at the top."""
    bad = floor_violations(graph())
    assert not bad, "imports that do not go down a floor (docs/architecture.md):\n" + "\n".join(bad)


def test_the_floors_list_the_modules_of_the_architecture_page():
    """Every floor and module ``FLOORS`` names is on the page, so the two say the same."""
    page = (Path(__file__).resolve().parents[1] / "docs" / "architecture.md").read_text()
    missing = [f"floor {name!r}" for name, _ in FLOORS if f"**{name}**" not in page.lower()]
    missing += [f"module {m!r}" for _, names in FLOORS for m in names
                if m and f"`{m.removesuffix('.*')}" not in page]
    assert not missing, missing


def test_no_private_name_crosses_a_module_boundary():
    found = private_crossings()
    assert not found, "private names used across modules:\n" + "\n".join(map(str, found))


def test_kernel_modules_import_nothing_but_kernel_modules():
    bad = [f"{MODULES[i.importer].name}:{i.line} imports {i.module}"
           for m in MODULES if _short(m).startswith("_kernel")
           for i in imports_of(m) if not _short(i.module).startswith("_kernel")]
    assert not bad, bad


def test_cli_parts_are_imported_by_cli_only_and_never_import_it():
    bad = []
    for m in MODULES:
        for i in imports_of(m):
            if _short(i.module).startswith("_cli_") and m != f"{PACKAGE}.cli" \
                    and not _short(m).startswith("_cli_"):
                bad.append(f"{MODULES[m].name}:{i.line} imports {i.module}")
            if _short(m).startswith("_cli_") and i.module == f"{PACKAGE}.cli":
                bad.append(f"{MODULES[m].name}:{i.line} imports {i.module}")
    assert not bad, bad


def test_the_import_graph_has_no_cycle():
    cycle = find_cycle(graph())
    assert cycle is None, "import cycle: " + " -> ".join(cycle)



def test_no_module_alias_reads_as_a_physics_symbol():
    """R is the ball's radius, r a line ball's, and C, F, K, T read as constants, forces,
    stiffnesses and times: a module imported under one capital letter (and digits) reads as
    physics.  The engine's alias of the kernel is left to the change that splits the kernel."""
    import re

    allowed = {("bumpyline.engine", "K")}
    bad = []
    for m in MODULES:
        for name, target in _module_aliases(m).items():
            if re.fullmatch(r"[A-Z][A-Z0-9]*", name) and (m, name) not in allowed:
                bad.append(f"{MODULES[m].name}: {target} as {name}")
    assert not bad, bad


def _defined_public(module: str) -> list[tuple[str, int]]:
    """The public top-level functions, classes and constants `module` defines."""
    tree = _tree(MODULES[module])
    out = []
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            out.append((node.name, node.lineno))
        elif isinstance(node, ast.Assign):
            out += [(t.id, node.lineno) for t in node.targets if isinstance(t, ast.Name)]
    return [(n, line) for n, line in out if not _is_private(n) and n != "__all__"]


def test_split_packages_export_what_their_private_modules_define():
    import importlib

    bad = []
    for package in (f"{PACKAGE}.dynamics", f"{PACKAGE}.report"):
        exported = set(importlib.import_module(package).__all__)
        parts = [m for m in MODULES if m.startswith(package + ".")]
        assert parts, f"{package} has no private modules"
        for part in parts:
            used = {i.name for other in parts if other != part
                    for i in imports_of(other) if i.module == part}
            bad += [f"{MODULES[part].relative_to(ROOT.parent)}:{line}: {name} is neither "
                    f"in {package}.__all__ nor used by another module of {package}"
                    for name, line in _defined_public(part)
                    if name not in exported and name not in used]
    assert not bad, "\n".join(bad)


def test_dynamics_reads_the_section_through_the_engine():
    bad = [f"{MODULES[i.importer].relative_to(ROOT.parent)}:{i.line} imports {i.module}"
           for m in MODULES if m == f"{PACKAGE}.dynamics" or m.startswith(f"{PACKAGE}.dynamics.")
           for i in imports_of(m) if _short(i.module).startswith("_kernel")]
    assert not bad, bad


def test_no_function_is_over_150_lines():
    """A kernel loop is a short composition of the shared pieces, and no function of the
    package outgrows what a reader takes in at once (docs/architecture.md)."""
    long = {}
    for m, p in MODULES.items():
        for node in ast.walk(ast.parse(p.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                n = node.end_lineno - node.lineno + 1
                if n > 150:
                    long[f"{m}.{node.name}"] = n
    assert not long, long


def test_no_module_is_over_1200_lines():
    excepted = {f"{PACKAGE}._kernel", f"{PACKAGE}._kernel3d"}
    long = {m: n for m, p in MODULES.items() if m not in excepted
            and (n := len(p.read_text().splitlines())) > 1200}
    assert not long, long
