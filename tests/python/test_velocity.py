"""Velocity features: to_features(velocities=True), the skeleton's velocity
columns (layout, files, FK), their sign with the quaternions' when trials
are stacked, and IK's rule along a path (fps (y_t - y_{t-1}) from the
previous answer; a stream gives the same frames)."""

import numpy as np
import pytest

import solved_csv
import gplvm_ik
from gplvm_ik import methods
from gplvm_ik.mocap import finite_difference_rates, home_pose


@pytest.fixture(scope="module")
def files(catch_files):
    return catch_files


def features(path, velocities):
    return gplvm_ik.load_bvh(path).to_features(velocities=velocities)


def test_velocity_columns_are_the_poses_rates_and_fk_ignores_them(files):
    plain, moving = features(files[0], False), features(files[0], True)
    P = plain.skeleton.feature_dim
    assert moving.skeleton.pose_dim == P and moving.skeleton.feature_dim == 2 * P
    assert moving.skeleton.velocity_fps == 25.0 and not plain.skeleton.has_velocities
    np.testing.assert_array_equal(moving.Y[:, :P], plain.Y)
    np.testing.assert_allclose(moving.Y[1:, P:], 25.0 * np.diff(plain.Y, axis=0), rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(moving.Y[0, P:], moving.Y[1, P:])
    names = moving.skeleton.feature_names()
    assert names[P:] == [n + ".rate" for n in names[:P]]
    np.testing.assert_array_equal(moving.skeleton.joint_positions(moving.Y), plain.skeleton.joint_positions(plain.Y))
    np.testing.assert_array_equal(finite_difference_rates(plain.Y[:1], 25.0), np.zeros((1, P)))


def test_the_skeleton_keeps_its_velocity_columns_in_files_and_variants(files, tmp_path):
    sk = features(files[0], True).skeleton
    sk.save(tmp_path / "v.skel")
    back = gplvm_ik.Skeleton.load(tmp_path / "v.skel")
    assert back.velocity_fps == 25.0 and back.feature_dim == sk.feature_dim
    assert sk.with_offsets(sk.offsets * 1.1).velocity_fps == 25.0
    assert sk.with_effectors(["head"]).velocity_fps == 25.0
    assert "velocity columns at 25 Hz" in repr(sk)
    plain = features(files[0], False).skeleton
    plain.save(tmp_path / "p.skel")  # no velocity record: the file as before velocity columns
    assert (tmp_path / "v.skel").stat().st_size == (tmp_path / "p.skel").stat().st_size + 8
    assert not gplvm_ik.Skeleton.load(tmp_path / "p.skel").has_velocities
    with pytest.raises(ValueError, match="velocity_fps must be finite and >= 0"):
        gplvm_ik.Skeleton(sk.joint_names, sk.parents, sk.offsets, velocity_fps=-1.0)


def test_stacking_flips_a_quaternion_track_and_its_rate_together(files):
    a, b = features(files[0], True), features(files[1], True)
    P = a.skeleton.pose_dim
    s = a.skeleton.core.rotation_slot(a.skeleton.rotated_joints[1])
    b.Y[:, s:s + 4] *= -1  # the same motion, the other hemisphere of one joint
    b.Y[:, P + s:P + s + 4] *= -1
    stacked = gplvm_ik.PoseData.concatenate([a, b])
    for lo, hi in stacked.trials:
        Y = stacked.Y[lo:hi]
        np.testing.assert_allclose(Y[1:, P:], 25.0 * np.diff(Y[:, :P], axis=0), rtol=1e-12, atol=1e-12)
    lo, hi = stacked.trials[1]
    assert np.dot(stacked.Y[lo, s:s + 4], stacked.Y[0, s:s + 4]) > 0
    home = home_pose(stacked)  # quaternions renormalised, the rates left as they are
    np.testing.assert_allclose(np.linalg.norm(home[s:s + 4]), 1.0)


@pytest.fixture(scope="module")
def solver(files):
    train = gplvm_ik.PoseData.concatenate([features(f, True) for f in files[:3]])
    model = gplvm_ik.ScaledGPLVM(2).fit(train, max_iters=60, seed=0)
    return gplvm_ik.IKSolver(model, train.skeleton, velocity_from_previous=True), features(files[3], True)


def velocity_residual(solver, Y):
    """The largest |y_t,v - fps (y_t,p - y_t-1,p)| over t >= 1 and the model's varying velocity columns."""
    P, fps = solver.skeleton.pose_dim, solver.skeleton.velocity_fps
    varying = np.ptp(solver.model.Y, axis=0) > 1e-12 * (1 + np.max(np.abs(solver.model.Y), axis=0))
    cols = [c for c in range(P, 2 * P) if varying[c]]
    rule = fps * (Y[1:, [c - P for c in cols]] - Y[:-1, [c - P for c in cols]])
    return np.max(np.abs(Y[1:, cols] - rule))


def test_a_solved_path_keeps_velocities_consistent_with_its_poses(solver):
    ik, test = solver
    targets = test.skeleton.effector_positions(test.Y)
    path = ik.solve_trajectory(targets)
    assert path.errors.max() < 1e-6 and path.converged_fraction == 1.0
    assert velocity_residual(ik, path.Y) < 1e-10
    stream = ik.stream()
    for t, target in enumerate(targets):
        np.testing.assert_array_equal(stream.step(target).y, path.Y[t])
    # One frame with the previous pose given obeys the rule; without it the rates are free.
    one = ik.solve(targets[5], x0=path.X[4], y0=path.Y[4], previous=path.Y[4])
    assert velocity_residual(ik, np.stack([path.Y[4], one.y])) < 1e-10
    free = ik.solve(targets[5], x0=path.X[4], y0=path.Y[4])
    assert velocity_residual(ik, np.stack([path.Y[4], free.y])) > 1e-8  # near, as the GP predicts them: not exact
    np.testing.assert_allclose(ik.with_velocities(free.y, path.Y[4])[:ik.skeleton.pose_dim],
                               free.y[:ik.skeleton.pose_dim])
    with pytest.raises(ValueError, match="previous"):
        ik.solve(targets[5], previous=np.zeros(3))


def test_baselines_run_on_poses_with_velocities(solver, files):
    ik, test = solver
    train = gplvm_ik.PoseData.concatenate([features(f, True) for f in files[:3]])
    for method in ("dls", "nn"):
        result, _ = methods.solve_test(method, None, train, test)
        assert result.errors.max() < 1e-3


def test_the_free_rule_leaves_velocities_to_the_model(solver):
    ik, test = solver
    free = gplvm_ik.IKSolver(ik.model, ik.skeleton)  # the default
    targets = test.skeleton.effector_positions(test.Y)
    path = free.solve_trajectory(targets)
    x, y = free.start()
    for t, target in enumerate(targets):  # one solve per frame from the previous answer, no rule
        r = free.solve(target, x0=x, y0=y)
        np.testing.assert_array_equal(r.y, path.Y[t])
        x, y = r.x, r.y
    assert velocity_residual(free, path.Y) > 1e-8


def test_the_commands_train_and_solve_with_velocity_columns(files, tmp_path):
    import json
    import subprocess
    import sys

    def run(*args):
        return subprocess.run([sys.executable, "-m", "gplvm_ik", *map(str, args)], capture_output=True, text=True)

    out = tmp_path / "v.gplvm"
    r = run("train", "--bvh", *files[:3], "--velocities", "--max-iters", "30", "--out", out, "--quiet")
    assert r.returncode == 0, r.stderr
    assert gplvm_ik.Skeleton.load(tmp_path / "v.skel").has_velocities
    for rule in ("fixed", "free"):
        r = run("solve", "--model", out, "--bvh", files[3], "--velocity-rule", rule, "--out", tmp_path / rule,
                "--quiet")
        assert r.returncode == 0, r.stderr
    fixed, free = (solved_csv.poses(tmp_path / f"{rule}.csv")[:, 2:]
                   for rule in ("fixed", "free"))
    ik = gplvm_ik.IKSolver(gplvm_ik.ScaledGPLVM.load(out), gplvm_ik.Skeleton.load(tmp_path / "v.skel"))
    assert velocity_residual(ik, fixed) < 1e-10 < velocity_residual(ik, free)
    r = run("evaluate", "--train", *files[:3], "--test", files[3], "--method", "bc", "--velocities", "fixed",
            "--max-iters", "30", "--json", tmp_path / "e.json", "--quiet")
    assert r.returncode == 0, r.stderr
    assert json.loads((tmp_path / "e.json").read_text())["velocities"] == "fixed"
