"""The package's layers read one way: the command depends on the library,
never the reverse. Every module of python/gplvm_ik is parsed (not imported)
and its imports of the package, at module level or inside a function, make
the import graph: it has no cycle, no library module imports a command-line
module (so none imports the one that defines CommandError), and only the
command-line modules import argparse."""

import ast
import pathlib
from typing import Dict, List, Optional, Set

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
SOURCE = ROOT / "python"
PACKAGE = "gplvm_ik"


def modules(source: pathlib.Path, package: str) -> Dict[str, pathlib.Path]:
    """Dotted name -> file of every module of ``package`` under ``source``
    (a package is its ``__init__``)."""
    out = {}
    for path in sorted((source / package).rglob("*.py")):
        parts = list(path.relative_to(source).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        out[".".join(parts)] = path
    return out


def _absolute(node: ast.ImportFrom, module: str, is_package: bool) -> str:
    """The module a ``from M import ...`` reads, relative levels resolved."""
    base = node.module or ""
    if node.level:  # from the module's own package, up level - 1
        here = module.split(".") if is_package else module.split(".")[:-1]
        here = here[:len(here) - (node.level - 1)]
        base = ".".join(here + ([base] if base else []))
    return base


def _bound_names(tree: ast.Module) -> Set[str]:
    """The names a module binds at its top level (defs, classes, assignments, imports)."""
    out: Set[str] = set()
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            out.add(node.name)
        elif isinstance(node, (ast.Import, ast.ImportFrom)):
            out.update((a.asname or a.name).split(".")[0] for a in node.names)
        elif isinstance(node, (ast.Assign, ast.AnnAssign)):
            for t in node.targets if isinstance(node, ast.Assign) else [node.target]:
                out.update(n.id for n in ast.walk(t) if isinstance(n, ast.Name))
    return out


def imported_modules(tree: ast.Module, module: str, is_package: bool, known=(), bound=None) -> List[str]:
    """The dotted names of the modules the file's imports read, anywhere in
    it. ``from P import N`` reads the submodule P.N when there is one (of
    ``known``), else P's ``__init__`` when P binds N there (``bound``: a
    package -> the names its ``__init__`` binds), else the submodule P.N (an
    extension module, such as _core)."""
    bound = bound or {}
    out: List[str] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = _absolute(node, module, is_package)
            for a in node.names:
                sub = f"{base}.{a.name}"
                out.append(sub if sub in known else base if a.name == "*" or a.name in bound.get(base, {a.name})
                           else sub)
    return out


def import_graph(source: pathlib.Path, package: str) -> Dict[str, Set[str]]:
    """Module -> the package's modules it imports anywhere in its file."""
    known = modules(source, package)
    trees = {name: ast.parse(path.read_text(encoding="utf-8"), str(path)) for name, path in known.items()}
    bound = {name: _bound_names(tree) for name, tree in trees.items() if known[name].name == "__init__.py"}
    return {name: {t for t in imported_modules(tree, name, known[name].name == "__init__.py", known, bound)
                   if t in known and t != name} for name, tree in trees.items()}


def find_cycle(graph: Dict[str, Set[str]]) -> Optional[List[str]]:
    """An import cycle of ``graph`` as [a, b, ..., a], or None."""
    state: Dict[str, int] = {}  # 1: on the current path, 2: done
    path: List[str] = []

    def visit(m: str) -> Optional[List[str]]:
        state[m] = 1
        path.append(m)
        for d in sorted(graph.get(m, ())):
            if state.get(d) == 1:
                return path[path.index(d):] + [d]
            if d not in state:
                found = visit(d)
                if found:
                    return found
        path.pop()
        state[m] = 2
        return None

    for m in sorted(graph):
        if m not in state:
            found = visit(m)
            if found:
                return found
    return None


def is_command_line(module: str) -> bool:
    """The command-line modules: the gplvm_ik.cli package and __main__."""
    return module == f"{PACKAGE}.__main__" or module == f"{PACKAGE}.cli" or module.startswith(f"{PACKAGE}.cli.")


def library_imports_of_the_command(graph: Dict[str, Set[str]], command_line) -> List[str]:
    """``library -> command`` for every library module that imports a command-line one."""
    return sorted(f"{m} -> {d}" for m, deps in graph.items() if not command_line(m) for d in deps if command_line(d))


def argparse_importers(source: pathlib.Path, package: str) -> Set[str]:
    """The package's modules that import argparse anywhere in their file."""
    out = set()
    for name, path in modules(source, package).items():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        if any(t == "argparse" or t.startswith("argparse.") for t in imported_modules(tree, name, False)):
            out.add(name)
    return out


@pytest.fixture(scope="module")
def graph():
    g = import_graph(SOURCE, PACKAGE)
    assert len(g) > 20 and f"{PACKAGE}.methods" in g[f"{PACKAGE}.selection"]  # the builder sees the package
    return g


def test_the_package_has_no_import_cycle(graph):
    cycle = find_cycle(graph)
    assert cycle is None, "import cycle: " + " -> ".join(cycle or [])


def test_the_library_never_imports_the_command(graph):
    assert library_imports_of_the_command(graph, is_command_line) == []
    defining = [m for m, path in modules(SOURCE, PACKAGE).items()
                if any(isinstance(n, ast.ClassDef) and n.name == "CommandError"
                       for n in ast.parse(path.read_text(encoding="utf-8")).body)]
    assert defining == [f"{PACKAGE}.cli.errors"]
    importers = sorted(m for m, deps in graph.items() if defining[0] in deps)
    assert importers and all(is_command_line(m) for m in importers), importers


def test_only_the_command_line_imports_argparse():
    importers = argparse_importers(SOURCE, PACKAGE)
    assert f"{PACKAGE}.cli.parser" in importers
    assert sorted(m for m in importers if not is_command_line(m)) == []


def _write(root: pathlib.Path, files: Dict[str, str]) -> None:
    for rel, text in files.items():
        path = root / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)


