"""Bounds from the data (issue 25, item 2): root modes, ``root="free" |
"bounded" | "fixed"``, and joint limits, ``limits="off" | "data"``, in
every solver (the learned IK in both formulations, the lookup + DLS, DLS).

Bounded keeps each root entry (the root joint's translation and its
quaternion) within its training range widened by the margin (10% of the
range) and, on the translation, the pad (2 cm); fixed keeps the start
pose's root. A target only a flying body reaches is then missed, with the
arm stretched toward it, and reported so.

On the synthetic catches (the seated character, root ``torso`` translated
and rotated; metres), and on the shared rig trials where they are present
(the issue's 250 cm target on the Character Creator rig)."""

import pathlib

import numpy as np
import pytest

import gplvm_ik
from gplvm_ik import datasets
from gplvm_ik.baselines import DLSSolver, NearestPoseSolver
from gplvm_ik.evaluation import pose_errors_deg
from gplvm_ik.mocap import PoseData, home_pose, subsample
from gplvm_ik.bounds import joint_columns, pose_box, root_columns
from gplvm_ik.units import infer_mm_per_unit

CMU = pathlib.Path(__file__).resolve().parents[2].parent / "shared" / "data" / "cmu"
MET = {"converged", "roundoff", "max_iterations", "deadline", "reached"}
MARGIN, PAD_MM = 0.1, 20.0


@pytest.fixture(scope="module")
def catches():
    """A model of six synthetic catches, a held-out one, and its right-hand
    path with frames 20-29 raised and pushed out by 0.5 m (beyond the arm
    unless the torso moves: the free root goes for it)."""
    data = datasets.synthetic_catches(n_trials=7, seed=3).poses
    train = PoseData.concatenate([data.trial(i) for i in range(6)])
    test = data.trial(6)
    model = gplvm_ik.ScaledGPLVM(latent_dim=2).fit(subsample(train, 300), max_iters=150, seed=0, progress=False)
    targets = test.skeleton.effector_positions(test.Y, "right_hand")
    far = targets.copy()
    far[20:30, 1] += 0.5
    far[20:30, 2] += 0.5
    return train, test, model, targets, far


def _box(skeleton, Y):
    t, r = root_columns(skeleton)
    cols = np.concatenate([t, r])
    lo, hi = Y[:, cols].min(axis=0), Y[:, cols].max(axis=0)
    pad = MARGIN * (hi - lo)
    pad[:len(t)] += PAD_MM / infer_mm_per_unit(skeleton)[0]
    return cols, lo - pad, hi + pad


def _solvers(model, train, test, root, limits="off"):
    sk = test.skeleton
    return {
        "ik reduced": gplvm_ik.IKSolver(model, sk, ["right_hand"], root=root, limits=limits),
        "ik joint": gplvm_ik.IKSolver(model, sk, ["right_hand"], root=root, limits=limits, formulation="joint",
                                      restarts=0),
        "dls": DLSSolver(sk, home_pose(train), ["right_hand"], root=root, limits=limits, train_poses=model.Y),
        "nn": NearestPoseSolver(model.Y, sk, ["right_hand"], root=root, limits=limits),
    }


def test_the_root_columns_are_the_root_joints_translation_and_quaternion(catches):
    _, test, _, _, _ = catches
    sk = test.skeleton
    t, r = root_columns(sk)
    assert list(t) == [0, 1, 2]  # torso: the only translated joint, first
    assert len(r) == 4 and r[0] == 3 * len(sk.translated_joints)  # the first rotated joint is the root
    assert sk.joint_names[sk.rotated_joints[0]] == sk.joint_names[next(j for j, p in enumerate(sk.parents) if p < 0)]


@pytest.mark.parametrize("root", ["bounded", "fixed"])
def test_every_solver_keeps_the_root_and_reports_the_far_target_missed(catches, root):
    train, test, model, _, far = catches
    cols, lo, hi = _box(test.skeleton, model.Y)
    for name, solver in _solvers(model, train, test, root).items():
        r = solver.solve_trajectory(far)
        roots = r.Y[:, cols]
        if root == "bounded":
            assert np.all(roots >= lo - 1e-9) and np.all(roots <= hi + 1e-9), \
                (name, np.max(lo - roots), np.max(roots - hi))
        else:
            assert np.allclose(roots, roots[0], atol=1e-12), (name, np.ptp(roots, axis=0).max())
        statuses = np.array(r.statuses)
        missed = ~np.isin(statuses, list(MET))
        assert missed[20:30].all(), (name, statuses[20:30], r.errors[20:30])
        # The arm reaches toward it: the hand is nearer the target than at the start of the raise.
        hand = test.skeleton.effector_positions(r.Y, "right_hand")
        gap = np.linalg.norm(hand[20:30] - far[20:30], axis=1)
        assert np.all(gap < np.linalg.norm(far[20:30] - far[19], axis=1)), (name, gap)
        assert np.all(np.isfinite(r.Y))


