"""How IK results are judged (method.md section 6)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Optional, Sequence

import numpy as np

from gplvm_ik import rotations
from gplvm_ik.skeleton import Skeleton

if TYPE_CHECKING:
    from gplvm_ik.goals import Goals
    from gplvm_ik.ik import TrajectoryResult
    from gplvm_ik.mocap import PoseData


def hand_errors(skeleton: Skeleton, Y, targets, effector: str = "right_hand") -> np.ndarray:
    """|FK_effector(y_t) - p_t| per frame [T], file units."""
    return np.linalg.norm(skeleton.effector_positions(Y, effector) - np.asarray(targets), axis=1)


def effector_steps(skeleton: Skeleton, Y, effector: str) -> np.ndarray:
    """How far the effector moves between consecutive poses of Y [T, D]:
    |FK_e(y_t) - FK_e(y_{t-1})| for t >= 1 [T - 1] (file units). Of a
    planted foot, its sliding per frame (0 when it stays)."""
    Y = np.atleast_2d(Y)
    if len(Y) < 2:
        return np.zeros(0)
    return np.linalg.norm(np.diff(skeleton.effector_positions(Y, effector), axis=0), axis=1)


def orientation_errors_deg(skeleton: Skeleton, Y, orientations, effector: str) -> np.ndarray:
    """The angle (degrees) per frame [T] between the effector frame's world
    orientation in poses Y and the goal ``orientations`` [T, 4] (w, x, y, z)."""
    q = skeleton.effector_orientations(np.atleast_2d(Y), effector)
    g = rotations.normalize(np.atleast_2d(np.asarray(orientations, float)))
    r = rotations.multiply(rotations.conjugate(g), q)  # atan2, not arccos: exact for tiny angles
    return 2 * np.degrees(np.arctan2(np.linalg.norm(r[:, 1:], axis=1), np.abs(r[:, 0])))


def pose_errors_deg(skeleton: Skeleton, Y, Y_true) -> np.ndarray:
    """Per frame [T], the mean over the modelled joints of the geodesic angle
    (degrees) between the solved and the true joint rotation."""
    return joint_errors_deg(skeleton, Y, Y_true, skeleton.rotated_joints)


def joint_errors_deg(skeleton: Skeleton, Y, Y_true, joints: Sequence[int]) -> np.ndarray:
    """Per frame [T], the mean over ``joints`` (indices of modelled joints)
    of the geodesic angle (degrees) between the solved and the true local
    rotation (the missing-marker score: the missing joints)."""
    Y, Y_true = np.atleast_2d(Y), np.atleast_2d(Y_true)
    if len(joints) == 0:
        raise ValueError("joint_errors_deg needs at least one joint")
    angles = []
    for j in joints:
        s = skeleton.core.rotation_slot(j)
        a, b = Y[:, s:s + 4], Y_true[:, s:s + 4]
        cos = np.abs(np.sum(a * b, axis=1)) / (np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1))
        angles.append(2 * np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))
    return np.mean(angles, axis=0)


def pose_steps_deg(skeleton: Skeleton, Y) -> np.ndarray:
    """Per frame t >= 1 [T - 1], the mean geodesic angle over the modelled
    joints between frame t and frame t - 1 (how much the pose moved)."""
    Y = np.atleast_2d(Y)
    return pose_errors_deg(skeleton, Y[1:], Y[:-1]) if len(Y) > 1 else np.zeros(0)


def pose_step_errors_deg(skeleton: Skeleton, Y, Y_true) -> np.ndarray:
    """Per frame t >= 1 [T - 1], |step(solved) - step(true)| (method.md
    section 6): jitter and jumps against what the person really did."""
    return np.abs(pose_steps_deg(skeleton, Y) - pose_steps_deg(skeleton, Y_true))


def median_training_step(X, trials: Sequence) -> float:
    """The median latent step |x_t - x_{t-1}| within the training trials."""
    steps = [np.linalg.norm(np.diff(X[a:b], axis=0), axis=1) for a, b in trials if b - a > 1]
    return float(np.median(np.concatenate(steps))) if steps else float("nan")


def latent_jump_ratio(X_solved, X_train, trials) -> Optional[float]:
    """The largest step of a solved latent trajectory relative to the median
    step of the training trajectories (method.md section 6)."""
    X_solved = np.asarray(X_solved)
    if X_solved.shape[1] == 0 or len(X_solved) < 2:
        return None
    return float(np.max(np.linalg.norm(np.diff(X_solved, axis=0), axis=1)) /
                 median_training_step(X_train, trials))


def training_jump_ratio(X_train, trials) -> Optional[float]:
    """The largest step within the training trajectories relative to their
    median step: ``latent_jump_ratio`` of the training data itself, the
    value a solved path that moves as the data moves stays near (None
    without a trial of two frames)."""
    X_train = np.asarray(X_train)
    steps = [np.linalg.norm(np.diff(X_train[a:b], axis=0), axis=1) for a, b in trials if b - a > 1]
    if not steps or X_train.shape[1] == 0:
        return None
    return float(np.max(np.concatenate(steps)) / median_training_step(X_train, trials))


def _stats(values) -> dict:
    return {"mean": float(np.mean(values)), "max": float(np.max(values))} if len(values) else {"mean": 0.0, "max": 0.0}


def test_metrics(method, result: TrajectoryResult, test: PoseData, label: str, mm_per_unit: float,
                 model=None, train: Optional[PoseData] = None, goals: Optional[Goals] = None,
                 missing_err_deg=None) -> dict:
    """method.md section 6's metrics of one solved path (``result`` of
    ``method`` on ``test``, named ``label``), as ``gplvm-ik evaluate``
    writes them; with ``model`` and ``train``, also the latent jump ratio;
    with ``goals``, also each goal's error by FK of the solved poses against
    its targets (``Goals.targets``: the true path, and for a planted
    effector its plant) (``effectors``: name -> err_mm, orientation_err_deg
    where oriented, and for a planted effector ``sliding_mm``, its
    ``effector_steps`` in mm per frame, mean and max, and ``planted``, its
    ``plant_from``); with ``missing_err_deg`` [T] (a missing-marker task's
    per-frame score, ``gplvm_ik.missing``), its mean and max as
    ``missing_err_deg`` (else None)."""
    pose_err = pose_errors_deg(test.skeleton, result.Y, test.Y)
    step_err = pose_step_errors_deg(test.skeleton, result.Y, test.Y)
    jump = None
    if model is not None and train is not None and result.X.shape[1] > 0:
        jump = latent_jump_ratio(result.X, model.ik_latent, train.trials)
    hand = result.errors * mm_per_unit
    ms = result.ms_per_frame
    per_effector = {}
    if goals is not None:
        targets = goals.targets(test)
        for k, name in enumerate(goals.solved_effectors):
            err = hand_errors(test.skeleton, result.Y, targets[:, k], name)
            entry: dict = {"err_mm": _stats(err * mm_per_unit)}
            if name in goals.oriented:
                entry["orientation_err_deg"] = _stats(orientation_errors_deg(
                    test.skeleton, result.Y, test.skeleton.effector_orientations(test.Y, name), name))
            if name in goals.planted:
                entry["sliding_mm"] = _stats(effector_steps(test.skeleton, result.Y, name) * mm_per_unit)
                entry["planted"] = goals.plant_from
            per_effector[name] = entry
    return {
        "file": label,
        "frames": int(len(test.Y)),
        "goals": None if goals is None else goals.label,
        "effectors": per_effector,
        "hand_err_mm": _stats(hand),
        "pose_err_deg": _stats(pose_err),
        "missing_err_deg": None if missing_err_deg is None else _stats(np.asarray(missing_err_deg)),
        "pose_step_err_deg": _stats(step_err),
        "latent_jump_ratio": jump,
        "ms_per_frame": {"median": float(np.median(ms)), "p95": float(np.percentile(ms, 95)),
                         "p99": float(np.percentile(ms, 99)), "max": float(np.max(ms))},
        "converged_fraction": result.converged_fraction,
    }
