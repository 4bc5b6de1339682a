"""The package's import graph is one-way (issue #12).

Every module of ``trackkit`` and ``sim2d`` belongs to one layer of
:data:`LAYERS`, and imports only modules of its own layer or below, at the top
of the file, inside a function, under ``TYPE_CHECKING`` or through an
``importlib.import_module("...")`` string alike. No two modules import each
other, directly or round a longer circle. The graph is read from the source
(``ast``), nothing is imported.

Library errors speak in the library's terms: no ``InputError`` message outside
``trackkit/cli`` names a command-line option (``--fps``); the error names the
parameter (``param="fps"``) and the command line shows its option instead.
"""

from __future__ import annotations

import ast
import re
from dataclasses import dataclass
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
PACKAGES = ("trackkit", "sim2d")
NOT_CODE = ("datasets", "protocols", "data")  # the package's data folders (links to the repo's)

#: Layers, lowest first: a module imports only from its own layer and the layers before it.
#: A module belongs to the longest prefix listed (``sim2d.paper`` is a report, ``sim2d.world`` physics).
LAYERS: tuple[tuple[str, ...], ...] = (
    # 0 foundation: errors, files, constants, bundled data, processes; the package root
    # itself only as a target (``from trackkit import __version__``)
    ("trackkit", "trackkit.errors", "trackkit.atomic", "trackkit.constants", "trackkit.bundled",
     "trackkit.ranges", "trackkit.procs", "trackkit.quiet", "trackkit.timeaxis"),
    # 1 trial / config / schema, and what a loaded robot is made of
    ("trackkit.trial", "trackkit.config", "trackkit.schema", "trackkit.geometry", "trackkit.summary"),
    # 2 readers and the robot's parts
    ("trackkit.io", "trackkit.control", "trackkit.propeller", "trackkit.motor"),
    # 3 analysis, vision, the simulator
    ("trackkit.analysis", "trackkit.vision", "trackkit.dyno", "sim2d"),
    # 4 fit, batch, report (sim2d's paper table and demo part are reports)
    ("trackkit.fitting", "trackkit.batch", "trackkit.report", "trackkit.viz", "trackkit.describe",
     "sim2d.paper", "sim2d.report", "sim2d.yaw_report"),
    # 5 the demo and the Python API
    ("trackkit.demo", "trackkit.api"),
    # 6 the command line
    ("trackkit.cli", "trackkit.__main__"),
)  # fmt: skip

#: Imports allowed against the layer order, each with its reason. Keep it short.
ALLOWED_UPWARD: dict[tuple[str, str], str] = {
    # PEP 562: the package root names the API's functions and imports trackkit.api on
    # first use only, so `import trackkit` stays light and nothing below imports the API.
    ("trackkit", "trackkit.api"): "lazy top-level API",
}


@dataclass(frozen=True)
class Import:
    """One import of a package module: who imports what, and where."""

    importer: str
    target: str
    where: str  # file:line
    in_function: bool
    type_checking: bool


