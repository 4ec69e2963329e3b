"""The wheel that needs no system libraries (`make wheel`, run again by
`make package`; slow only through conftest's dist, the one build): the wheel
as built, with NLopt, OpenBLAS and their runtime libraries (libgfortran,
libquadmath) copied into `gplvm_ik.libs/` by `auditwheel repair` and tagged
manylinux, installed alone into a new virtual environment, must fit and
solve on the libraries it carries.

What may still come from the system is what auditwheel's manylinux policy
(PEP 600) calls a system library for the wheel's tag, and of those only the
C and C++ runtimes the core uses: libc, libm, libpthread, libdl, librt, and
libstdc++ and libgcc_s, which every manylinux policy allows (the test reads
that from auditwheel's policy file), plus the loader (ld-linux) and the
kernel's vdso, which are no files of anyone's. Every other library `ldd`
resolves for the installed `_core*.so` (with LD_LIBRARY_PATH empty) must be
inside the installed package, and after the fit and the solve no NLopt,
BLAS, LAPACK or Fortran runtime may be mapped from outside the new venv
(/proc/self/maps). The same check is first shown to fail on the wheel as
built, whose libnlopt resolves from the system's /usr/lib.

The repaired wheel holds every file of the wheel as built, the package's
Python component (scikit-build-core installs that CMake component only:
the C++ headers and CMake config are the `cpp` component of `cmake
--install`, in no wheel), plus the copied libraries and auditwheel's SBOM of them, and nothing else.
"""

import importlib.resources
import json
import os
import pathlib
import platform
import re
import sys
import textwrap
import zipfile

import numpy as np
import pytest
from conftest import ENV, ROOT, run

NO_LIBRARY_PATH = dict(ENV, LD_LIBRARY_PATH="")
# The runtimes a C++17 extension may take from the system under manylinux.
C_RUNTIME = {"libc.so.6", "libm.so.6", "libpthread.so.0", "libdl.so.2", "librt.so.1", "libstdc++.so.6",
             "libgcc_s.so.1"}
NOT_FILES = ("ld-linux", "linux-vdso")  # the loader and the vdso: ld-linux-x86-64.so.2, linux-vdso.so.1
NUMERICS = re.compile(r"nlopt|blas|lapack|gfortran|quadmath")  # what the repair copies in


def platform_tag(wheel: pathlib.Path) -> str:
    return wheel.name[: -len(".whl")].split("-")[-1]


def names(wheel: pathlib.Path) -> set:
    """The files in `wheel` (auditwheel also writes folders' entries)."""
    with zipfile.ZipFile(wheel) as z:
        return {n for n in z.namelist() if not n.endswith("/")}


def resolved(library: pathlib.Path) -> dict:
    """ldd's answer for `library`: every library it loads, directly or not,
    and the file that resolves to (None: not found)."""
    libs = {}
    for line in run("ldd", library, env=NO_LIBRARY_PATH).stdout.splitlines():
        line = line.strip()
        if "=>" in line:
            name, _, where = (s.strip() for s in line.partition("=>"))
            libs[name] = None if where.startswith("not found") else where.rsplit(" (", 1)[0]
        elif line:  # the loader and the vdso: "path (address)"
            path = line.rsplit(" (", 1)[0]
            libs[pathlib.Path(path).name] = path
    return libs


def under(path, folder) -> bool:
    """Whether `path` is a file in `folder`, once both are resolved (ldd says .../gplvm_ik/../gplvm_ik.libs/)."""
    return path is not None and os.path.realpath(path).startswith(os.path.realpath(folder) + os.sep)


def from_outside(libs: dict, homes: list) -> dict:
    """The libraries that are neither the runtimes above nor files under one of `homes`."""
    return {name: where for name, where in libs.items() if name not in C_RUNTIME and not name.startswith(NOT_FILES)
            and not any(under(where, home) for home in homes)}


