"""Seeded mutation fuzzing of every parser of untrusted bytes: BVH files and
the model and skeleton files. Each mutated file either loads to finite values
or raises the documented error (BvhError, FileFormatError) with a one-line
message; never anything else, never a crash or a hang."""

import math

import numpy as np
import pytest

import gplvm_ik
from gplvm_ik import datasets
from mutations import binary_mutations, text_mutations

CASES = 300


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("fuzz")
    data = datasets.synthetic_catches(n_trials=2, seed=0)
    trial = data.poses.trial(0)
    trial.to_bvh(d / "catch.bvh")
    Y = data.poses.Y[::4]
    gplvm_ik.ScaledGPLVM(2, back_constraints="rbf", dynamics="gpdm", topology="lle", topology_neighbors=4).fit(
        Y, sequences=[(0, 10), (10, len(Y))], max_iters=5, progress=False).save(d / "m.gplvm")
    data.skeleton.save(d / "s.skel")
    s = data.skeleton  # with velocity columns: the skeleton file's optional last record
    gplvm_ik.Skeleton(s.joint_names, s.parents, s.offsets, s.fixed_rotations, s.translated_joints, s.rotated_joints,
                      s.core.effectors, velocity_fps=25.0).save(d / "v.skel")
    return d


def one_line(e):
    assert str(e) and "\n" not in str(e), repr(e)


def test_mutated_bvh_files(files, tmp_path):
    rng = np.random.default_rng(101)
    text = (files / "catch.bvh").read_text()
    loaded = 0
    for i, mutated in enumerate(text_mutations(text, rng, CASES)):
        p = tmp_path / f"m{i}.bvh"
        p.write_text(mutated, errors="replace")
        try:
            motion = gplvm_ik.load_bvh(p)
        except gplvm_ik.BvhError as e:
            one_line(e)
            continue
        loaded += 1
        assert np.all(np.isfinite(motion.values)) and np.all(np.isfinite(motion.offsets))
        assert math.isfinite(motion.frame_time)
        try:
            poses = motion.to_features()
        except ValueError as e:  # a file that parses but cannot give features (no frames, no arm, ...)
            one_line(e)
            continue
        assert np.all(np.isfinite(poses.Y))
    assert 0 < loaded < CASES  # the mutations both break and keep files


@pytest.mark.parametrize("name, reader", [("m.gplvm", gplvm_ik.ScaledGPLVM.load), ("s.skel", gplvm_ik.Skeleton.load),
                                          ("v.skel", gplvm_ik.Skeleton.load)])
def test_mutated_model_and_skeleton_files(files, tmp_path, name, reader):
    rng = np.random.default_rng(202)
    data = (files / name).read_bytes()
    loaded = 0
    for i, mutated in enumerate(binary_mutations(data, rng, CASES)):
        p = tmp_path / f"m{i}"
        p.write_bytes(mutated)
        try:
            obj = reader(p)
        except gplvm_ik.FileFormatError as e:
            one_line(e)
            continue
        loaded += 1
        if isinstance(obj, gplvm_ik.ScaledGPLVM):
            mean, var = obj.predict(obj.X[:3])
            assert np.all(np.isfinite(mean)) and np.all(np.isfinite(var))
        else:
            assert np.all(np.isfinite(obj.offsets))
    assert 0 < loaded < CASES  # the payload edits reach the parser behind a valid checksum
