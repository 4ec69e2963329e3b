"""Baselines without a learned prior, for every comparison to have a reference."""

from __future__ import annotations


from gplvm_ik import _core
from gplvm_ik._arrays import as_vector
from gplvm_ik.ik import TrajectoryResult, _targets
from gplvm_ik.skeleton import Skeleton


class DLSSolver:
    """Classical IK (method.md section 6): damped least squares from the home
    pose, with a null-space pull toward it, so each frame's answer is the
    least change of the pose parameters from home that meets the targets.
    Same skeleton, targets and result type as ``IKSolver``."""

    def __init__(self, skeleton: Skeleton, home_pose, effectors=("right_hand",), *,
                 damping: float = 1e-3, max_iterations: int = 200):
        self.skeleton = skeleton
        self.effectors = [str(e) for e in effectors]
        self.home_pose = as_vector("home_pose", home_pose)
        self._core = _core.DlsSolver(skeleton.core, self.home_pose, self.effectors, float(damping),
                                     int(max_iterations))

    def solve_trajectory(self, targets) -> TrajectoryResult:
        return TrajectoryResult._from_core(self._core.solve_trajectory(_targets(targets, len(self.effectors))))
