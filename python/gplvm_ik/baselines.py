"""Baselines without a learned prior, for every comparison to have a
reference (method.md section 6), and the oracle diagnostic."""

from __future__ import annotations

import time
from typing import Optional

import numpy as np
from scipy.optimize import minimize

from gplvm_ik import _core
from gplvm_ik._arrays import as_matrix, as_vector
from gplvm_ik._goal_arrays import as_orientations, as_targets
from gplvm_ik.ik import IKSolver, TrajectoryResult
from gplvm_ik.bounds import LIMIT_MARGIN, ROOT_MARGIN, ROOT_PAD_MM, pose_box
from gplvm_ik.skeleton import Skeleton


def _pose_box(skeleton, train_poses, start_pose, **bounds):
    """gplvm_ik.bounds.pose_box, the training poses checked (and asked for when a bound needs their range)."""
    if train_poses is None and (bounds["root"] == "bounded" or bounds["limits"] == "data"):
        raise ValueError(f"root={bounds['root']!r}, limits={bounds['limits']!r} need the training poses "
                         "(train_poses) whose ranges they keep to")
    Y = None if train_poses is None else as_matrix("train_poses", train_poses, shape_hint="[N, D]")
    if Y is not None and Y.shape[1] != skeleton.feature_dim:
        raise ValueError(f"train_poses have D = {Y.shape[1]} entries; the skeleton's poses {skeleton.feature_dim}")
    return pose_box(skeleton, Y, start_pose, **bounds)


class DLSSolver:
    """Classical IK (method.md section 6): damped least squares from the home
    pose, with a null-space pull toward it, so each frame's answer is the
    least change of the pose parameters from home that meets the targets.
    Same skeleton, targets and result type as ``IKSolver``."""

    def __init__(self, skeleton: Skeleton, home_pose, effectors=("right_hand",), *,
                 damping: float = 1e-3, max_iterations: int = 200, root: str = "free", limits: str = "off",
                 train_poses=None, root_margin: float = ROOT_MARGIN, root_pad_mm: float = ROOT_PAD_MM,
                 limit_margin: float = LIMIT_MARGIN, mm_per_unit: Optional[float] = None):
        """``root`` and ``limits`` as ``IKSolver`` takes them (gplvm_ik.bounds;
        "bounded" and "data" need ``train_poses`` [N, D], whose ranges they
        keep to; "fixed" keeps home's root): every step stays in that box."""
        self.skeleton = skeleton
        self.effectors = [str(e) for e in effectors]
        self.home_pose = as_vector("home_pose", home_pose)
        lower, upper = _pose_box(skeleton, train_poses, self.home_pose, root=root, limits=limits,
                                 root_margin=root_margin, root_pad_mm=root_pad_mm, limit_margin=limit_margin,
                                 mm_per_unit=mm_per_unit)
        self._core = _core.DlsSolver(skeleton.core, self.home_pose, self.effectors, float(damping),
                                     int(max_iterations), lower, upper)

    def solve_trajectory(self, targets, orientations=None) -> TrajectoryResult:
        """Targets [T, 3] (or [T, E, 3]); ``orientations`` as
        ``IKSolver.solve_trajectory`` takes them (met as hard goals too)."""
        t = as_targets(targets, len(self.effectors))
        o = as_orientations(orientations, len(t), self.effectors)
        return TrajectoryResult._from_core(self._core.solve_trajectory(t, np.zeros((0, 0), order="F"), o))