def test_the_runtimes_allowed_are_system_libraries_of_the_tag(dist):
    tag = platform_tag(dist.repaired)
    policies = json.loads((importlib.resources.files("auditwheel") / "policy" / "manylinux-policy.json").read_text())
    policy = next(p for p in policies if tag == f"{p['name']}_{platform.machine()}")
    assert C_RUNTIME <= set(policy["lib_whitelist"]), C_RUNTIME - set(policy["lib_whitelist"])


def test_auditwheel_confirms_the_manylinux_tag(dist):
    tag = platform_tag(dist.repaired)
    assert tag.startswith("manylinux_"), dist.repaired.name
    show = json.loads(run(sys.executable, "-m", "auditwheel", "show", "--json", dist.repaired).stdout)
    assert show["overall_tag"] == tag and show["sym_tag"] == tag, show  # no symbol version newer than the tag's
    assert show["external_libs"] == {}, show["external_libs"]  # nothing outside the wheel but the policy's
    assert show["policy_upgrades"] == {}, show["policy_upgrades"]  # no newer tag asks for more either
    assert not (show["pyfpe"] or show["ucs2"] or show["unsupported_isa"]), show


def test_the_repaired_wheel_holds_the_wheel_and_the_libraries(dist):
    built, repaired = names(dist.wheel), names(dist.repaired)
    assert built <= repaired, f"lost in the repair: {sorted(built - repaired)}"
    added = repaired - built
    sbom = re.compile(r"gplvm_ik-[^/]+\.dist-info/sboms/")  # auditwheel's record of what it copied in
    assert all(n.startswith("gplvm_ik.libs/") or sbom.match(n) for n in added), sorted(added)
    copied = " ".join(sorted(added))
    assert "libnlopt" in copied and re.search("openblas|lapack", copied), copied


def test_the_check_fails_on_the_wheel_as_built(dist, tmp_path):
    with zipfile.ZipFile(dist.wheel) as z:
        z.extractall(tmp_path)
    outside = from_outside(resolved(next((tmp_path / "gplvm_ik").glob("_core*.so"))), [tmp_path])
    assert any(n.startswith("libnlopt") for n in outside), outside
    assert all(where and not under(where, tmp_path) for where in outside.values()), outside


@pytest.fixture(scope="module")
def venv(dist, tmp_path_factory):
    """A new virtual environment with the repaired wheel installed, alone."""
    venv = tmp_path_factory.mktemp("wheel") / "venv"
    run(sys.executable, "-m", "venv", venv)
    run(venv / "bin" / "python", "-m", "pip", "install", "-q", dist.repaired)
    return venv


def test_the_repaired_wheel_alone_fits_and_solves_on_its_own_libraries(venv, tmp_path):
    python = venv / "bin" / "python"
    check = tmp_path / "check.py"
    check.write_text(textwrap.dedent("""\
        import json, pathlib
        import numpy as np
        import gplvm_ik
        from gplvm_ik import datasets

        data = datasets.synthetic_catches(n_trials=3, seed=0)
        model = gplvm_ik.ScaledGPLVM(latent_dim=2).fit(data.poses, max_iters=30, seed=0)
        target = data.skeleton.effector_positions(data.poses.Y[10])
        r = gplvm_ik.IKSolver(model, data.skeleton).solve(target)
        assert np.linalg.norm(data.skeleton.effector_positions(r.y) - target) < 1e-6, r.error
        package = pathlib.Path(gplvm_ik.__file__).parent
        fields = [line.split(maxsplit=5) for line in open("/proc/self/maps")]
        maps = sorted({f[5].strip() for f in fields if len(f) == 6 and f[5].startswith("/")})
        print(json.dumps({"core": str(next(package.glob("_core*.so"))), "package": str(package),
                          "libs": str(package.parent / "gplvm_ik.libs"), "maps": maps}))
        """))
    found = json.loads(run(python, check, cwd=tmp_path, env=NO_LIBRARY_PATH).stdout.splitlines()[-1])
    assert under(found["core"], venv), found["core"]  # the venv's copy
    libs = resolved(pathlib.Path(found["core"]))
    assert from_outside(libs, [found["package"], found["libs"]]) == {}, libs
    assert any(n.startswith("libnlopt") and under(w, found["libs"]) for n, w in libs.items()), libs
    mapped = [m for m in found["maps"] if NUMERICS.search(pathlib.Path(m).name)]
    assert [m for m in mapped if not under(m, venv)] == [], mapped
    assert any("libnlopt" in m and under(m, found["libs"]) for m in mapped), mapped
    run(python, "-m", "pip", "check")


