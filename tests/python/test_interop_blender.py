"""Our BVH export as another program reads it: Blender's own BVH importer
(`make interop` installs Debian's blender; without it these tests skip).

Blender imports a Y-up file into its Z-up world: (x, y, z) -> (x, -z, y).
Every joint's world position, every frame, must match ours to 1e-6 of the
body's size (Blender keeps single precision)."""

import json
import pathlib
import shutil
import subprocess

import numpy as np
import pytest

from gplvm_ik import datasets
from gplvm_ik.mocap import load_bvh, write_bvh

BLENDER = shutil.which("blender")
SCRIPT = pathlib.Path(__file__).parent / "interop" / "blender_bvh_positions.py"
pytestmark = pytest.mark.skipif(BLENDER is None, reason="blender is not installed (make interop installs it)")


def blender_positions(bvh, tmp_path):
    """(joint names, heads [T, J, 3] in our axes) as Blender's importer places them."""
    out = tmp_path / (pathlib.Path(bvh).stem + ".json")
    r = subprocess.run([BLENDER, "-b", "--factory-startup", "-noaudio", "-P", str(SCRIPT), "--", str(bvh), str(out)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0 and out.exists(), (r.stdout + r.stderr)[-3000:]
    got = json.loads(out.read_text())
    H = np.asarray(got["heads"], float)
    return got["names"], np.stack([H[..., 0], H[..., 2], -H[..., 1]], axis=-1)  # Blender's Z-up back to Y-up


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
