"""Missing markers as a task (method.md section 9): every modelled joint but
the missing ones is observed (its rotation in the capture, an orientation
goal on an effector at that joint, and the root's height, a position goal
on the root's); a method fills in the missing joints, and is scored on
their mean geodesic error against the capture (degrees).

``MissingJoints.of(skeleton, "right_leg")`` resolves a preset of
``MISSING_PRESETS`` or a list of joint names; ``solve_missing`` solves a
test path's task with any method of ``gplvm_ik.methods`` (the lookup
compares the observed joints' positions, which their rotations and the
root height give; DLS leaves the missing joints at home, ``mean`` at the
mean training pose) and returns the result with its scores.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Dict, List, Optional, Sequence, Tuple, Union

import numpy as np

from gplvm_ik import rigs
from gplvm_ik._names import did_you_mean
from gplvm_ik.evaluation import joint_errors_deg
from gplvm_ik.goals import Goals
from gplvm_ik.ik import TrajectoryResult
from gplvm_ik.methods import Problem, lookup
from gplvm_ik.mocap import PoseData
from gplvm_ik.skeleton import Skeleton

# A preset: the limbs (rigs.LIMBS) whose own joints go missing. A limb's own
# joints are those on the path from the root to its end that are on no other
# modelled limb's path (a clavicle is the arm's; the spine, which the arms
# and the head share, goes missing only with all three), never the root.
MISSING_PRESETS: Dict[str, Tuple[str, ...]] = {
    "right_leg": ("right_leg",),
    "left_leg": ("left_leg",),
    "legs": ("right_leg", "left_leg"),
    "right_arm": ("right_arm",),
    "left_arm": ("left_arm",),
    "arms": ("right_arm", "left_arm"),
    "head": ("head",),                             # the neck and the head
    "upper": ("head", "right_arm", "left_arm"),    # the torso above the hips, the head and both arms
}

def _preset_joints(skeleton: Skeleton, preset: str) -> List[int]:
    names, parents = skeleton.joint_names, skeleton.parents
    modelled = set(skeleton.rotated_joints)
    limbs = {limb: path for limb, path in rigs.limb_joints(names, parents).items()
             if all(j in modelled for j in path)}
    wanted = MISSING_PRESETS[preset]
    absent = [limb for limb in wanted if limb not in limbs]
    if absent:
        raise ValueError(f"missing={preset!r} needs the {', '.join(a.replace('_', ' ') for a in absent)}, which "
                         f"the model does not model (its limbs: {', '.join(limbs) or 'none found'}); train with "
                         "joints='full' or name the missing joints")
    kept = {j for limb, path in limbs.items() if limb not in wanted for j in path}
    root = int(np.flatnonzero(parents < 0)[0])
    return sorted({j for limb in wanted for j in limbs[limb]} - kept - {root})


@dataclass(frozen=True)
class MissingJoints:
    """A missing-marker task on a skeleton's modelled joints: ``missing``
    (joint names, pose order), ``observed`` (the other modelled joints, the
    root first) and ``label`` (the preset's name, or the joints joined by
    commas)."""
    missing: Tuple[str, ...]
    observed: Tuple[str, ...]
    label: str

    @classmethod
    def of(cls, skeleton: Skeleton, missing: Union[str, Sequence[str]]) -> "MissingJoints":
        """The task of ``missing``: a preset of ``MISSING_PRESETS`` or joint
        names (a sequence, or one string of comma-separated names), each a
        modelled joint other than the root. ValueError (one line) for an
        unknown preset or joint, a joint the skeleton does not model, the
        root, or nothing left observed."""
        names = skeleton.joint_names
        rotated = list(skeleton.rotated_joints)
        root = int(np.flatnonzero(skeleton.parents < 0)[0])
        if isinstance(missing, str) and "," not in missing and missing.strip() in MISSING_PRESETS:
            label = missing.strip()
            idx = _preset_joints(skeleton, label)
        else:
            given = [n.strip() for n in (missing.split(",") if isinstance(missing, str) else missing)]
            if not given or any(not n for n in given):
                raise ValueError(f"missing must be a preset ({', '.join(MISSING_PRESETS)}) or joint names; got "
                                 f"{missing!r}")
            label = ",".join(given)
            idx = []
            for n in given:
                if n not in names:
                    what = "presets and modelled joints"
                    choices = list(MISSING_PRESETS) + [names[j] for j in rotated]
                    raise ValueError(f"unknown missing joint or preset '{n}': {did_you_mean(n, choices, what)}")
                j = names.index(n)
                if j == root:
                    raise ValueError(f"the root '{n}' cannot be missing: its height and rotation are observed")
                if j not in rotated:
                    raise ValueError(f"joint '{n}' is not modelled, so it cannot be missing; the modelled joints: "
                                     + ", ".join(names[k] for k in rotated))
                if j in idx:
                    raise ValueError(f"joint '{n}' is named twice in missing")
                idx.append(j)
        if not idx:
            raise ValueError(f"missing={label!r} leaves no modelled joint missing")
        gone = set(idx)
        observed = [root] + [j for j in rotated if j not in gone and j != root]
        return cls(tuple(names[j] for j in rotated if j in gone), tuple(names[j] for j in observed), label)

    @property
    def effectors(self) -> Tuple[str, ...]:
        """The goals' effectors, one at each observed joint and named as
        the joint (the root's carries its height too)."""
        return self.observed

    @property
    def goals(self) -> Goals:
        """Every effector's position and orientation (what the lookup and the
        goal checks compare; IK takes only the root's position, see ``targets``)."""
        return Goals(self.effectors, self.effectors)

    def skeleton(self, skeleton: Skeleton) -> Skeleton:
        """``skeleton`` with the task's effectors, each at its joint's origin."""
        return skeleton.with_effectors({name: name for name in self.effectors})

    def targets(self, data: PoseData) -> np.ndarray:
        """The position goals along ``data`` (its skeleton carrying the
        effectors) [T, E, 3]: the root's, NaN for the others (their positions
        follow from the observed rotations and the root)."""
        t = np.full((len(data.Y), len(self.effectors), 3), np.nan)
        t[:, 0] = data.skeleton.effector_positions(data.Y, self.effectors[0])
        return t

    def errors_deg(self, skeleton: Skeleton, Y, Y_true) -> np.ndarray:
        """Per frame [T], the mean geodesic angle (degrees) over the missing
        joints between the solved and the true local rotations."""
        return joint_errors_deg(skeleton, Y, Y_true, [skeleton.joint_index(n) for n in self.missing])


@dataclass
class MissingResult:
    """A method's answer to a missing-marker task along a test path:
    ``result`` (its poses; ``Y`` [T, D]), ``errors_deg`` [T] (the missing
    joints' mean geodesic error per frame), ``task``, the test data with
    the task's effectors (``test``) and every effector's true position
    ``positions`` [T, E, 3] (what a goal check compares against)."""
    result: TrajectoryResult
    errors_deg: np.ndarray
    task: MissingJoints
    test: PoseData
    positions: np.ndarray

    @property
    def mean_deg(self) -> float:
        """The missing joints' mean geodesic error over the path (degrees)."""
        return float(np.mean(self.errors_deg))


def with_task_effectors(data: PoseData, task: MissingJoints) -> PoseData:
    """``data`` with its skeleton carrying the task's effectors."""
    return replace(data, skeleton=task.skeleton(data.skeleton))


def solve_missing(method: str, model, train: PoseData, test: PoseData, missing: Union[str, Sequence[str],
                  MissingJoints], *, restarts: Optional[int] = None, progress: bool = False) -> MissingResult:
    """Solves the missing-marker task ``missing`` (a preset, joint names or
    a MissingJoints) along ``test`` with the registered ``method`` (see
    ``gplvm_ik.methods``): the observed joints' rotations and the root's
    height from ``test`` are the goals, the missing joints are the method's.
    ``model`` the fitted model for a learned method (None for nn, dls,
    mean), ``train`` its training poses; ``restarts`` the IK's (None: the
    method's default). The lookup (nn) finds the training pose whose
    observed joints lie nearest the capture's."""
    m = lookup(method)
    if m.needs_model and model is None:
        raise ValueError(f"method {method} needs a fitted model")
    task = missing if isinstance(missing, MissingJoints) else MissingJoints.of(test.skeleton, missing)
    test_e, train_e = with_task_effectors(test, task), with_task_effectors(train, task)
    goals = task.goals
    positions = goals.targets(test_e)
    problem = Problem(model, train_e, test_e, goals.effectors, task.targets(test_e), goals.orientations(test_e),
                      restarts, False, progress, lookup_targets=positions)
    result = m.solve(problem)
    return MissingResult(result, task.errors_deg(test_e.skeleton, result.Y, test_e.Y), task, test_e, positions)


__all__ = ["MISSING_PRESETS", "MissingJoints", "MissingResult", "solve_missing", "with_task_effectors"]
