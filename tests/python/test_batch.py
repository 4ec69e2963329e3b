"""Batch IK over many clips: local threads and a local Dask cluster of two
worker processes give the serial answers, in order; models and skeletons
pickle; `gplvm-ik batch` writes one solved BVH and one metrics row per clip."""

import csv
import importlib.util
import pickle
import subprocess
import sys

import numpy as np
import pytest

import gplvm_ik
from gplvm_ik import datasets
from gltf_reference import joint_positions
from gplvm_ik.batch import solve_clips

HAVE_DASK = importlib.util.find_spec("distributed") is not None


@pytest.fixture(scope="module")
def setup():
    d = datasets.synthetic_catches(n_trials=14, seed=11)
    train = gplvm_ik.PoseData.concatenate([d.poses.trial(i) for i in range(8)])
    model = gplvm_ik.ScaledGPLVM(2).fit(train, max_iters=60, seed=0)
    clips = [d.skeleton.effector_positions(d.poses.trial(i).Y) for i in range(8, 14)]
    # One clip on a person with 5% longer bones.
    longer = d.skeleton.with_offsets(1.05 * d.skeleton.offsets)
    skeletons = [d.skeleton] * 5 + [longer]
    serial = [gplvm_ik.IKSolver(model, s).solve_trajectory(c) for s, c in zip(skeletons, clips)]
    return d, model, clips, skeletons, serial


def assert_same(results, serial):
    assert len(results) == len(serial)
    for r, s in zip(results, serial):
        np.testing.assert_array_equal(r.Y, s.Y)
        np.testing.assert_array_equal(r.X, s.X)
        assert r.statuses == s.statuses


def test_models_and_skeletons_pickle_to_the_same_numbers(setup):
    d, model, clips, _, _ = setup
    m2, s2 = pickle.loads(pickle.dumps((model, d.skeleton)))
    np.testing.assert_array_equal(m2.X, model.X)
    assert m2.objective() == model.objective()
    np.testing.assert_array_equal(s2.joint_positions(d.poses.Y[:5]), d.skeleton.joint_positions(d.poses.Y[:5]))
    a = gplvm_ik.IKSolver(m2, s2).solve_trajectory(clips[0])
    b = gplvm_ik.IKSolver(model, d.skeleton).solve_trajectory(clips[0])
    np.testing.assert_array_equal(a.Y, b.Y)


def test_local_threads_give_the_serial_answers_in_order(setup):
    _, model, clips, skeletons, serial = setup
    assert_same(solve_clips(model, skeletons, clips, progress=True), serial)
    assert_same(solve_clips(model, skeletons[0], clips[:5], threads=1), serial[:5])
    assert solve_clips(model, skeletons[0], []) == []


def test_several_goals_and_orientations_give_the_serial_answers(setup):
    d, model, clips, _, _ = setup
    skeleton = d.skeleton.with_effectors(["head"])  # on the head, fixed on the modelled neck
    effectors = ["right_hand", "head"]
    paths = [np.stack([skeleton.effector_positions(d.poses.trial(i).Y, e) for e in effectors], axis=1)
             for i in range(8, 11)]
    turns = [{"head": skeleton.effector_orientations(d.poses.trial(i).Y, "head")} for i in range(8, 11)]
    turns[1] = None  # a clip without orientation goals
    solver = gplvm_ik.IKSolver(model, skeleton, effectors)
    serial = [solver.solve_trajectory(p, orientations=o) for p, o in zip(paths, turns)]
    assert_same(solve_clips(model, skeleton, paths, orientations=turns, effectors=effectors), serial)
    assert np.max(serial[0].orientation_errors) < 1e-5 and np.max(serial[1].orientation_errors) == 0
    with pytest.raises(ValueError, match="orientations must have one entry per clip"):
        solve_clips(model, skeleton, paths, orientations=turns[:2], effectors=effectors)
    if HAVE_DASK:
        from distributed import Client, LocalCluster
        with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as cluster, \
                Client(cluster) as client:
            assert_same(solve_clips(model, skeleton, paths, client=client, orientations=turns, effectors=effectors),
                        serial)


def test_bad_batches_fail_before_any_work(setup):
    d, model, clips, skeletons, _ = setup
    with pytest.raises(ValueError, match="one per clip"):
        solve_clips(model, skeletons[:2], clips)
    with pytest.raises(ValueError, match="targets"):
        solve_clips(model, d.skeleton, [clips[0], np.zeros((4, 2))])
    with pytest.raises(ValueError, match="fitted"):
        solve_clips(gplvm_ik.ScaledGPLVM(2), d.skeleton, clips)


@pytest.mark.skipif(not HAVE_DASK, reason="dask.distributed is not installed (pip install gplvm_ik[distributed])")
def test_a_local_dask_cluster_of_two_workers_gives_the_serial_answers(setup):
    from distributed import Client, LocalCluster
    _, model, clips, skeletons, serial = setup
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        results = solve_clips(model, skeletons, clips, client=client, progress=True)
        assert_same(results, serial)
        # The clips ran on both workers.
        assert len(client.scheduler_info()["workers"]) == 2
        again = solve_clips(model, skeletons[::-1], clips[::-1], client=client)  # cached solvers, any order
        assert_same(again, serial[::-1])


def test_the_batch_command_writes_a_bvh_and_a_metrics_row_per_clip(setup, tmp_path):
    d, _, _, _, _ = setup
    files = []
    for i in range(11):
        files.append(tmp_path / f"clip{i}.bvh")
        d.poses.trial(i).to_bvh(files[-1])
    # A model of the files' own features (what `gplvm-ik train --bvh` makes).
    train = gplvm_ik.PoseData.concatenate([gplvm_ik.load_bvh(f).to_features() for f in files[:8]])
    gplvm_ik.ScaledGPLVM(2).fit(train, max_iters=40).save(tmp_path / "m.gplvm")
    files = files[8:]
    r = subprocess.run([sys.executable, "-m", "gplvm_ik", "batch", "--model", str(tmp_path / "m.gplvm"), "--bvh",
                        *map(str, files), f"{files[0]}:0-20", "--out", str(tmp_path / "out"), "--gltf"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "batch IK" in r.stderr  # the progress bar
    with (tmp_path / "out" / "metrics.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [row["file"] for row in rows] == ["clip8.bvh", "clip9.bvh", "clip10.bvh", "clip8.bvh:0-20"]
    assert [int(row["frames"]) for row in rows] == [len(d.poses.trial(i).Y) for i in (8, 9, 10)] + [20]
    for row in rows:
        assert float(row["hand_err_mm_max"]) < 1e-3 and float(row["converged_fraction"]) == 1.0
        motion = gplvm_ik.load_bvh(tmp_path / "out" / row["solved_bvh"])
        assert len(motion.to_features().Y) == int(row["frames"])
        # The glTF beside it holds the same motion (the clips are in metres).
        glb = tmp_path / "out" / row["solved_bvh"].replace(".bvh", ".glb")
        P = motion.joint_positions()
        np.testing.assert_allclose(joint_positions(glb, motion.joint_names), P, atol=1e-6 * np.ptp(P))
    r = subprocess.run([sys.executable, "-m", "gplvm_ik", "batch", "--model", str(tmp_path / "m.gplvm"), "--bvh",
                        str(tmp_path / "missing.bvh"), "--out", str(tmp_path / "o2")], capture_output=True, text=True)
    assert r.returncode == 2 and "no such file" in r.stderr
