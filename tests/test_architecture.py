"""The package's layers (ARCHITECTURE.md): a walk of every import statement of forcepos/, module-level and inside functions.

Layers, bottom to top: the maths (plant, parts, loop, design, analysis, simulation, ...), the
library's tools on it (designs, search, sampling, montecarlo, statistics, parallel), the study
(forcepos.study), drawing (forcepos.plots), the explorers (forcepos.widgets), the report
(forcepos.report) and the command line. A layer imports only layers below it; plots know no
study; nothing forms an import circle; ``import forcepos`` loads the library only.
"""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "forcepos"

#: The library's tools: built on the maths, never imported by it.
TOOLS = {"designs", "search", "sampling", "montecarlo", "statistics", "parallel"}

#: What each layer may import besides itself (``library`` is the maths and the tools).
ALLOWED = {
    "maths": {"maths"},
    "tools": {"maths", "tools"},
    "study": {"maths", "tools", "study"},
    "plots": {"maths", "tools", "plots"},
    "widgets": {"maths", "tools", "study", "plots", "widgets"},
    "report": {"maths", "report"},
    "cli": {"maths", "tools", "study", "plots", "widgets", "report", "cli"},
}


def module_name(path: Path) -> str:
    parts = ["forcepos", *path.relative_to(PACKAGE).with_suffix("").parts]
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def layer(module: str) -> str:
    parts = module.split(".")
    if len(parts) == 1:
        return "maths"  # forcepos/__init__.py: the library's face
    head = parts[1]
    if head in ("study", "plots", "widgets", "report"):
        return head
    if head in ("cli", "__main__"):
        return "cli"
    return "tools" if head in TOOLS else "maths"


MODULES = {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def imports_of(module: str) -> set:
    """Every forcepos module ``module`` imports, anywhere in its code (``from . import x``
    counts as an import of the submodule ``x``)."""
    path = MODULES[module]
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.split(".")[0] == "forcepos"}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target.split(".")[0] != "forcepos":
                continue
            if not (module + ".").startswith(target + "."):  # not its own, running package
                out.add(target)
            for a in node.names:  # a submodule imported by name
                if f"{target}.{a.name}" in MODULES:
                    out.add(f"{target}.{a.name}")
    # a module's import of its own package's face is not an edge to itself
    return {m for m in out if m in MODULES and m != module}


GRAPH = {m: imports_of(m) for m in MODULES}


def parents(module: str) -> list:
    """The packages whose ``__init__`` runs first when ``module`` is imported."""
    parts = module.split(".")
    return [".".join(parts[:i]) for i in range(1, len(parts))]


def test_the_walk_sees_the_package():
    assert len(MODULES) > 60
    assert "forcepos.analysis.bounds" in GRAPH["forcepos.loop"]
    assert "forcepos.loop" in GRAPH["forcepos.shortcuts"]


def test_no_import_circle():
    # Tarjan's strongly connected components; importing a.b.c runs the __init__ of a.b first
    # (unless a.b is the importer's own package, whose __init__ is already running), so an
    # import of a module is an import of its packages too
    graph = {}
    for a, targets in GRAPH.items():
        edges = set()
        for b in targets:
            edges.add(b)
            edges |= {p for p in parents(b) if not (a + ".").startswith(p + ".") and p != a}
        graph[a] = edges
    index, low, stack, on, circles = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            scc = []
            while True:
                w = stack.pop()
                on.discard(w)
                scc.append(w)
                if w == v:
                    break
            if len(scc) > 1:
                circles.append(sorted(scc))

    for v in graph:
        if v not in index:
            visit(v)
    assert not circles, f"import circles: {circles}"


@pytest.mark.parametrize("module", sorted(MODULES))
def test_each_layer_imports_only_the_layers_below(module):
    mine = layer(module)
    wrong = sorted(m for m in GRAPH[module] if layer(m) not in ALLOWED[mine])
    assert not wrong, f"{module} ({mine}) imports {wrong}"


def test_the_maths_never_import_the_tools_or_the_study():
    maths = [m for m in MODULES if layer(m) == "maths"]
    for m in maths:
        above = sorted(t for t in GRAPH[m] if layer(t) != "maths")
        assert not above, f"{m} imports {above}"


def test_import_forcepos_loads_the_library_only():
    code = (
        "import sys, forcepos\n"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in "
        "('pandas', 'dask', 'distributed', 'ipywidgets', 'ipympl', 'tqdm', 'jupyterlab')"
        " or m.startswith(('forcepos.study', 'forcepos.plots', 'forcepos.widgets', "
        "'forcepos.report', 'forcepos.montecarlo', 'forcepos.parallel')))\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout.strip()
    assert out == "", f"import forcepos also imported: {out}"


def test_every_module_opens_with_a_docstring_and_declares_all():
    for module, path in MODULES.items():
        tree = ast.parse(path.read_text())
        doc = ast.get_docstring(tree)
        assert doc and doc.strip(), f"{module}: no module docstring"
        if path.name in ("__main__.py",):
            continue
        names = {
            t.id
            for node in tree.body
            if isinstance(node, ast.Assign)
            for t in node.targets
            if isinstance(t, ast.Name)
        }
        assert "__all__" in names, f"{module}: no __all__"


def test_no_module_imports_another_modules_underscore_names():
    for module, path in MODULES.items():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and (
                node.level or node.module.startswith("forcepos")
            ):
                private = [
                    a.name
                    for a in node.names
                    if a.name.startswith("_") and not a.name.endswith("__")  # __version__
                ]
                assert not private, f"{module} imports {private} from {node.module}"


def test_the_tests_mirror_the_package():
    # Each test subdirectory is a subpackage of forcepos, and each test basename is unique
    # (pytest imports them by basename).
    tests = Path(__file__).resolve().parent
    subpackages = {p.parent.name for p in PACKAGE.glob("*/__init__.py")}
    directories = {p.name for p in tests.iterdir() if p.is_dir() and any(p.glob("test_*.py"))}
    assert directories <= subpackages, directories - subpackages
    assert {"analysis", "simulation", "study", "widgets", "plots", "report"} <= directories
    names = [p.name for p in tests.rglob("test_*.py")]
    assert len(names) == len(set(names)), sorted(n for n in names if names.count(n) > 1)
