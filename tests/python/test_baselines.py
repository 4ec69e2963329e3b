"""The baselines a learned prior is judged against: the nearest-pose lookup
and the oracle diagnostic, and the pose step error."""

import numpy as np
import pytest

import gplvm_ik
from gplvm_ik import datasets, evaluation
from gplvm_ik.baselines import NearestPoseSolver, OracleSolver


@pytest.fixture(scope="module")
def catches():
    return datasets.synthetic_catches(n_trials=4, seed=7)


@pytest.fixture(scope="module")
def model(catches):
    return gplvm_ik.ScaledGPLVM(2).fit(catches.poses, max_iters=80, seed=0)


def test_nearest_pose_returns_the_training_pose_on_a_training_path(catches):
    data = catches.poses
    idx = np.arange(10, 40, 3)
    targets = data.skeleton.effector_positions(data.Y[idx])
    nn = NearestPoseSolver(data, data.skeleton)
    found = nn.lookup(targets)
    # The data holds frames where the hand rests: any of them is a nearest pose.
    np.testing.assert_allclose(data.skeleton.effector_positions(data.Y[found]), targets, atol=1e-12)
    assert np.sum(found == idx) >= len(idx) - 3
    r = nn.solve_trajectory(targets)
    # The looked-up pose already meets its target: DLS changes nothing.
    np.testing.assert_allclose(r.Y, data.Y[found], atol=1e-9)
    assert r.statuses == ["converged"] * len(idx)


def test_nearest_pose_meets_new_targets_with_the_least_change(catches):
    data = catches.poses
    targets = data.skeleton.effector_positions(data.Y[5:25]) + np.array([0.03, -0.02, 0.01])
    nn = NearestPoseSolver(data.Y, data.skeleton)
    r = nn.solve_trajectory(targets)
    assert np.max(r.errors) < 1e-6
    # The answer stays near the looked-up pose (a small correction).
    looked = data.Y[nn.lookup(targets)]
    assert np.max(evaluation.pose_errors_deg(data.skeleton, r.Y, looked)) < 15
    with pytest.raises(ValueError, match="D = "):
        NearestPoseSolver(data.Y[:, :5], data.skeleton)


def test_oracle_finds_the_training_latent_points(catches, model):
    data = catches.poses
    idx = np.array([3, 17, 60, 101])
    oracle = OracleSolver(model, data.skeleton)
    targets = data.skeleton.effector_positions(data.Y[idx])
    r = oracle.solve_trajectory(targets, data.Y[idx])
    # f(x_i) is within the model's noise of y_i, so the oracle's pose is the
    # training pose (to a fraction of a degree) and meets the target.
    assert np.max(r.errors) < 1e-8
    assert np.max(evaluation.pose_errors_deg(data.skeleton, r.Y, data.Y[idx])) < 1.0
    # Its pose error on a held-out path is a lower bound the default IK does not beat by much.
    held = data.trial(3)
    t = data.skeleton.effector_positions(held.Y)
    ro = oracle.solve_trajectory(t, held.Y)
    ri = gplvm_ik.IKSolver(model, data.skeleton).solve_trajectory(t)
    eo = evaluation.pose_errors_deg(data.skeleton, ro.Y, held.Y).mean()
    ei = evaluation.pose_errors_deg(data.skeleton, ri.Y, held.Y).mean()
    assert eo < ei + 0.5


def test_oracle_ignores_the_sign_of_a_true_quaternion(catches, model):
    """q and -q are one rotation: a test trial loaded on its own can hold a
    joint's track in the other hemisphere from the training data's, and the
    oracle must find the same latent point for it (it matched -q against
    f(x) and chose nonsense: 62.7 degrees on a missing leg, docs/benchmarks)."""
    data = catches.poses
    idx = np.array([3, 17, 60, 101])
    flipped = data.Y[idx].copy()
    s = data.skeleton.core.rotation_slot(data.skeleton.joint_index("right_forearm"))
    flipped[:, s:s + 4] *= -1
    oracle = OracleSolver(model, data.skeleton)
    for y, f in zip(data.Y[idx], flipped):
        np.testing.assert_allclose(oracle.aligned(f), oracle.aligned(y))
        np.testing.assert_allclose(oracle.nearest_latent(f), oracle.nearest_latent(y), atol=1e-9)
    targets = data.skeleton.effector_positions(data.Y[idx])
    r = oracle.solve_trajectory(targets, flipped)
    assert np.max(evaluation.pose_errors_deg(data.skeleton, r.Y, data.Y[idx])) < 1.0


def test_project_keeps_the_latent_point_and_meets_the_goal(catches, model):
    solver = gplvm_ik.IKSolver(model, catches.skeleton)
    X = model.X[[4, 9]] + 0.05
    targets = catches.skeleton.effector_positions(model.predict(X)[0]) + 0.01
    r = solver.project(targets, X)
    np.testing.assert_array_equal(r.X, X)
    assert np.max(r.errors) < 1e-8


def test_pose_step_error():
    data = datasets.synthetic_catches(n_trials=1, seed=2).poses
    Y = data.Y[10:30]  # moving frames (the trial starts at rest)
    sk = data.skeleton
    assert np.all(evaluation.pose_step_errors_deg(sk, Y, Y) == 0)
    # A solution frozen at the first frame errs by exactly the true steps.
    frozen = np.repeat(Y[:1], len(Y), axis=0)
    np.testing.assert_allclose(evaluation.pose_step_errors_deg(sk, frozen, Y), evaluation.pose_steps_deg(sk, Y),
                               atol=1e-6)
    assert len(evaluation.pose_steps_deg(sk, Y)) == 19 and np.all(evaluation.pose_steps_deg(sk, Y) > 0)
