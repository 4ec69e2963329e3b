"""The learned IK reaches what classical IK reaches (issue 24, item 0): the
prior shapes the pose, it must not make a goal the body can reach
unreachable. The searches keep the pose within the training range widened
by itself; a goal beyond it (an unseen jump lifts the hips 25 cm above any
training frame) used to end "infeasible" where DLS met it. Now the best
answer is carried to the goals by damped least squares, status "reached".

On the shared rig trials (skipped without ../shared): a model of three
dribbles, the unseen shot 006_14 with the right hand and the head, the
targets of frames 40-47 raised 25 cm, as the issue reproduces it."""

import pathlib

import numpy as np
import pytest

import gplvm_ik
from gplvm_ik.baselines import DLSSolver
from gplvm_ik.mocap import PoseData, home_pose, subsample

CMU = pathlib.Path(__file__).resolve().parents[2].parent / "shared" / "data" / "cmu"
TRAIN = ("006_02.bvh", "006_10.bvh", "006_12.bvh")
EFFECTORS = ("right_hand", "head")
MET = {"converged", "roundoff", "max_iterations", "deadline", "reached"}


@pytest.fixture(scope="module")
def shot():
    if not all((CMU / f).exists() for f in (*TRAIN, "006_14.bvh")):
        pytest.skip("../shared/data/cmu is not present")
    train = subsample(PoseData.concatenate([gplvm_ik.load_bvh(CMU / f).to_features(25.0, effectors=EFFECTORS)
                                            for f in TRAIN]), 400)
    test = gplvm_ik.load_bvh(CMU / "006_14.bvh").to_features(25.0, effectors=EFFECTORS)
    model = gplvm_ik.ScaledGPLVM(latent_dim=2).fit(train, max_iters=300, seed=0, progress=False)
    targets = np.stack([test.skeleton.effector_positions(test.Y, e) for e in EFFECTORS], axis=1)
    raised = targets.copy()
    raised[40:48, :, 1] += 25.0  # cm: the jump, above every training frame's reach
    return train, test, model, targets, raised


def dls(train, test, targets):
    return DLSSolver(test.skeleton, home_pose(train), list(EFFECTORS)).solve_trajectory(targets)


def goal_errors(skeleton, Y, targets) -> np.ndarray:
    """[T] the largest distance of an effector to its target, from the poses themselves."""
    return np.max([np.linalg.norm(skeleton.effector_positions(Y, e) - targets[:, i], axis=1)
                   for i, e in enumerate(EFFECTORS)], axis=0)


@pytest.mark.parametrize("formulation, restarts", [("reduced", 2), ("reduced", 0), ("joint", 0)])
def test_every_frame_classical_ik_meets_the_learned_ik_meets(shot, formulation, restarts):
    train, test, model, _, raised = shot
    classical = dls(train, test, raised)
    solver = gplvm_ik.IKSolver(model, test.skeleton, list(EFFECTORS), formulation=formulation, restarts=restarts)
    learned = solver.solve_trajectory(raised)
    statuses = np.array(learned.statuses)
    dls_met = np.array(classical.statuses) != "infeasible"
    assert dls_met[41:48].all()  # the case: DLS meets these
    missed = np.flatnonzero(dls_met & ~np.isin(statuses, list(MET)))
    assert missed.size == 0, f"frames {missed} missed: {statuses[missed]}, {learned.errors[missed]}"
    # Met for real, measured on the poses returned (1e-5 of the body's size: the solver's feasible_tol).
    errors = goal_errors(test.skeleton, learned.Y, raised)
    assert np.all(errors[dls_met] <= 1e-5 * solver.scale), errors[dls_met].max()
    # The raised frames are the ones that needed the reach, and only those.
    reached = np.flatnonzero(statuses == "reached")
    assert reached.size > 0 and set(reached) <= set(range(40, 52)), reached
    assert np.all(np.isfinite(learned.Y)) and np.all(np.isfinite(learned.objectives))


def test_a_path_within_reach_needs_no_classical_step(shot):
    """The unraised shot: no frame is carried by DLS (the stage runs only
    when the learned search misses), so the learned answers are unchanged."""
    _, test, model, targets, _ = shot
    r = gplvm_ik.IKSolver(model, test.skeleton, list(EFFECTORS)).solve_trajectory(targets)
    assert "reached" not in r.statuses and "infeasible" not in r.statuses, set(r.statuses)


def test_a_goal_out_of_the_bodys_reach_stays_infeasible(shot):
    """Four metres up is beyond any pose: the best effort, reported missed."""
    _, test, model, targets, _ = shot
    far = targets[60:61].copy()
    far[:, 0, 1] += 400.0
    r = gplvm_ik.IKSolver(model, test.skeleton, list(EFFECTORS)).solve_trajectory(far)
    assert r.statuses == ["infeasible"] and r.errors[0] > 100, (r.statuses, r.errors)
    assert np.all(np.isfinite(r.Y))
