"""The package as its users and packagers get it (`make package`; slow: it
compiles the C++ core once more). From a clean copy of the tracked files,
`python -m build` makes the sdist, then the wheel from that sdist, each in
pip's isolated build environment with nothing but the build requirements
(tools/build_wheel.py, through conftest.py's dist).
The wheel then goes into a new virtual environment with nothing but its
runtime dependencies, where it must import, carry its type stubs, fit a
model, solve IK, and ask for the extras it lacks."""

import sys
import tarfile
import textwrap
import zipfile

from conftest import run


def test_the_sdist_holds_the_sources_and_nothing_built(dist):
    sdist = dist.sdist
    with tarfile.open(sdist) as tar:
        names = {n.split("/", 1)[1] for n in tar.getnames() if "/" in n}
    for needed in ("pyproject.toml", "CMakeLists.txt", "README.md", "cmake/gplvm_ikConfig.cmake.in",
                   "cpp/include/gplvm_ik/gplvm_ik.hpp", "python/bindings/generate_stubs.py",
                   "python/gplvm_ik/__init__.py", "python/gplvm_ik/report/viewer.js"):
        assert needed in names, f"{needed} is not in {sdist.name}"
    assert not [n for n in names if n.startswith(("build/", ".venv/", "dist/")) or "__pycache__" in n]


def test_the_wheel_carries_the_module_its_stubs_and_py_typed(dist):
    wheel = dist.wheel
    with zipfile.ZipFile(wheel) as z:
        names = set(z.namelist())
        metadata = z.read(next(n for n in names if n.endswith(".dist-info/METADATA"))).decode()
    for needed in ("gplvm_ik/_core.pyi", "gplvm_ik/py.typed", "gplvm_ik/report/template.html"):
        assert needed in names, f"{needed} is not in {wheel.name}"
    assert any(n.startswith("gplvm_ik/_core.") and n.endswith((".so", ".pyd")) for n in names)
    requires = sorted(line.split(":", 1)[1].strip() for line in metadata.splitlines()
                      if line.startswith("Requires-Dist:") and "extra ==" not in line)
    assert requires == ["numpy>=1.22", "scipy>=1.8"], requires  # what the code imports, no more
    extras = {line.split(":", 1)[1].strip() for line in metadata.splitlines() if line.startswith("Provides-Extra:")}
    assert {"plots", "gltf", "distributed", "pose", "docs"} <= extras


def test_the_wheel_installed_alone_fits_and_solves(dist, tmp_path):
    wheel = dist.wheel
    venv = tmp_path / "venv"
    run(sys.executable, "-m", "venv", venv)
    python = venv / "bin" / "python"
    run(python, "-m", "pip", "install", "-q", wheel)
    check = tmp_path / "check.py"
    check.write_text(textwrap.dedent("""\
        import importlib.util, pathlib, subprocess, sys
        import numpy as np
        import gplvm_ik
        from gplvm_ik import datasets

        package = pathlib.Path(gplvm_ik.__file__).parent
        assert pathlib.Path(sys.prefix) in package.parents, package  # the venv's copy, not the source tree
        assert (package / "_core.pyi").is_file() and (package / "py.typed").is_file()
        data = datasets.synthetic_catches(n_trials=3, seed=0)
        model = gplvm_ik.ScaledGPLVM(latent_dim=2).fit(data.poses, max_iters=30, seed=0)
        solver = gplvm_ik.IKSolver(model, data.skeleton)
        target = data.skeleton.effector_positions(data.poses.Y[10])
        r = solver.solve(target)
        assert np.linalg.norm(data.skeleton.effector_positions(r.y) - target) < 1e-6, r.error
        for extra in ("matplotlib", "pygltflib", "distributed", "aiohttp"):
            assert importlib.util.find_spec(extra) is None, f"{extra} came with the wheel"
        demo = subprocess.run([sys.executable, "-m", "gplvm_ik", "demo", "--out", "out"], capture_output=True,
                              text=True)
        assert demo.returncode == 2 and "pip install 'gplvm_ik[plots]'" in demo.stderr, demo.stderr
        print("fit", model.fit_iterations, "iterations; IK error", r.error)
        """))
    r = run(python, check, cwd=tmp_path)
    assert "IK error" in r.stdout
    assert run(venv / "bin" / "gplvm-ik", "--help").stdout.startswith("usage: gplvm-ik")
    run(python, "-m", "pip", "check")