CPP_PACKAGE = ("gplvm_ik/include/gplvm_ik/gplvm_ik.hpp", "gplvm_ik/include/gplvm_ik/ik.hpp",
               "gplvm_ik/lib/libgplvm_ik.a",
               "gplvm_ik/lib/cmake/gplvm_ik/gplvm_ikConfig.cmake",
               "gplvm_ik/lib/cmake/gplvm_ik/gplvm_ikConfigVersion.cmake",
               "gplvm_ik/lib/cmake/gplvm_ik/gplvm_ikTargets.cmake")


def test_both_wheels_hold_the_cpp_package(dist):
    headers = {f"gplvm_ik/include/gplvm_ik/{p.name}" for p in (ROOT / "cpp" / "include" / "gplvm_ik").glob("*.hpp")}
    for wheel in (dist.wheel, dist.repaired):
        inside = names(wheel)
        assert set(CPP_PACKAGE) <= inside, (wheel.name, sorted(set(CPP_PACKAGE) - inside))
        assert headers <= inside, (wheel.name, sorted(headers - inside))


def test_a_cpp_host_builds_against_the_installed_wheel_and_predicts_as_python_does(venv, tmp_path):
    """tests/consumer, configured with gplvm_ik_DIR = gplvm_ik.cmake_dir() of the
    wheel's install (the library's own dependencies, Eigen, NLopt and LAPACK,
    from the system, as cpp_package's docstring says), predicts the poses the
    installed module predicts for a model that module saved."""
    python = venv / "bin" / "python"
    make = tmp_path / "make.py"
    make.write_text(textwrap.dedent("""\
        import numpy as np
        import gplvm_ik
        from gplvm_ik import datasets

        data = datasets.synthetic_catches(n_trials=2, seed=1)
        model = gplvm_ik.ScaledGPLVM(latent_dim=2).fit(data.poses, max_iters=20, seed=0, progress=False)
        model.save("model.gplvm")
        X = model.X[::7] + 0.05
        np.savetxt("x.csv", X, delimiter=",")
        mean, var = model.predict(X)
        np.savetxt("expected.csv", np.column_stack([mean, var]), delimiter=",")
        print(gplvm_ik.cmake_dir())
        """))
    cmake_dir = pathlib.Path(run(python, make, cwd=tmp_path, env=NO_LIBRARY_PATH).stdout.splitlines()[-1])
    assert under(cmake_dir, venv) and (cmake_dir / "gplvm_ikConfig.cmake").is_file(), cmake_dir
    build = tmp_path / "build"
    run("cmake", "-S", ROOT / "tests" / "consumer", "-B", build, "-DCMAKE_BUILD_TYPE=Release",
        f"-Dgplvm_ik_DIR={cmake_dir}")
    assert str(venv) in (build / "CMakeCache.txt").read_text()  # found in the venv, not elsewhere
    run("cmake", "--build", build)
    run(build / "gplvm_ik_consumer", "predict", tmp_path / "model.gplvm", tmp_path / "x.csv", tmp_path / "out.csv")
    got = np.loadtxt(tmp_path / "out.csv", delimiter=",")
    expected = np.loadtxt(tmp_path / "expected.csv", delimiter=",")
    assert got.shape == expected.shape and np.allclose(got, expected, rtol=1e-12, atol=1e-12)