def test_the_free_root_goes_for_the_far_target(catches):
    """The case bounded guards against: free, the solvers meet the far
    target by moving the root past the bounded box (so the test above can fail)."""
    train, test, model, _, far = catches
    cols, lo, hi = _box(test.skeleton, model.Y)
    for name, solver in _solvers(model, train, test, "free").items():
        r = solver.solve_trajectory(far)
        outside = (r.Y[20:30, cols] < lo) | (r.Y[20:30, cols] > hi)
        assert outside.any(), name
        assert np.isin(np.array(r.statuses)[20:30], list(MET)).any(), name


def test_bounded_costs_little_on_a_path_within_the_training_range(catches):
    """A held-out catch of the same kind: bounded meets every goal free
    meets, and its poses are as good (the search's path differs with the
    tighter box, so the answers are not identical)."""
    train, test, model, targets, _ = catches
    free = gplvm_ik.IKSolver(model, test.skeleton, ["right_hand"]).solve_trajectory(targets)
    bounded = gplvm_ik.IKSolver(model, test.skeleton, ["right_hand"], root="bounded").solve_trajectory(targets)
    assert np.isin(bounded.statuses, list(MET)).all()
    err_free = pose_errors_deg(test.skeleton, free.Y, test.Y).mean()
    err_bounded = pose_errors_deg(test.skeleton, bounded.Y, test.Y).mean()
    assert err_bounded <= 1.05 * err_free, (err_bounded, err_free)


def test_the_margin_and_pad_set_the_box(catches):
    train, test, model, _, far = catches
    sk = test.skeleton
    t, _ = root_columns(sk)
    wide = gplvm_ik.IKSolver(model, sk, ["right_hand"], root="bounded", root_margin=0.0, root_pad_mm=300.0)
    r = wide.solve_trajectory(far)
    lo, hi = model.Y[:, t].min(axis=0), model.Y[:, t].max(axis=0)
    pad = 300.0 / infer_mm_per_unit(sk)[0]
    assert np.all(r.Y[:, t] >= lo - pad - 1e-9) and np.all(r.Y[:, t] <= hi + pad + 1e-9)
    lower, upper = pose_box(sk, model.Y, None, root="bounded", root_margin=0.0, root_pad_mm=300.0)
    np.testing.assert_allclose(lower[t], lo - pad)
    np.testing.assert_allclose(upper[t], hi + pad)
    assert np.all(np.isinf(np.delete(lower, np.concatenate([t, root_columns(sk)[1]]))))


@pytest.mark.parametrize("max_ms", [None, 10000.0, 0.0])
def test_fixed_keeps_the_start_poses_root_in_the_learned_ik(catches, max_ms):
    """Along a path the start pose is each frame's warm start, so the root
    stays where the path's first answer put it, with a time budget too (its
    quick projection first, then the search; a zero budget: the projection
    alone), and frame by frame through a stream."""
    _, test, model, targets, _ = catches
    cols = np.concatenate(root_columns(test.skeleton))
    solver = gplvm_ik.IKSolver(model, test.skeleton, ["right_hand"], root="fixed", max_ms=max_ms)
    avatars = solver.streams(1)
    for Y in (solver.solve_trajectory(targets).Y, np.array([avatars.step(t[None])[0].y for t in targets[:15]])):
        np.testing.assert_allclose(Y[:, cols], np.broadcast_to(Y[0, cols], Y[:, cols].shape), atol=1e-12)


@pytest.mark.parametrize("kwargs, message", [
    ({"root": "floating"}, "root must be one of 'free', 'bounded', 'fixed'"),
    ({"root": "bounded", "root_margin": -0.1}, "root_margin"),
    ({"root": "bounded", "root_margin": float("nan")}, "root_margin"),
    ({"root": "bounded", "root_pad_mm": -1.0}, "pad"),
    ({"limits": "on"}, "limits must be one of 'off', 'data'"),
    ({"limits": "data", "limit_margin": float("inf")}, "limit_margin"),
])
def test_bad_root_options_are_refused(catches, kwargs, message):
    train, test, model, _, _ = catches
    with pytest.raises(ValueError, match=message):
        gplvm_ik.IKSolver(model, test.skeleton, ["right_hand"], **kwargs)
    with pytest.raises(ValueError, match=message):
        DLSSolver(test.skeleton, home_pose(train), ["right_hand"], train_poses=model.Y, **kwargs)


