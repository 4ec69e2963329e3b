import contextlib
import fcntl
import os
import pathlib
import shutil
import subprocess
import sys

import numpy as np
import pytest

SHARED = pathlib.Path(__file__).resolve().parents[2].parent / "shared"


@pytest.fixture
def rng():
    """A seeded generator: every test's randomness is reproducible."""
    return np.random.default_rng(20261214)


@pytest.fixture
def consumer_binary():
    """The stand-alone C++ host of tests/consumer, built by `make test`."""
    path = os.environ.get("GPLVM_IK_CONSUMER")
    if not path:
        pytest.skip("GPLVM_IK_CONSUMER not set (make test builds the consumer and sets it)")
    if not os.access(path, os.X_OK):
        pytest.fail(f"GPLVM_IK_CONSUMER={path} is not an executable")
    return path


@pytest.fixture(scope="session")
def catch_files(tmp_path_factory):
    """Four synthetic catch trials (datasets.synthetic_catches(4, seed=5))
    written as BVH files (metres), made once per test run."""
    from gplvm_ik import datasets
    d = tmp_path_factory.mktemp("catches")
    data = datasets.synthetic_catches(n_trials=4, seed=5)
    paths = []
    for i in range(4):
        p = d / f"catch{i}.bvh"
        data.poses.trial(i).to_bvh(p)
        paths.append(p)
    return paths


@contextlib.contextmanager
def _run_wide_lock(tmp_path_factory, name: str):
    """(the folder shared by every worker of this test run, holding ``name``'s
    lock): one pytest process, or every pytest-xdist worker of one run, makes
    a shared artefact once and the others wait for it and read it."""
    base = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        base = base.parent  # the run's folder, above each worker's own
    with open(base / f"{name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            yield base
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)


@pytest.fixture(scope="session")
def demo_dir(tmp_path_factory):
    """The output folder of `gplvm-ik demo --gltf` with its default settings
    (what `make demo` writes), made once per test run (and shared by its
    workers: the tests only read it)."""
    with _run_wide_lock(tmp_path_factory, "demo") as base:
        out = base / "demo" / "out"
        done = base / "demo" / "made"
        if not done.exists():
            shutil.rmtree(out.parent, ignore_errors=True)
            out.parent.mkdir()
            r = subprocess.run([sys.executable, "-m", "gplvm_ik", "demo", "--out", str(out), "--gltf"],
                               capture_output=True, text=True)
            (out.parent / "status").write_text(f"{r.returncode}\n{r.stderr}")
            done.touch()
        status = (out.parent / "status").read_text()
    if not status.startswith("0\n"):
        pytest.fail(f"gplvm-ik demo failed:\n{status.split(chr(10), 1)[1]}")
    return out


@pytest.fixture(scope="session")
def catch_model_file(catch_files, tmp_path_factory):
    """A model saved by `gplvm-ik train` on three of the catch files (30
    iterations; its skeleton beside it, .skel, with the effectors right_hand
    and head), made once per test run."""
    from gplvm_ik.cli import main
    path = tmp_path_factory.mktemp("model") / "m.gplvm"
    assert main(["train", "--bvh", *map(str, catch_files[:3]), "--out", str(path), "--max-iters", "30",
                 "--quiet"]) == 0
    return path
