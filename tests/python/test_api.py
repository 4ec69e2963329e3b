"""The public names other programs call, reachable after a plain import, and the front pages' examples."""

import pathlib
import re
import subprocess
import sys

import pytest

import gplvm_ik

ROOT = pathlib.Path(__file__).resolve().parents[2]


def test_public_names_after_import_gplvm_ik():
    code = (
        "import gplvm_ik\n"
        "names = ['ScaledGPLVM', 'sgplvm_objective', 'Skeleton', 'load_bvh', 'Motion', 'PoseData', 'write_bvh',\n"
        "         'IKSolver', 'IKResult', 'TrajectoryResult', 'NumericalError', 'FileFormatError', 'BvhError',\n"
        "         'gpdm_objective', 'lle_weights', 'topology_objective', 'topology_prior_weights']\n"
        "assert all(hasattr(gplvm_ik, n) for n in names)\n"
        "assert callable(gplvm_ik.baselines.DLSSolver) and callable(gplvm_ik.datasets.synthetic_catches)\n"
        "assert callable(gplvm_ik.missing.solve_missing)\n"
        "assert issubclass(gplvm_ik.NumericalError, ValueError) and issubclass(gplvm_ik.FileFormatError, ValueError)\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


def _first_python_block(path: pathlib.Path) -> str:
    m = re.search(r"```python\n(.*?)```", path.read_text(), re.S)
    assert m, f"no Python example in {path}"
    return m.group(1)


@pytest.mark.parametrize("page", ["README.md", "docs/getting-started.md"])
def test_the_front_pages_python_example_runs(tmp_path, page):
    """The examples a new user copies first: they run as written (in a
    scratch folder, since they write files), so they cannot drift from the code."""
    pytest.importorskip("pygltflib", reason="the example writes glTF (pip install 'gplvm_ik[gltf]')")
    code = _first_python_block(ROOT / page)
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    assert (tmp_path / "catch.glb").is_file() and (tmp_path / "catch.gplvm").is_file()


def test_the_install_holds_the_cpp_package_for_cpp_hosts(tmp_path, monkeypatch):
    """Every install (pip install ., the wheels) carries the C++ headers, the
    library and its CMake config inside the package (cpp_package)."""
    import gplvm_ik.cpp_package as cpp_package

    assert (gplvm_ik.cmake_dir() / "gplvm_ikConfig.cmake").is_file()
    headers = sorted(p.name for p in (ROOT / "cpp" / "include" / "gplvm_ik").glob("*.hpp"))
    assert headers and sorted(p.name for p in (gplvm_ik.include_dir() / "gplvm_ik").glob("*.hpp")) == headers
    assert (gplvm_ik.cmake_dir().parents[1] / "libgplvm_ik.a").is_file()
    monkeypatch.setattr(cpp_package, "_PACKAGE", tmp_path)
    with pytest.raises(FileNotFoundError, match="has no CMake config .* built without the C\\+\\+ package"):
        gplvm_ik.cmake_dir()
