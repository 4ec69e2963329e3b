"""Real-time use: the streaming solver, the per-frame budget and the C++
host's stream mode. Timings stay out of the assertions: they check what a
budget promises (statuses, goals met, the anytime answer) and that a stream
gives a path's frames exactly."""

import os
import subprocess

import numpy as np
import pytest

import gplvm_ik
from gplvm_ik import datasets


@pytest.fixture(scope="module")
def catches():
    return datasets.synthetic_catches(n_trials=5, seed=4)


@pytest.fixture(scope="module", params=[{}, {"dynamics": "gpdm", "dynamics_order": 2}, {"back_constraints": "rbf"}],
                ids=["plain", "gpdm2", "bc"])
def model(request, catches):
    return gplvm_ik.ScaledGPLVM(2, **request.param).fit(catches.poses, max_iters=80, seed=0)


def test_stream_steps_equal_solve_trajectory(catches, model):
    held = catches.poses.trial(4)
    targets = catches.skeleton.effector_positions(held.Y)
    solver = gplvm_ik.IKSolver(model, catches.skeleton)
    path = solver.solve_trajectory(targets)
    stream = solver.stream()
    for _ in range(2):  # and again after a reset
        steps = [stream.step(t) for t in targets]
        np.testing.assert_allclose(np.array([s.y for s in steps]), path.Y, rtol=0, atol=1e-8)
        np.testing.assert_allclose(np.array([s.x for s in steps]), path.X, rtol=0, atol=1e-8)
        assert [s.status for s in steps] == path.statuses
        assert stream.frames == len(targets)
        stream.reset()
    # A stream from another start is the path from there.
    x0 = model.X[7]
    other = solver.solve_trajectory(targets[:10], x0=x0)
    s2 = solver.stream(x0=x0)
    np.testing.assert_allclose(np.array([s2.step(t).y for t in targets[:10]]), other.Y, rtol=0, atol=1e-8)


def test_a_zero_budget_returns_the_projected_warm_start(catches, model):
    data = catches.poses
    i = 30
    target = catches.skeleton.effector_positions(data.Y[i + 2])
    solver = gplvm_ik.IKSolver(model, catches.skeleton, max_ms=0)
    r = solver.solve(target, x0=model.X[i], y0=data.Y[i])
    assert r.status == "deadline"
    np.testing.assert_array_equal(r.x, model.X[i])
    projected = gplvm_ik.IKSolver(model, catches.skeleton).project(target[None], model.X[i][None])
    np.testing.assert_allclose(r.y, projected.Y[0], atol=1e-12)
    assert r.error < 1e-6 * solver.scale


def test_budgeted_frames_meet_the_goal(catches, model):
    held = catches.poses.trial(4)
    targets = catches.skeleton.effector_positions(held.Y)
    free = gplvm_ik.IKSolver(model, catches.skeleton).solve_trajectory(targets)
    tight = gplvm_ik.IKSolver(model, catches.skeleton, max_ms=0.02).solve_trajectory(targets)
    assert set(tight.statuses) <= {"converged", "roundoff", "max_iterations", "deadline"}
    assert "deadline" in tight.statuses
    assert np.max(tight.errors) < 1e-6 * gplvm_ik.IKSolver(model, catches.skeleton).scale
    # A budget that is never reached changes nothing.
    loose = gplvm_ik.IKSolver(model, catches.skeleton, max_ms=1e7).solve_trajectory(targets)
    assert "deadline" not in loose.statuses
    np.testing.assert_array_equal(loose.Y, free.Y)


@pytest.mark.parametrize("bad", [-1.0, float("nan"), float("inf"), True, "5"])
def test_bad_budgets_are_refused(catches, model, bad):
    with pytest.raises(ValueError, match="max_ms"):
        gplvm_ik.IKSolver(model, catches.skeleton, max_ms=bad)