def test_the_checks_catch_a_cycle_and_a_library_that_imports_the_command(tmp_path):
    _write(tmp_path, {
        "pkg/__init__.py": "",
        "pkg/a.py": "from pkg import b\n",
        "pkg/b.py": "def f():\n    from .c import x  # inside a function, relative\n    return x\n",
        "pkg/c.py": "import pkg.a\nx = 1\n",
        "pkg/d.py": "import argparse\nfrom pkg.cli.errors import Oops\n",
        "pkg/cli/__init__.py": "",
        "pkg/cli/errors.py": "from ..a import b\nclass Oops(Exception):\n    pass\n",
    })
    g = import_graph(tmp_path, "pkg")
    assert g["pkg.b"] == {"pkg.c"} and g["pkg.cli.errors"] == {"pkg.a"}
    assert find_cycle(g) == ["pkg.a", "pkg.b", "pkg.c", "pkg.a"]
    assert library_imports_of_the_command(g, lambda m: m.startswith("pkg.cli")) == ["pkg.d -> pkg.cli.errors"]
    assert argparse_importers(tmp_path, "pkg") == {"pkg.d"}
    (tmp_path / "pkg" / "c.py").write_text("x = 1\n")
    assert find_cycle(import_graph(tmp_path, "pkg")) is None


def test_the_deprecated_experiment_module_still_resolves_the_moved_names():
    import gplvm_ik.experiment as experiment
    from gplvm_ik.cli.errors import CommandError
    from gplvm_ik.goals import Goals
    from gplvm_ik.methods import solve_test
    with pytest.warns(DeprecationWarning, match="import Goals from gplvm_ik.goals"):
        assert experiment.Goals is Goals
    with pytest.warns(DeprecationWarning):
        assert experiment.solve_test is solve_test
    with pytest.warns(DeprecationWarning):
        assert experiment.CommandError is CommandError
    with pytest.raises(AttributeError):
        experiment.no_such_name  # noqa: B018
