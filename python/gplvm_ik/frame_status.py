"""Which frames of a solved path missed a hard goal, by how much and on
which effector: the per-frame status ``gplvm-ik`` writes beside what it
solves (docs/guides/formats.md).

A frame *missed* when the solver could not meet one of its hard goals: its
status is ``"infeasible"`` (``TrajectoryResult.missed``). Every solver sets
that status from the same test (C++ ``IkOptions::feasible_tol``): a hard
position goal farther from its target than 1e-5 of the effector chain's
length, or a hard orientation goal more than 1e-5 rad off. The other
statuses (``converged``, ``roundoff``, ``max_iterations``, ``deadline``)
all meet the hard goals. Planted effectors (``Goals.planted``, feet held
where they stand) are hard position goals like the others: pass
``Goals.solved_effectors`` and ``Goals.targets`` and a foot off its plant is
a goal error, named as its effector. Soft goals (``IKSolver(weights=...)`` > 0) are
traded off against the prior, never missed, and not measured here.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, List, Optional, Sequence, Tuple

import numpy as np

from gplvm_ik._goal_arrays import as_orientations, as_targets
from gplvm_ik.evaluation import hand_errors, orientation_errors_deg
from gplvm_ik.skeleton import Skeleton

if TYPE_CHECKING:
    from gplvm_ik.ik import TrajectoryResult


def frame_ranges(frames: Sequence[int], most: int = 6) -> str:
    """Frame numbers as ranges, ``"3-7, 12, 40-41"`` (at most ``most``
    ranges, then how many more)."""
    runs: List[Tuple[int, int]] = []
    for f in sorted(int(f) for f in frames):
        if runs and f == runs[-1][1] + 1:
            runs[-1] = (runs[-1][0], f)
        else:
            runs.append((f, f))
    text = ", ".join(str(a) if a == b else f"{a}-{b}" for a, b in runs[:most])
    return text + (f" and {len(runs) - most} more ranges" if len(runs) > most else "")


@dataclass
class FrameStatus:
    """Per frame of a solved path [T]: ``missed`` (a hard goal not met),
    ``solver_status`` (the solver's own), ``goal_err_mm`` (the largest
    distance of an effector with a hard position goal to its target, mm)
    and ``goal_effector`` (that effector); with hard orientation goals also
    ``orientation_err_deg`` (the largest angle to one, degrees) and
    ``orientation_effector`` (None without)."""
    missed: np.ndarray
    solver_status: List[str]
    goal_err_mm: np.ndarray
    goal_effector: List[str]
    orientation_err_deg: Optional[np.ndarray] = None
    orientation_effector: Optional[List[str]] = None

    @classmethod
    def of(cls, result: TrajectoryResult, skeleton: Skeleton, effectors: Sequence[str], targets, mm_per_unit: float,
           orientations=None, weights=None, orientation_weights=None) -> "FrameStatus":
        """The status of ``result``, solved with ``skeleton`` for
        ``effectors`` on ``targets`` ([T, 3] or [T, E, 3], file units) and
        ``orientations`` (as ``IKSolver.solve_trajectory`` takes them);
        ``weights`` and ``orientation_weights`` [E] as the solver's (> 0: a
        soft goal, left out of the errors; default: every goal hard)."""
        effectors = [str(e) for e in effectors]
        E, T = len(effectors), len(result.statuses)
        t = as_targets(targets, E).reshape(-1, E, 3)
        q = None if orientations is None else as_orientations(orientations, len(t), effectors).reshape(len(t), E, 4)
        if len(t) != T:
            raise ValueError(f"targets have {len(t)} frames; the result has {T}")
        hard = np.ones(E, bool) if weights is None else np.asarray(weights, float) <= 0
        hard_q = np.ones(E, bool) if orientation_weights is None else np.asarray(orientation_weights, float) <= 0
        Y = np.atleast_2d(result.Y)
        dist = np.zeros((T, E))
        for k, e in enumerate(effectors):
            if hard[k]:
                dist[:, k] = hand_errors(skeleton, Y, t[:, k], e) * mm_per_unit
        worst = np.argmax(dist, axis=1)
        out = cls(missed=np.asarray(result.missed, bool), solver_status=list(result.statuses),
                  goal_err_mm=dist[np.arange(T), worst], goal_effector=[effectors[k] for k in worst])
        oriented = [] if q is None else [k for k in range(E) if hard_q[k] and not np.any(np.isnan(q[:, k]))]
        if q is not None and oriented:
            angle = np.zeros((T, E))
            for k in oriented:
                angle[:, k] = orientation_errors_deg(skeleton, Y, q[:, k], effectors[k])
            worst_q = np.argmax(angle, axis=1)
            out.orientation_err_deg = angle[np.arange(T), worst_q]
            out.orientation_effector = [effectors[k] for k in worst_q]
        return out

    @property
    def frames(self) -> int:
        """The number of frames T."""
        return len(self.missed)

    @property
    def missed_frames(self) -> List[int]:
        """The frames (0-based) that missed a hard goal."""
        return [int(i) for i in np.flatnonzero(self.missed)]

    @property
    def labels(self) -> List[str]:
        """Per frame ``"missed"`` or ``"ok"``."""
        return ["missed" if m else "ok" for m in self.missed]

    def worst_miss(self) -> Optional[dict]:
        """Among the frames that missed: the one with the largest position
        goal error, ``{"frame", "effector", "err_mm"}`` (with orientation
        goals also the largest angle there, ``"orientation_frame",
        "orientation_effector", "orientation_err_deg"``); None when none missed."""
        frames = self.missed_frames
        if not frames:
            return None
        i = max(frames, key=lambda f: self.goal_err_mm[f])
        out = {"frame": i, "effector": self.goal_effector[i], "err_mm": float(self.goal_err_mm[i])}
        angle, on = self.orientation_err_deg, self.orientation_effector
        if angle is not None and on is not None:
            j = max(frames, key=lambda f: angle[f])
            out.update(orientation_frame=j, orientation_effector=on[j], orientation_err_deg=float(angle[j]))
        return out

    def summary(self) -> str:
        """One line: how many frames missed a hard goal, which, and the worst miss."""
        worst = self.worst_miss()
        if worst is None:
            return f"all {self.frames} frames met their hard goals"
        frames = self.missed_frames
        which = f"frame {frames[0]}" if len(frames) == 1 else f"frames {frame_ranges(frames)}"
        text = (f"{len(frames)} of {self.frames} frames missed a hard goal ({which}); the "
                f"worst by {worst['err_mm']:.4g} mm ({worst['effector']}, frame {worst['frame']})")
        if "orientation_err_deg" in worst:
            text += (f", the largest orientation error there {worst['orientation_err_deg']:.3g} deg "
                     f"({worst['orientation_effector']}, frame {worst['orientation_frame']})")
        return text

    @property
    def columns(self) -> List[str]:
        """The names of ``rows``' columns."""
        names = ["status", "solver_status", "goal_err_mm", "goal_effector"]
        return names + (["orientation_err_deg", "orientation_effector"] if self.orientation_err_deg is not None
                        else [])

    def rows(self) -> List[list]:
        """Per frame, the values of ``columns``."""
        out = []
        for i in range(self.frames):
            row = [self.labels[i], self.solver_status[i], float(self.goal_err_mm[i]), self.goal_effector[i]]
            if self.orientation_err_deg is not None and self.orientation_effector is not None:
                row += [float(self.orientation_err_deg[i]), self.orientation_effector[i]]
            out.append(row)
        return out

    def to_dict(self) -> dict:
        """The frames, how many missed and which (0-based), and the worst miss (None when none did)."""
        frames = self.missed_frames
        return {"frames": self.frames, "missed": len(frames), "missed_frames": frames, "worst_miss": self.worst_miss()}


__all__ = ["FrameStatus", "frame_ranges"]
