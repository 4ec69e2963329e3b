"""The package's builds, made once for both test files: the sdist, the wheel
built from it (it links the system's NLopt and OpenBLAS) and that wheel
repaired by auditwheel (they inside it), all by tools/build_wheel.py from a
clean copy of the tracked files. `make package` builds them into dist/ with
`make wheel` and points GPLVM_IK_DIST there; without it they are built here,
into a temporary folder."""

import os
import pathlib
import subprocess
import sys
from typing import NamedTuple

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
ENV = dict(os.environ, CMAKE_BUILD_PARALLEL_LEVEL="2")  # the machine's share of cores


def run(*cmd, cwd=None, env=None, timeout=1800):
    r = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, cwd=cwd, env=env or ENV,
                       timeout=timeout)
    assert r.returncode == 0, f"{' '.join(map(str, cmd))} failed:\n{(r.stdout + r.stderr)[-4000:]}"
    return r


class Dist(NamedTuple):
    sdist: pathlib.Path
    wheel: pathlib.Path  # as built: linux_x86_64, needs the system libraries
    repaired: pathlib.Path  # manylinux, carries them


def found(folder: pathlib.Path, pattern: str) -> pathlib.Path:
    paths = sorted(folder.glob(pattern))
    assert len(paths) == 1, f"{pattern} in {folder}: {[p.name for p in paths]}"
    return paths[0]


@pytest.fixture(scope="session")
def dist(tmp_path_factory):
    """What a fresh clone builds: from the tracked files only."""
    if "GPLVM_IK_DIST" in os.environ:
        out = pathlib.Path(os.environ["GPLVM_IK_DIST"])
    else:
        if not (ROOT / ".git").exists():
            pytest.skip("not a git checkout: the tracked files are not known")
        out = tmp_path_factory.mktemp("dist")
        run(sys.executable, ROOT / "tools" / "build_wheel.py", out)
    return Dist(found(out, "gplvm_ik-*.tar.gz"), found(out / "linux", "gplvm_ik-*.whl"),
                found(out, "gplvm_ik-*manylinux*.whl"))
