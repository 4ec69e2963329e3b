"""Inverse kinematics: L_IK, SLSQP solves, trajectories, the DLS baseline."""

import pickle
import subprocess
import time

import numpy as np
import pytest

import gplvm_ik
from gplvm_ik import datasets, evaluation
from gplvm_ik.baselines import DLSSolver
from finite_diff import central_gradient, relative_error


@pytest.fixture(scope="module")
def catch_model():
    data = datasets.synthetic_catches(n_trials=6, seed=1)
    model = gplvm_ik.ScaledGPLVM(2).fit(data.poses, max_iters=200, progress=False)
    return data, model


def test_pose_objective_gradient_through_binding(catch_model):
    data, fitted = catch_model
    # The fitted model's noise is tiny (L_IK is stiff and sigma^2 = kxx -
    # k^T K^-1 k cancels to ~1e-7 relative); the same latent points with a
    # moderate beta let central differences resolve 1e-6.
    model = gplvm_ik.ScaledGPLVM.from_parameters(data.poses.Y, fitted.X, fitted.alpha, 50.0, fitted.gamma,
                                                 fitted.w)
    rng = np.random.default_rng(2)
    for i in [3, 40, 101]:
        x = model.X[i] + rng.normal(scale=0.1, size=2)
        y = model.predict(x)[0][0] + rng.normal(scale=0.3, size=data.poses.Y.shape[1]) / model.w
        value, gx, gy = gplvm_ik.pose_objective(model, x, y)
        mean, var = model.predict(x)
        active = model.core.active_columns
        r = (y - mean[0])[active] * model.w[active]
        assert value == pytest.approx(r @ r / (2 * var[0]) + len(active) / 2 * np.log(var[0]) + x @ x / 2,
                                      rel=1e-7)
        fx = central_gradient(lambda v: gplvm_ik.pose_objective(model, v, y)[0], x, h=1e-5)
        fy = central_gradient(lambda v: gplvm_ik.pose_objective(model, x, v)[0], y, h=1e-5)
        assert relative_error(gx, fx) < 1e-6
        assert relative_error(gy, fy) < 1e-6


def test_training_trajectory_meets_every_target_with_training_like_poses(catch_model):
    data, model = catch_model
    solver = gplvm_ik.IKSolver(model, data.skeleton)
    a, b = data.trials[2]
    truth = data.poses.Y[a:b]
    targets = data.skeleton.effector_positions(truth)
    result = solver.solve_trajectory(targets)
    assert result.X.shape == (b - a, 2) and result.Y.shape == truth.shape
    assert result.errors.shape == (b - a,) and len(result.statuses) == b - a
    assert np.all(result.errors < 1e-3)  # metres: below 1 mm on every frame
    np.testing.assert_allclose(result.errors, evaluation.hand_errors(data.skeleton, result.Y, targets),
                               atol=1e-12)
    assert all(s != "infeasible" for s in result.statuses)
    pose_err = evaluation.pose_errors_deg(data.skeleton, result.Y, truth)
    dls = DLSSolver(data.skeleton, data.home_pose).solve_trajectory(targets)
    dls_err = evaluation.pose_errors_deg(data.skeleton, dls.Y, truth)
    assert np.mean(pose_err) < 2.0, np.mean(pose_err)
    assert np.mean(pose_err) < 0.5 * np.mean(dls_err)  # the learned prior beats no prior
    assert np.all(result.ms_per_frame > 0)


def test_unreachable_target_gives_best_effort_not_an_exception(catch_model):
    data, model = catch_model
    solver = gplvm_ik.IKSolver(model, data.skeleton)
    t0 = time.perf_counter()
    r = solver.solve([5.0, 1.0, 0.0])
    assert time.perf_counter() - t0 < 5
    assert r.status == "infeasible" and r.error > 3.0 and np.all(np.isfinite(r.y))
    soft = gplvm_ik.IKSolver(model, data.skeleton, weights=[100.0]).solve([5.0, 1.0, 0.0])
    assert soft.status != "infeasible"
    reach = data.skeleton.effector_positions(data.poses.Y[10])
    assert soft.error > gplvm_ik.IKSolver(model, data.skeleton).solve(reach).error


@pytest.mark.parametrize("bad, message", [
    (np.array([np.nan, 0.0, 0.0]), "finite"),
    (np.zeros(4), "target must be"),
    (np.zeros((2, 3)), "target must be"),
])
def test_bad_targets(catch_model, bad, message):
    data, model = catch_model
    with pytest.raises(ValueError, match=message):
        gplvm_ik.IKSolver(model, data.skeleton).solve(bad)


