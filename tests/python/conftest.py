import os
import pathlib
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


@pytest.fixture(scope="session")
def demo_dir(tmp_path_factory):
    """The output folder of `gplvm-ik demo --gltf` with its default settings
    (what `make demo` writes), made once per test run."""
    out = tmp_path_factory.mktemp("demo") / "out"
    r = subprocess.run([sys.executable, "-m", "gplvm_ik", "demo", "--out", str(out), "--gltf"], capture_output=True,
                       text=True)
    if r.returncode != 0:
        pytest.fail(f"gplvm-ik demo failed:\n{r.stderr}")
    return out
