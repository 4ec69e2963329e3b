"""Our BVH and glTF exports as another program reads them: Blender's own
BVH and glTF importers (`make interop` installs Debian's blender; without it
these tests skip).

Blender imports a Y-up file into its Z-up world: (x, y, z) -> (x, -z, y).
Every joint's world position, every frame, must match ours to 1e-6 of the
body's size from BVH (Blender keeps single precision) and to 1e-5 from glTF
(whose file holds single precision)."""

import functools
import json
import pathlib
import re
import shutil
import subprocess

import numpy as np
import pytest

from gplvm_ik import datasets
from gplvm_ik.gltf import write_gltf
from gplvm_ik.mocap import load_bvh, write_bvh

BLENDER = shutil.which("blender")
INTEROP = pathlib.Path(__file__).parent / "interop"
CMU = pathlib.Path(__file__).resolve().parents[2].parent / "shared" / "data" / "cmu"
pytestmark = pytest.mark.skipif(BLENDER is None, reason="blender is not installed (make interop installs it)")


@functools.lru_cache(maxsize=None)
def blender_python_lacks(module: str) -> str:
    """Why Blender's own Python cannot import ``module`` ("" when it can).
    Debian's blender runs the system Python, and its glTF importer needs
    numpy, which that Python has only with python3-numpy (make test and
    make interop install it where Blender is installed)."""
    assert BLENDER is not None
    r = subprocess.run([BLENDER, "-b", "--factory-startup", "-noaudio", "--python-exit-code", "1", "--python-expr",
                        f"import sys, {module}; print('python', sys.version.split()[0])"],
                       capture_output=True, text=True, timeout=300)
    if r.returncode == 0:
        return ""
    found = re.search(r"(ModuleNotFoundError|ImportError)[^\n]*", r.stdout + r.stderr)
    return found.group(0) if found else (r.stdout + r.stderr)[-300:]


def needs_in_blender(module: str) -> None:
    """Skip, saying why, when Blender's Python has no ``module``."""
    why = blender_python_lacks(module)
    if why:
        pytest.skip(f"Blender's Python cannot import {module} ({why}), which its importer needs: "
                    f"apt-get install python3-{module} (make test and make interop install it with Blender)")