def test_bad_trajectory_input(catch_model):
    data, model = catch_model
    solver = gplvm_ik.IKSolver(model, data.skeleton)
    with pytest.raises(ValueError, match="targets must be"):
        solver.solve_trajectory(np.zeros((5, 4)))
    with pytest.raises(ValueError, match="finite"):
        solver.solve_trajectory(np.full((3, 3), np.inf))
    with pytest.raises(ValueError, match="unknown effector 'left_hand'"):
        gplvm_ik.IKSolver(model, data.skeleton, effectors=["left_hand"])
    other = gplvm_ik.Skeleton(["a"], [-1], [[0, 0, 0]], None, [0], [0], [("right_hand", 0, [0, 1, 0])])
    # The model knows its rig, and names the first difference...
    with pytest.raises(ValueError, match="the model was trained on a rig whose joint 0 is 'torso'; the skeleton's "
                                         "joint 0 is 'a'"):
        gplvm_ik.IKSolver(model, other)
    # ...and one that does not (fitted on bare poses, or an old file) still compares the layouts.
    bare = pickle.loads(pickle.dumps(model))
    bare.rig = None
    with pytest.raises(ValueError, match="do not describe the same features"):
        gplvm_ik.IKSolver(bare, other)


def test_parallel_trajectories_equal_serial_ones(catch_model):
    data, model = catch_model
    solver = gplvm_ik.IKSolver(model, data.skeleton)
    paths = [data.skeleton.effector_positions(data.poses.Y[a:b]) for a, b in data.trials[:4]]
    parallel = solver.solve_trajectories(paths, threads=2)
    for path, par in zip(paths, parallel):
        serial = solver.solve_trajectory(path)
        np.testing.assert_array_equal(par.Y, serial.Y)
        np.testing.assert_array_equal(par.X, serial.X)
        assert par.statuses == serial.statuses


def test_progress_chunks_give_the_same_answers(catch_model, capsys):
    data, model = catch_model
    solver = gplvm_ik.IKSolver(model, data.skeleton)
    a, b = data.trials[0]
    targets = data.skeleton.effector_positions(data.poses.Y[a:b])
    plain = solver.solve_trajectory(targets)
    chunked = solver.solve_trajectory(targets, progress=True, chunk=7)
    np.testing.assert_array_equal(plain.Y, chunked.Y)
    assert "solving IK" in capsys.readouterr().err


def test_dls_baseline_is_least_change_from_home(catch_model):
    data, _ = catch_model
    dls = DLSSolver(data.skeleton, data.home_pose)
    home_hand = data.skeleton.effector_positions(data.home_pose)
    r = dls.solve_trajectory(np.tile(home_hand, (3, 1)))
    np.testing.assert_allclose(r.Y, np.tile(data.home_pose, (3, 1)), atol=1e-9)
    targets = data.skeleton.effector_positions(data.poses.Y[20:30])
    r = dls.solve_trajectory(targets)
    assert np.all(r.errors < 1e-6) and r.X.shape == (10, 0)
    # Any other pose meeting the same target changes the pose more.
    far = np.linalg.norm(data.poses.Y[20:30] - data.home_pose, axis=1)
    near = np.linalg.norm(r.Y - data.home_pose, axis=1)
    assert np.all(near <= far + 1e-9)


def test_cpp_host_gives_pythons_answers(catch_model, tmp_path, consumer_binary):
    data, model = catch_model
    model.save(tmp_path / "model.gplvm")
    data.skeleton.save(tmp_path / "skeleton.skel")
    a, b = data.trials[1]
    targets = data.skeleton.effector_positions(data.poses.Y[a:b])
    np.savetxt(tmp_path / "targets.csv", targets, delimiter=",", fmt="%.17g")
    out = subprocess.run([consumer_binary, "ik", str(tmp_path / "model.gplvm"), str(tmp_path / "skeleton.skel"),
                          str(tmp_path / "targets.csv"), str(tmp_path / "poses.csv")],
                         check=True, capture_output=True, text=True).stdout
    assert "latency" in out and "p95" in out
    poses = np.loadtxt(tmp_path / "poses.csv", delimiter=",", ndmin=2)
    expected = gplvm_ik.IKSolver(model, data.skeleton).solve_trajectory(targets)
    np.testing.assert_array_equal(poses[:, :2], expected.X)
    np.testing.assert_array_equal(poses[:, 2:], expected.Y)


