"""Missing-data reconstruction with observed joints: the right leg, or the
upper body, filled in from the rest of the pose, as in the GPLVM
literature's CMU experiments (GPmat's subject 35 demo), in one IK call.

The model is of the whole body (``joints="full"``) of the CMU catch
143_20, trained on its first 180 frames (25 Hz); the test is frames
180-270, which it never saw. Every observed joint is an effector at that
joint with an orientation goal (its world rotation in the capture) and no
position goal (a target of NaN); the pelvis keeps its position goal (the
root height). The observed rotations fix the observed joints exactly, so
what each method adds is the missing joints. Compared on the missing
joints' mean geodesic error (degrees):

  ik       IKSolver: the most likely pose under the learned prior that meets every goal
  bc       the same with back constraints
  nn       the lookup: the training pose whose observed joints' positions lie nearest the
           capture's (the same information as their rotations and the pelvis), then
           DLS meets the goals from it
  dls      classical IK from the home pose: the missing joints stay near home
  oracle   the model's best latent point knowing the truth (a diagnostic)

A poor test, kept as the first look it was: training and test frames come
from one trial, frames 179 and 180 are neighbours, and the catch-and-throw
repeats, so the test poses have near-copies among the training ones (on the
long rig trials the nearest stored missing joints are half as far from the
truth with the first two thirds of the same trial as with five other trials:
docs/benchmarks.md). examples/missing_markers.py splits by trial, through
gplvm_ik.missing (gplvm-ik evaluate --missing).

Usage: python examples/missing_joints.py   (needs ../shared/data/cmu)
"""

from __future__ import annotations

import pathlib
import sys

import numpy as np

import gplvm_ik
from gplvm_ik.baselines import DLSSolver, NearestPoseSolver, OracleSolver
from gplvm_ik.mocap import home_pose

CATCH = pathlib.Path(__file__).resolve().parents[1].parent / "shared" / "data" / "cmu" / "143_20_30fps.bvh"
MISSING = {
    "right leg": ["RightUpLeg", "RightLeg", "RightFoot"],
    "upper body": ["Spine", "Spine1", "Neck", "Neck1", "Head", "LeftShoulder", "LeftArm", "LeftForeArm", "LeftHand",
                   "RightShoulder", "RightArm", "RightForeArm", "RightHand"],
}


def joint_errors_deg(skeleton, Y, Y_true, joints) -> float:
    """The mean over frames and ``joints`` of the geodesic angle between solved and true local rotations."""
    angles = []
    for name in joints:
        s = skeleton.core.rotation_slot(skeleton.joint_index(name))
        a, b = Y[:, s:s + 4], Y_true[:, s:s + 4]
        cos = np.abs(np.sum(a * b, axis=1)) / (np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1))
        angles.append(2 * np.degrees(np.arccos(np.clip(cos, -1, 1))))
    return float(np.mean(angles))


def main() -> int:
    if not CATCH.is_file():
        print(f"needs {CATCH}", file=sys.stderr)
        return 2
    data = gplvm_ik.load_bvh(CATCH).to_features(joints="full")
    train = gplvm_ik.PoseData(Y=data.Y[:180], skeleton=data.skeleton, fps=data.fps, trials=[(0, 180)])
    truth = data.Y[180:270]
    models = {"ik": gplvm_ik.ScaledGPLVM(2).fit(train, max_iters=300, seed=0),
              "bc": gplvm_ik.ScaledGPLVM(2, back_constraints="rbf").fit(train, max_iters=300, seed=0)}
    print(f"CMU catch 143_20, whole body: D = {data.Y.shape[1]}, {len(data.modelled_joints)} modelled joints, "
          f"trained on 180 frames, reconstructing {len(truth)} unseen frames")
    print("Mean error of the missing joints (degrees), and each method's largest goal errors (mm; degrees):")
    print("| missing | ik | bc | nn | dls | oracle | ms per frame (ik, median) |")
    print("|---|---|---|---|---|---|---|")
    mm = 1000 * 2.54 / 45.0  # CMU ASF units
    for label, missing in MISSING.items():
        observed = [j for j in data.modelled_joints if j not in missing]
        effectors = observed + ["pelvis"]
        skeleton = data.skeleton.with_effectors(effectors)
        targets = np.full((len(truth), len(effectors), 3), np.nan)
        targets[:, -1] = skeleton.effector_positions(truth, "pelvis")
        rotations = {j: skeleton.effector_orientations(truth, j) for j in observed}
        positions = np.stack([skeleton.effector_positions(truth, e) for e in effectors], axis=1)
        results = {name: gplvm_ik.IKSolver(m, skeleton, effectors).solve_trajectory(targets, orientations=rotations)
                   for name, m in models.items()}
        results["nn"] = NearestPoseSolver(train, skeleton, effectors).solve_trajectory(positions,
                                                                                    orientations=rotations)
        results["dls"] = DLSSolver(skeleton, home_pose(train), effectors).solve_trajectory(targets,
                                                                                         orientations=rotations)
        results["oracle"] = OracleSolver(models["ik"], skeleton, effectors).solve_trajectory(
            targets, truth, orientations=rotations)
        cells = []
        for r in results.values():
            goal_mm = float(np.max(r.errors)) * mm
            goal_deg = float(np.max(np.asarray(r.orientation_errors))) * 180 / np.pi
            cells.append(f"{joint_errors_deg(skeleton, r.Y, truth, missing):.2f} ({goal_mm:.1g}; {goal_deg:.1g})")
        print(f"| {label} ({len(missing)} joints) | " + " | ".join(cells) +
              f" | {np.median(results['ik'].ms_per_frame):.0f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