def test_bounded_classical_ik_needs_the_training_poses(catches):
    train, test, _, _, _ = catches
    with pytest.raises(ValueError, match="train_poses"):
        DLSSolver(test.skeleton, home_pose(train), ["right_hand"], root="bounded")
    with pytest.raises(ValueError, match="train_poses"):
        DLSSolver(test.skeleton, home_pose(train), ["right_hand"], limits="data")


def test_joint_limits_hold_in_every_solver(catches):
    """limits="data": every modelled joint's quaternion entries within their
    training range widened by 10%, also on the far target (the arm stops at
    its limits and the frame is missed); free of limits the same target
    takes some joint past them (so the bound is what holds it)."""
    train, test, model, _, far = catches
    sk = test.skeleton
    cols = joint_columns(sk)
    lo, hi = model.Y[:, cols].min(axis=0), model.Y[:, cols].max(axis=0)
    lo, hi = lo - MARGIN * (hi - lo), hi + MARGIN * (hi - lo)
    for name, solver in _solvers(model, train, test, "bounded", "data").items():
        r = solver.solve_trajectory(far)
        q = r.Y[:, cols]
        assert np.all(q >= lo - 1e-9) and np.all(q <= hi + 1e-9), (name, np.max(lo - q), np.max(q - hi))
        assert not np.isin(np.array(r.statuses)[20:30], list(MET)).any(), name
    for name, solver in _solvers(model, train, test, "bounded", "off").items():
        q = solver.solve_trajectory(far).Y[:, cols]
        assert np.any((q < lo) | (q > hi)), name


def test_a_dls_box_of_the_wrong_size_or_inverted_is_refused(catches):
    train, test, _, _, _ = catches
    sk, D = test.skeleton, test.skeleton.feature_dim
    with pytest.raises(ValueError, match="D = "):
        gplvm_ik._core.DlsSolver(sk.core, home_pose(train), ["right_hand"], 1e-3, 200, np.zeros(3), np.ones(3))
    with pytest.raises(ValueError, match="lower <= upper"):
        gplvm_ik._core.DlsSolver(sk.core, home_pose(train), ["right_hand"], 1e-3, 200, np.ones(D), np.zeros(D))


@pytest.fixture(scope="module")
def rig():
    files = ("002_05.bvh", "006_14.bvh")
    if not all((CMU / f).exists() for f in (*files, "006_02.bvh")):
        pytest.skip("../shared/data/cmu is not present")
    train = subsample(PoseData.concatenate([gplvm_ik.load_bvh(CMU / f).to_features(25.0) for f in files]), 400)
    test = gplvm_ik.load_bvh(CMU / "006_02.bvh").to_features(25.0)
    model = gplvm_ik.ScaledGPLVM(latent_dim=2).fit(train, max_iters=200, seed=0, progress=False)
    return train, test, model


def test_the_issues_250_cm_target_stays_grounded_when_bounded(rig):
    """The issue's case: a hand target at y = 250 cm (the rig is in cm).
    Free, the hips rise to meet it; bounded, the hips stay within their
    box, the arm stretches toward it and the frame is reported missed."""
    train, test, model = rig
    sk = test.skeleton
    hand = sk.effector_positions(test.Y[:1], "right_hand")
    target = hand.copy()
    target[0, 1] = 250.0
    cols, lo, hi = _box(sk, model.Y)
    t, _ = root_columns(sk)
    free = gplvm_ik.IKSolver(model, sk, ["right_hand"]).solve_trajectory(target)
    bounded = gplvm_ik.IKSolver(model, sk, ["right_hand"], root="bounded").solve_trajectory(target)
    assert free.statuses[0] in MET and free.Y[0, t[1]] > hi[1]  # the hips flew
    assert bounded.statuses[0] not in MET, bounded.statuses
    assert np.all(bounded.Y[0, cols] >= lo - 1e-9) and np.all(bounded.Y[0, cols] <= hi + 1e-9)
    reached = sk.effector_positions(bounded.Y, "right_hand")[0, 1]
    assert reached > hand[0, 1] + 10.0, (reached, hand[0, 1])  # the arm stretched up