def run_blender(script, path, *args, tmp_path):
    """(joint names, heads [T, J, 3] in our axes) as ``script`` reports Blender placing them."""
    out = tmp_path / (pathlib.Path(path).name + ".json")
    r = subprocess.run([BLENDER, "-b", "--factory-startup", "-noaudio", "-P", str(INTEROP / script), "--", str(path),
                        *map(str, args), str(out)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0 and out.exists(), (r.stdout + r.stderr)[-3000:]
    got = json.loads(out.read_text())
    H = np.asarray(got["heads"], float)
    return got["names"], np.stack([H[..., 0], H[..., 2], -H[..., 1]], axis=-1)  # Blender's Z-up back to Y-up


def blender_positions(bvh, tmp_path):
    return run_blender("blender_bvh_positions.py", bvh, tmp_path=tmp_path)


def assert_blender_agrees(bvh, poses, skeleton, tmp_path):
    ours = skeleton.joint_positions(poses)                       # the poses we meant to write
    read_back = load_bvh(bvh).joint_positions()                   # what our reader makes of the file
    names, theirs = blender_positions(bvh, tmp_path)
    theirs = theirs[:, [names.index(n) for n in skeleton.joint_names]]
    size = np.ptp(ours.reshape(-1, 3), axis=0).max()
    assert theirs.shape == ours.shape
    np.testing.assert_allclose(read_back, ours, rtol=0, atol=1e-7 * size)
    err = np.abs(theirs - ours).max() / size
    assert err < 1e-6, f"Blender places {bvh} differently from us: {err:.3g} of the body's size"


@pytest.mark.parametrize("name", ["test_ik.bvh", "train_truth.bvh"])
def test_blender_reads_the_demos_motions_as_we_do(demo_dir, tmp_path, name):
    motion = load_bvh(demo_dir / name)
    features = motion.features()
    assert_blender_agrees(demo_dir / name, features, motion.skeleton, tmp_path)
    # And the file holds the demo's poses: train_truth.bvh is its first training trial (11 trials, seed 0).
    if name == "train_truth.bvh":
        trial = datasets.synthetic_catches(n_trials=12, seed=0).poses.trial(0)
        np.testing.assert_allclose(motion.joint_positions(), trial.skeleton.joint_positions(trial.Y), atol=1e-7)


def test_blender_reads_a_motion_that_walks_away_from_its_offset(tmp_path):
    """A root far from the origin with a non-zero bone offset: the case where
    readers that add OFFSET and position channels and readers that do not
    used to disagree by the whole offset."""
    d = datasets.synthetic_catches(n_trials=1, seed=2)
    is_root = (d.skeleton.parents < 0)[:, None]
    skeleton = d.skeleton.with_offsets(d.skeleton.offsets + np.array([0.3, 0.6, -0.2]) * is_root)
    Y = d.poses.Y.copy()
    Y[:, :3] += np.linspace([0, 0, 0], [1.5, 0.1, -2.0], len(Y))  # the root moves
    write_bvh(tmp_path / "moving.bvh", skeleton, Y, 1 / 25)
    assert_blender_agrees(tmp_path / "moving.bvh", Y, skeleton, tmp_path)


def assert_blender_reads_gltf_as_we_do(path, poses, skeleton, frame_time, metres_per_unit, tmp_path):
    needs_in_blender("numpy")  # Blender's glTF importer imports it; our script does not
    ours = skeleton.joint_positions(poses) * metres_per_unit
    names, theirs = run_blender("blender_gltf_positions.py", path, repr(frame_time), len(poses), tmp_path=tmp_path)
    theirs = theirs[:, [names.index(n) for n in skeleton.joint_names]]
    size = np.ptp(ours.reshape(-1, 3), axis=0).max()
    assert theirs.shape == ours.shape
    err = np.abs(theirs - ours).max() / size
    print(f"{pathlib.Path(path).name}: Blender's glTF importer within {err:.2g} of the body's size")
    assert err < 1e-5, f"Blender places {path} differently from us: {err:.3g} of the body's size"


@pytest.mark.parametrize("name", ["test_ik.glb", "train_truth.glb", "test_dls.glb"])
def test_blender_reads_the_demos_gltf_as_we_do(demo_dir, tmp_path, name):
    """The demo's glTF files hold the motions of its BVH files (synthetic catches: metres)."""
    motion = load_bvh(demo_dir / name.replace(".glb", ".bvh"))
    assert_blender_reads_gltf_as_we_do(demo_dir / name, motion.features(), motion.skeleton, 1 / 25, 1.0,
                                      tmp_path)


@pytest.mark.parametrize("suffix, fps, metres_per_unit", [(".glb", 25, 1.0), (".gltf", 30, 0.01)])
def test_blender_reads_gltf_of_a_motion_that_walks_away_from_its_offset(tmp_path, suffix, fps, metres_per_unit):
    d = datasets.synthetic_catches(n_trials=1, seed=2)
    is_root = (d.skeleton.parents < 0)[:, None]
    skeleton = d.skeleton.with_offsets(d.skeleton.offsets + np.array([0.3, 0.6, -0.2]) * is_root)
    Y = d.poses.Y.copy()
    Y[:, :3] += np.linspace([0, 0, 0], [1.5, 0.1, -2.0], len(Y))
    path = tmp_path / f"moving{suffix}"
    write_gltf(path, skeleton, Y, 1 / fps, metres_per_unit=metres_per_unit)
    assert_blender_reads_gltf_as_we_do(path, Y, skeleton, 1 / fps, metres_per_unit, tmp_path)


@pytest.mark.skipif(not CMU.is_dir(), reason="../shared/data/cmu is not present")
def test_blender_reads_gltf_of_a_real_rig_as_we_do(tmp_path):
    """Every joint of a CMU rig (31 joints, in ASF units, a frame time of 0.0333333 s), the fixed ones too."""
    motion = load_bvh(CMU / "143_20_30fps.bvh")
    Y = motion.features()[:120]
    write_gltf(tmp_path / "cmu.glb", motion.skeleton, Y, motion.frame_time, metres_per_unit=2.54 / 45.0)
    assert_blender_reads_gltf_as_we_do(tmp_path / "cmu.glb", Y, motion.skeleton, motion.frame_time, 2.54 / 45.0,
                                       tmp_path)