def test_cpp_host_streams_with_and_without_a_budget(catches, tmp_path, consumer_binary):
    data = catches.poses
    model = gplvm_ik.ScaledGPLVM(2, dynamics="gpdm").fit(data, max_iters=60, seed=0)
    model.save(tmp_path / "m.gplvm")
    data.skeleton.save(tmp_path / "m.skel")
    targets = data.skeleton.effector_positions(data.trial(4).Y)
    np.savetxt(tmp_path / "t.csv", targets, delimiter=",", fmt="%.17g")
    args = [consumer_binary, "stream", tmp_path / "m.gplvm", tmp_path / "m.skel", tmp_path / "t.csv"]
    # The host on one BLAS thread, this process on its own count: a model and
    # its dynamics are rebuilt single-threaded, so the answers are the same.
    one_thread = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    out = subprocess.run([*map(str, args), str(tmp_path / "free.csv")], check=True, capture_output=True,
                         text=True, env=one_thread).stdout
    assert "p99" in out and "budget" not in out
    poses = np.loadtxt(tmp_path / "free.csv", delimiter=",", ndmin=2)
    expected = gplvm_ik.IKSolver(model, data.skeleton).solve_trajectory(targets)
    np.testing.assert_array_equal(poses[:, :2], expected.X)
    np.testing.assert_array_equal(poses[:, 2:], expected.Y)
    out = subprocess.run([*map(str, args), str(tmp_path / "tight.csv"), "--max-ms", "0.02"], check=True,
                         capture_output=True, text=True).stdout
    assert "budget 0.020 ms per frame" in out and "cut short" in out
    tight = np.loadtxt(tmp_path / "tight.csv", delimiter=",", ndmin=2)
    err = np.linalg.norm(data.skeleton.effector_positions(tight[:, 2:]) - targets, axis=1)
    assert np.max(err) < 1e-6
    bad = subprocess.run([*map(str, args), str(tmp_path / "x.csv"), "--max-ms", "-3"], capture_output=True, text=True)
    assert bad.returncode != 0 and "--max-ms" in bad.stderr


def test_progress_chunks_carry_the_dynamics_across(catches, model):
    """solve_trajectory(progress=True) solves in chunks: the stream keeps the
    recent frames across them, so the answers are the same."""
    held = catches.poses.trial(4)
    targets = catches.skeleton.effector_positions(held.Y)
    solver = gplvm_ik.IKSolver(model, catches.skeleton)
    whole = solver.solve_trajectory(targets)
    chunked = solver.solve_trajectory(targets, progress=True, chunk=7)
    np.testing.assert_array_equal(chunked.Y, whole.Y)
    np.testing.assert_array_equal(chunked.X, whole.X)


@pytest.mark.parametrize("cap", [3, 15])
def test_the_starts_after_the_warm_one_share_one_budget_per_frame(catches, cap):
    """The restarts of a frame take at most restart_evaluations each and
    max(restart_evaluations, the warm start's evaluations) together, so a
    frame costs at most about twice its warm start (the frame-time tail)."""
    model = gplvm_ik.ScaledGPLVM(2).fit(catches.poses.trial(0).Y, max_iters=60, seed=0)
    targets = catches.skeleton.effector_positions(catches.poses.trial(4).Y)  # a path the model never saw
    solver = gplvm_ik.IKSolver(model, catches.skeleton, restarts=4, restart_evaluations=cap,
                               shared_restart_budget=True)
    warm = gplvm_ik.IKSolver(model, catches.skeleton, restarts=0)
    path = solver.solve_trajectory(targets)
    x, y = solver.start()
    extra = []
    for t, target in enumerate(targets):
        w = warm.solve(target, x, y)  # the frame's warm start alone
        extra.append(path.iterations[t] - w.iterations)
        assert path.iterations[t] - w.iterations <= max(cap, w.iterations), t
        x, y = path.X[t], path.Y[t]
    assert max(extra) > 0  # restarts ran
    assert path.converged_fraction == 1.0
    # Without the shared budget (the default) the restarts together may take more.
    free = gplvm_ik.IKSolver(model, catches.skeleton, restarts=4, restart_evaluations=cap).solve_trajectory(targets)
    assert np.sum(free.iterations) >= np.sum(path.iterations)
    if cap == 15:  # four restarts of up to 15 each, against max(15, the warm start's) together
        assert np.max(free.iterations) > np.max(path.iterations)


def test_restart_trials_meet_the_goals_with_fewer_evaluations(catches, model):
    """screen_evaluations: restarts that do not beat the answer after a short
    trial stop there; the goals are still met, and no frame takes more
    evaluations than the full restarts would."""
    sk = catches.skeleton
    targets = sk.effector_positions(datasets.synthetic_catches(n_trials=1, seed=3).poses.Y[:30])
    full = gplvm_ik.IKSolver(model, sk).solve_trajectory(targets)
    trial = gplvm_ik.IKSolver(model, sk, screen_evaluations=2).solve_trajectory(targets)
    assert "infeasible" not in trial.statuses and np.max(trial.errors) < 1e-6
    assert np.sum(trial.iterations) < np.sum(full.iterations)
    same = gplvm_ik.IKSolver(model, sk, screen_evaluations=0).solve_trajectory(targets)
    np.testing.assert_array_equal(same.Y, full.Y)
    with pytest.raises(ValueError, match="screen_evaluations must be >= 0"):
        gplvm_ik.IKSolver(model, sk, screen_evaluations=-1)