def test_reduced_and_joint_formulations_agree(catch_model):
    data, model = catch_model
    a, b = data.trials[3]
    truth = data.poses.Y[a:b]
    targets = data.skeleton.effector_positions(truth)
    reduced = gplvm_ik.IKSolver(model, data.skeleton, restarts=0)
    joint = gplvm_ik.IKSolver(model, data.skeleton, restarts=0, formulation="joint")
    for t in range(0, b - a, 7):
        x0, y0 = model.X[a + t], truth[t]
        r, j = reduced.solve(targets[t], x0=x0, y0=y0), joint.solve(targets[t], x0=x0, y0=y0)
        assert r.error < 1e-6 and j.error < 1e-6
        # The reduced answer is a KKT point: dL/dy lies in the span of the goal
        # Jacobian rows. Measured in whitened pose units u_k = w_k y_k / sigma
        # (the solver's metric, where L_IK's curvature is 1): in raw units one
        # entry with w_k in the thousands magnifies y's rounding a thousandfold.
        _, gx, gy = gplvm_ik.pose_objective(model, r.x, r.y)
        J = data.skeleton.effector_jacobian(r.y)
        act = model.core.active_columns
        s2 = float(np.ravel(model.predict(r.x[None])[1])[0])
        to_u = np.sqrt(s2) / model.w[act]  # d/du = d/dy * sigma / w
        gu, Ju = gy[act] * to_u, J[:, act] * to_u
        lam, *_ = np.linalg.lstsq(Ju.T, gu, rcond=None)
        assert np.linalg.norm(Ju.T @ lam - gu) <= 1e-6 * np.linalg.norm(gu) + 1e-12
        assert r.objective <= j.objective + 1e-6 * abs(j.objective) + 1e-6
    with pytest.raises(ValueError, match="formulation"):
        gplvm_ik.IKSolver(model, data.skeleton, formulation="magic")


def test_orientation_goals(catch_model):
    data, model = catch_model
    skel = data.skeleton
    from gplvm_ik import rotations
    y_true = data.poses.Y[60]
    target = skel.effector_positions(y_true)
    # The hand frame's world orientation in the true pose, from FK of the chain.
    wrist = skel.joint_index(skel.effector("right_hand")[0])
    R = np.eye(3)
    chain, j = [], wrist
    while j >= 0:
        chain.append(j)
        j = skel.parents[j]
    for j in reversed(chain):
        s = skel.core.rotation_slot(j)
        q = y_true[s:s + 4] if s >= 0 else skel.fixed_rotations[j]
        R = R @ rotations.to_matrix(q)
    from scipy.spatial.transform import Rotation
    x, y, z, w = Rotation.from_matrix(R).as_quat()
    solver = gplvm_ik.IKSolver(model, skel)
    r = solver.solve(target, orientation=[w, x, y, z])
    assert r.error < 1e-6 and r.orientation_error < 1e-5 and r.status != "infeasible"
    traj = solver.solve_trajectory(np.tile(target, (3, 1)), orientations=np.tile([w, x, y, z], (3, 1)))
    assert np.all(traj.orientation_errors < 1e-5)
    with pytest.raises(ValueError, match="unit quaternions"):
        solver.solve(target, orientation=[2.0, 0, 0, 0])
    with pytest.raises(ValueError, match="orientation must be"):
        solver.solve(target, orientation=[1.0, 0, 0])


def test_trajectory_reports_where_the_time_goes(catch_model):
    data, model = catch_model
    a, b = data.trials[1]
    targets = data.skeleton.effector_positions(data.poses.Y[a:a + 12])
    x0, y0 = model.X[a], data.poses.Y[a]
    reduced = gplvm_ik.IKSolver(model, data.skeleton).solve_trajectory(targets, x0=x0, y0=y0)
    joint = gplvm_ik.IKSolver(model, data.skeleton, restarts=0, formulation="joint").solve_trajectory(
        targets, x0=x0, y0=y0)
    for r in (reduced, joint):
        assert r.model_ms.shape == r.kinematics_ms.shape == r.projection_iterations.shape == (12,)
        assert np.all(r.model_ms > 0) and np.all(r.kinematics_ms > 0)
        assert np.all(r.model_ms + r.kinematics_ms <= r.ms_per_frame * 1.0001)
    # Every reduced evaluation projects (at least one Gauss-Newton iteration); joint never does.
    assert np.all(reduced.projection_iterations >= reduced.iterations)
    assert np.all(joint.projection_iterations == 0)
    both = gplvm_ik.TrajectoryResult.concatenate([reduced, joint])
    assert both.model_ms.shape == (24,) and both.projection_iterations[12:].sum() == 0
    dls = gplvm_ik.baselines.DLSSolver(data.skeleton, data.home_pose).solve_trajectory(targets)
    assert np.all(dls.model_ms == 0) and np.allclose(dls.kinematics_ms, dls.ms_per_frame)