def _module_files() -> dict[str, Path]:
    files = {}
    for package in PACKAGES:
        for path in sorted((REPO / package).rglob("*.py")):
            rel = path.relative_to(REPO)
            if any(part in NOT_CODE for part in rel.parts[1:-1]):
                continue
            parts = list(rel.with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            files[".".join(parts)] = path
    return files


MODULES = _module_files()
TREES = {module: ast.parse(path.read_text(encoding="utf-8"), str(path)) for module, path in MODULES.items()}


def _resolve(importer: str, node: ast.ImportFrom) -> str:
    if not node.level:
        return node.module or ""
    base = importer.split(".")
    if MODULES[importer].name != "__init__.py":
        base = base[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _owner(name: str) -> str | None:
    """The package module that ``name`` (a module, or a name inside one) lives in."""
    while name:
        if name in MODULES:
            return name
        name = name.rpartition(".")[0]
    return None


class _Collector(ast.NodeVisitor):
    def __init__(self, module: str) -> None:
        self.module = module
        self.functions = 0
        self.type_checking = 0
        self.found: list[Import] = []
        self.external: set[str] = set()  # third-party and stdlib modules imported at the top

    def _add(self, name: str, node: ast.AST) -> None:
        target = _owner(name)
        if target is None and not (self.functions or self.type_checking) and name:
            self.external.add(name)
        if target is not None and target != self.module:
            where = f"{MODULES[self.module].relative_to(REPO)}:{getattr(node, 'lineno', 0)}"
            self.found.append(Import(self.module, target, where, self.functions > 0, self.type_checking > 0))

    def visit_FunctionDef(self, node: ast.FunctionDef | ast.AsyncFunctionDef) -> None:
        self.functions += 1
        self.generic_visit(node)
        self.functions -= 1

    visit_AsyncFunctionDef = visit_FunctionDef

    def visit_If(self, node: ast.If) -> None:
        test = ast.unparse(node.test)
        if test in ("TYPE_CHECKING", "typing.TYPE_CHECKING"):
            self.type_checking += 1
            for child in node.body:
                self.visit(child)
            self.type_checking -= 1
            for child in node.orelse:
                self.visit(child)
        else:
            self.generic_visit(node)

    def visit_Import(self, node: ast.Import) -> None:
        for alias in node.names:
            self._add(alias.name, node)

    def visit_ImportFrom(self, node: ast.ImportFrom) -> None:
        base = _resolve(self.module, node)
        for alias in node.names:
            # `from trackkit.report import tables` imports the module trackkit.report.tables
            full = f"{base}.{alias.name}"
            self._add(full if full in MODULES else base, node)

    def visit_Call(self, node: ast.Call) -> None:
        func = ast.unparse(node.func)
        if func in ("importlib.import_module", "import_module") and node.args:
            arg = node.args[0]
            if isinstance(arg, ast.Constant) and isinstance(arg.value, str):
                self._add(arg.value, node)
        self.generic_visit(node)


def _imports() -> tuple[list[Import], dict[str, set[str]]]:
    found: list[Import] = []
    external: dict[str, set[str]] = {}
    for module in MODULES:
        collector = _Collector(module)
        collector.visit(TREES[module])
        found += collector.found
        external[module] = collector.external
    return found, external


IMPORTS, EXTERNAL = _imports()


def layer_of(module: str) -> int:
    """Index in :data:`LAYERS` of the longest prefix that names ``module``."""
    best, best_len = -1, -1
    for index, prefixes in enumerate(LAYERS):
        for prefix in prefixes:
            if (module == prefix or module.startswith(prefix + ".")) and len(prefix) > best_len:
                best, best_len = index, len(prefix)
    return best


def test_the_parser_sees_the_package() -> None:
    """A sanity check of the reader itself: it finds modules and the imports known to exist."""
    known = {"trackkit.config", "trackkit.cli.common", "sim2d.runner", "trackkit.report.section"}
    assert known <= set(MODULES)
    pairs = {(i.importer, i.target) for i in IMPORTS}
    assert ("sim2d.runner", "sim2d.world") in pairs  # top-level
    assert ("trackkit.demo", "trackkit.report.section") in pairs  # `from trackkit.report.section import`
    assert ("trackkit", "trackkit.api") in pairs  # TYPE_CHECKING and an import_module string
    assert any(i.in_function for i in IMPORTS) and any(i.type_checking for i in IMPORTS)


def test_every_module_has_a_layer() -> None:
    missing = sorted(m for m in MODULES if layer_of(m) < 0)
    assert not missing, f"place these modules in LAYERS: {missing}"


def test_no_upward_imports() -> None:
    upward = [
        f"{i.where}: {i.importer} (layer {layer_of(i.importer)}) imports {i.target} "
        f"(layer {layer_of(i.target)})"
        for i in IMPORTS
        if layer_of(i.target) > layer_of(i.importer) and (i.importer, i.target) not in ALLOWED_UPWARD
    ]
    assert not upward, "imports against the layer order:\n" + "\n".join(upward)


def test_allowed_upward_imports_are_still_needed() -> None:
    pairs = {(i.importer, i.target) for i in IMPORTS}
    assert set(ALLOWED_UPWARD) <= pairs, "drop the allow-list entries nothing uses any more"


def _cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for nxt in sorted(edges.get(node, ())):
            if nxt not in index:
                visit(nxt)
                low[node] = min(low[node], low[nxt])
            elif nxt in on_stack:
                low[node] = min(low[node], index[nxt])
        if low[node] == index[node]:
            component = []
            while True:
                top = stack.pop()
                on_stack.discard(top)
                component.append(top)
                if top == node:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for node in sorted(edges):
        if node not in index:
            visit(node)
    return found


def test_cycle_finder_finds_a_circle() -> None:
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []


@pytest.mark.parametrize("with_type_checking", [False, True], ids=["runtime", "with-TYPE_CHECKING"])
def test_no_import_cycles(with_type_checking: bool) -> None:
    edges: dict[str, set[str]] = {}
    for i in IMPORTS:
        if (i.importer, i.target) in ALLOWED_UPWARD or (i.type_checking and not with_type_checking):
            continue
        edges.setdefault(i.importer, set()).add(i.target)
    assert _cycles(edges) == []


#: Library modules whose errors still name command-line options: the tracker's, which
#: its owners are rewording this session (drop a file here once its errors name parameters).
FLAG_WORDING_PENDING: set[str] = set()
_FLAG = re.compile(r"(?<![\w-])--[a-z][a-z-]*")


def _flag_messages() -> dict[str, list[str]]:
    """Library ``InputError(...)`` calls whose message text names a ``--option``, by file."""
    found: dict[str, list[str]] = {}
    for module, path in MODULES.items():
        if layer_of(module) == len(LAYERS) - 1:  # the command line itself
            continue
        rel = str(path.relative_to(REPO))
        for node in ast.walk(TREES[module]):
            if not (isinstance(node, ast.Call) and ast.unparse(node.func).endswith("InputError")):
                continue
            texts = [n.value for n in ast.walk(node) if isinstance(n, ast.Constant)]
            if any(isinstance(t, str) and _FLAG.search(t) for t in texts):
                found.setdefault(rel, []).append(f"{rel}:{node.lineno}")
    return found


def test_the_flag_finder_sees_a_flag() -> None:
    assert _FLAG.search("expected --fps for an image sequence")
    assert not _FLAG.search("expected a frame rate, found -1 (x--y)") and not _FLAG.search("a -- b")


def test_library_errors_name_parameters_not_options() -> None:
    found = _flag_messages()
    wrong = [site for rel, sites in found.items() if rel not in FLAG_WORDING_PENDING for site in sites]
    assert not wrong, "library errors naming command-line options (use param=...):\n" + "\n".join(wrong)


#: Packages slow to import (or optional): a function may import them, or a package module
#: that imports them, only when it needs them. ``scipy.constants`` is not among them.
HEAVY = ("matplotlib", "rerun", "pymunk", "cv2", "pandas", "pyarrow", "dask", "distributed", "ahrs",
         "imufusion", "skimage", "scipy.optimize", "scipy.signal", "scipy.stats", "scipy.integrate",
         "scipy.interpolate", "scipy.ndimage")  # fmt: skip

#: Files whose light in-function imports their owners (tracker, simulator) are
#: reworking this session; every other library file imports at the top what is light.
LAZY_PENDING = {"sim2d", "trackkit/vision", "trackkit/report/track.py"}


def _loads(module: str) -> set[str]:
    """The heavy packages that importing ``module`` loads (its top-level imports, transitively)."""
    seen: set[str] = set()
    todo = [module]
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        seen.add(name)
        parts = name.split(".")
        todo += [".".join(parts[:k]) for k in range(1, len(parts)) if ".".join(parts[:k]) in MODULES]
        todo += [i.target for i in IMPORTS if i.importer == name and not (i.in_function or i.type_checking)]
    return {h for m in seen for ext in EXTERNAL[m] for h in HEAVY if ext == h or ext.startswith(h + ".")}


def test_heavy_closure_sees_what_a_module_loads() -> None:
    assert "matplotlib" in _loads("trackkit.report.propeller")  # `from matplotlib.figure import Figure`
    assert "pymunk" in _loads("sim2d.runner")  # through sim2d.world
    assert _loads("trackkit.errors") == set()


#: Modules that import the library lazily by design, and why.
LAZY_BY_DESIGN = {
    # the façade over every subsystem: each entry point imports its own on first use, so that
    # tk.load_protocol does not load the dyno, fit and compare stacks (~0.2 s of module code)
    "trackkit/api.py": "one subsystem per entry point",
}


def test_in_function_imports_are_for_heavy_packages() -> None:
    """A library function imports a package module lazily only if that loads a heavy package.

    The command line (its own layer) imports the library lazily to start fast, and is not checked.
    """
    light = []
    for i in IMPORTS:
        where = i.where.split(":")[0]
        if not i.in_function or layer_of(i.importer) == len(LAYERS) - 1:
            continue
        if where in LAZY_BY_DESIGN or any(where == p or where.startswith(p + "/") for p in LAZY_PENDING):
            continue
        if not _loads(i.target) - _loads(i.importer):
            light.append(f"{i.where}: {i.target} (loads nothing heavy the module has not already loaded)")
    assert not light, "import these at the top of the file:\n" + "\n".join(light)
