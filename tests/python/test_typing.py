"""The bindings are typed: the installed package carries the generated
gplvm_ik/_core.pyi and py.typed, the stub describes the module that is
installed, and a type checker uses it (mypy, when installed)."""

import ast
import importlib.util
import pathlib
import shutil
import subprocess
import sys

import pytest

import gplvm_ik
from gplvm_ik import _core

PACKAGE = pathlib.Path(gplvm_ik.__file__).parent
STUB = PACKAGE / "_core.pyi"


def test_the_installed_package_carries_its_stubs_and_py_typed():
    assert (PACKAGE / "py.typed").is_file()
    assert STUB.is_file(), f"{STUB} is missing (pybind11-stubgen makes it when the package is built)"


def test_the_stub_describes_the_installed_module():
    tree = ast.parse(STUB.read_text())
    declared = {n.name for n in tree.body if isinstance(n, (ast.ClassDef, ast.FunctionDef))}
    public = {n for n in dir(_core) if not n.startswith("_")}
    assert public <= declared, f"not in the stub: {sorted(public - declared)}"
    classes = {n.name: n for n in tree.body if isinstance(n, ast.ClassDef)}
    for cls in ("IkSolver", "IkStream", "ScaledGplvm", "Skeleton"):
        members = {m.name for m in classes[cls].body if isinstance(m, ast.FunctionDef)}
        missing = {m for m in dir(getattr(_core, cls)) if not m.startswith("_")} - members
        assert not missing, f"{cls} members not in the stub: {sorted(missing)}"
    assert "..." not in [a.annotation.value for f in ast.walk(tree) if isinstance(f, ast.FunctionDef)
                         for a in f.args.args if isinstance(a.annotation, ast.Constant)], "an untyped parameter"


@pytest.mark.skipif(importlib.util.find_spec("mypy") is None and shutil.which("mypy") is None,
                    reason="mypy is not installed (make test installs it)")
def test_a_type_checker_sees_the_bindings(tmp_path):
    good = tmp_path / "good.py"
    good.write_text("import numpy as np\nfrom gplvm_ik import _core\n"
                    "X: np.ndarray = _core.pca_latent(np.zeros((5, 3)), 2)\n"
                    "k = _core.KernelParams(alpha=1.0)\nx: float = k.alpha\n")
    bad = tmp_path / "bad.py"
    bad.write_text("from gplvm_ik import _core\n_core.pca_latent('poses', 2)\n"
                   "s: str = _core.KernelParams().beta\n")
    run = [sys.executable, "-m", "mypy", "--no-incremental", "--cache-dir", str(tmp_path / "cache")]
    r = subprocess.run(run + [str(good)], capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    r = subprocess.run(run + [str(bad)], capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 1, r.stdout + r.stderr
    assert 'Argument 1 to "pca_latent" has incompatible type "str"' in r.stdout
    assert 'Incompatible types in assignment (expression has type "float", variable has type "str")' in r.stdout