class NearestPoseSolver:
    """The nearest-pose lookup (method.md section 6): per frame, the training
    pose whose effectors (through ``skeleton``'s FK) lie nearest the targets,
    then damped least squares from it (the least change from that pose that
    meets the targets). ``data`` is a PoseData or training poses Y [N, D].
    The lookup is a brute-force search; its time is added to each frame's."""

    def __init__(self, data, skeleton: Skeleton, effectors=("right_hand",), *, damping: float = 1e-3,
                 max_iterations: int = 200, root: str = "free", limits: str = "off",
                 root_margin: float = ROOT_MARGIN, root_pad_mm: float = ROOT_PAD_MM,
                 limit_margin: float = LIMIT_MARGIN, mm_per_unit: Optional[float] = None):
        Y = data.Y if hasattr(data, "Y") else data
        self.Y = as_matrix("Y", Y, shape_hint="[N, D]")
        if self.Y.shape[1] != skeleton.feature_dim:
            raise ValueError(f"training poses have D = {self.Y.shape[1]} entries but the skeleton's layout has "
                             f"{skeleton.feature_dim}")
        self.skeleton = skeleton
        self.effectors = [str(e) for e in effectors]
        # [N, 3E] training effector positions under this skeleton.
        self._points = np.hstack([skeleton.effector_positions(self.Y, e) for e in self.effectors])
        # root and limits as DLSSolver takes them, the ranges from ``data``;
        # "fixed": the training data's mean root (the lookup's poses each bring their own).
        lower, upper = _pose_box(skeleton, self.Y, self.Y.mean(axis=0), root=root, limits=limits,
                                 root_margin=root_margin, root_pad_mm=root_pad_mm, limit_margin=limit_margin,
                                 mm_per_unit=mm_per_unit)
        self._core = _core.DlsSolver(skeleton.core, self.Y[0], self.effectors, float(damping), int(max_iterations),
                                     lower, upper)

    def lookup(self, targets) -> np.ndarray:
        """Indices [T] of the training poses whose stacked effector positions
        [3E] lie nearest each frame's targets [T, 3] (or [T, E, 3])."""
        return self._nearest(as_targets(targets, len(self.effectors)))

    def _nearest(self, t: np.ndarray) -> np.ndarray:
        """The lookup on targets already stacked [T, 3E]; an effector whose
        target is NaN (no position goal) that frame takes no part."""
        m = np.isfinite(t).astype(float)
        tm = np.where(m > 0, t, 0.0)
        d2 = np.sum(tm ** 2, axis=1)[:, None] - 2 * tm @ self._points.T + m @ (self._points ** 2).T
        return np.argmin(d2, axis=1)

    def solve_trajectory(self, targets, orientations=None, lookup=None) -> TrajectoryResult:
        """Targets [T, 3] (or [T, E, 3]); ``orientations`` as
        ``IKSolver.solve_trajectory`` takes them: the lookup compares
        positions only (method.md section 8), DLS from the looked-up pose
        then meets the orientation goals too. ``lookup`` [T, 3] (or [T, E,
        3]): the positions to look up by, where they are not the goals (the
        observed joints of a missing-marker task, whose goals are their
        rotations); default the targets."""
        t = as_targets(targets, len(self.effectors))
        o = as_orientations(orientations, len(t), self.effectors)
        by = t if lookup is None else as_targets(lookup, len(self.effectors))
        if len(by) != len(t):
            raise ValueError(f"lookup must have one row per frame of the targets ({len(t)}); got {len(by)}")
        t0 = time.perf_counter()
        idx = self._nearest(by)
        lookup_ms = (time.perf_counter() - t0) * 1e3 / max(len(t), 1)
        r = TrajectoryResult._from_core(self._core.solve_trajectory(t, np.asfortranarray(self.Y[idx]), o))
        r.ms_per_frame = r.ms_per_frame + lookup_ms
        if r.kinematics_ms is not None:
            r.kinematics_ms = r.kinematics_ms + lookup_ms
        return r


class _NearestLatent:
    """The latent point of one GP (a core ``ScaledGplvm``) whose mean f(x)
    is nearest a target in its metric |W (t - f(x))|^2 over its varying
    columns: from every training latent point, the best ``starts`` refined by
    L-BFGS."""

    def __init__(self, core, starts: int):
        self.core = core
        self.starts = int(starts)
        self.active = np.asarray(core.active_columns)
        self.w = np.asarray(core.w)[self.active]
        self.X = np.asarray(core.X)
        self.train_f = np.asarray(core.predict(self.X).mean)[:, self.active]

    def __call__(self, target) -> np.ndarray:
        t = np.asarray(target, float)[self.active]
        d = np.sum(((self.train_f - t) * self.w) ** 2, axis=1)
        best_x, best = self.X[int(np.argmin(d))], np.inf
        for i in np.argsort(d)[: self.starts]:
            def cost(x):
                f = np.asarray(self.core.predict(x[None, :]).mean)[0, self.active]
                return float(np.sum(((f - t) * self.w) ** 2))
            r = minimize(cost, self.X[i], method="L-BFGS-B")
            if r.fun < best:
                best, best_x = r.fun, r.x
        return np.asarray(best_x)


class OracleSolver:
    """A diagnostic, not a method: it needs the true poses. Per frame, the
    latent point whose f(x) is nearest the true pose in L_IK's metric
    (|W (y* - f(x))|^2 over the varying columns), searched from every
    training latent point (the best three refined by L-BFGS), then f(x)
    projected onto the goals as IK does. It says how much of a pose error is
    the model's capacity (what the oracle still misses) and how much is the
    search (the rest). A true pose's quaternions are first put in the
    hemisphere of the training mean's (q and -q are one rotation, but the
    metric tells them apart: a test trial loaded on its own can hold a
    joint's track, a thigh near 180 degrees, in the other hemisphere).

    For a hierarchical model (``HierarchicalGPLVM``) the pose's centre
    depends on each part's latent point alone: each part's is the nearest
    for its own columns, and the root's the one whose mean leaf latents are
    nearest the parts' (the pose does not depend on it)."""

    def __init__(self, model, skeleton: Skeleton, effectors=("right_hand",), starts: int = 3):
        self.model = model
        self.effectors = [str(e) for e in effectors]
        self.solver = IKSolver(model, skeleton, effectors, restarts=0)
        self.starts = int(starts)
        parts = getattr(model.core, "parts", None)
        if parts is None:  # a flat model: one GP over every column
            self._parts = [(None, _NearestLatent(model.core, starts))]
            self._root = None
        else:
            self._parts = [(np.asarray(p.columns), _NearestLatent(p.model, starts)) for p in parts]
            self._root = _NearestLatent(model.core.root, starts)
        self._mean = np.asarray(model.core.mean) if self._root is None else np.asarray(model.Y).mean(axis=0)
        P = skeleton.pose_dim
        # (slot, rate slot or None) of each quaternion: its velocity columns flip with it.
        self._quaternions = [(s, P + s if skeleton.has_velocities else None)
                             for s in (skeleton.core.rotation_slot(j) for j in skeleton.rotated_joints)]

    def aligned(self, y_true) -> np.ndarray:
        """y_true [D] with each quaternion (and its rate) in the hemisphere of the training mean's."""
        y = np.array(y_true, float)
        for s, r in self._quaternions:
            if y[s:s + 4] @ self._mean[s:s + 4] < 0:
                y[s:s + 4] *= -1
                if r is not None:
                    y[r:r + 4] *= -1
        return y

    def nearest_latent(self, y_true) -> np.ndarray:
        """x [latent_dim] minimising |W (y_true - f(x))|^2, y_true's
        quaternions in the training mean's hemisphere (``aligned``); for a
        hierarchical model z = [x_0, x_1, ..., x_P], part by part."""
        y = self.aligned(y_true)
        if self._root is None:
            return self._parts[0][1](y)
        leaf = np.concatenate([nearest(y[columns]) for columns, nearest in self._parts])
        return np.concatenate([self._root(leaf), leaf])

    def solve_trajectory(self, targets, Y_true, orientations=None) -> TrajectoryResult:
        """Targets [T, 3] (or [T, E, 3]) and optional ``orientations`` as
        ``IKSolver.solve_trajectory`` takes them; Y_true [T, D] the truth."""
        Y_true = as_matrix("Y_true", Y_true, shape_hint="[T, D]")
        t0 = time.perf_counter()
        X = np.array([self.nearest_latent(y) for y in Y_true])
        search_ms = (time.perf_counter() - t0) * 1e3 / max(len(X), 1)
        r = self.solver.project(targets, X, orientations)
        r.ms_per_frame = r.ms_per_frame + search_ms
        return r
