"""Benchmark: what a bounded or fixed root costs on unseen trials.

On every unseen path we have: each of the six Character Creator rig trials
left out in turn, a model (q = 2, both arms modelled, ``joints="arms"``) of
500 frames of the other five; solving the unseen trial with the right hand
and with both hands + head, by the learned IK (default), the lookup + DLS
and DLS from home, each with the root free, bounded (its training range
widened by 10% and 2 cm, the defaults) and fixed, and with the joint limits
off and from the data (each joint's range widened by 10%). For each: the mean pose
error (degrees) and its change against free, the frames whose goals the
solver meets, and the frames free meets that the mode misses (a goal the
body can reach made unreachable by the bound), on the trial's own targets
and with its middle third raised 25 cm (a jump above every training frame,
as an unseen jump shot is).

A default other than free / off would have to raise no mean pose error by
more than 1% and miss no goal free / off meets; the last lines say whether
each does.

Without ../shared/data/cmu it says so and stops (the synthetic catches'
root stays within its training range: there is nothing to bound).

Usage: python bench/bench_root.py [--held 006_14 ...] [--json bench/results/root.json]
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import sys

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

import gplvm_ik  # noqa: E402
from gplvm_ik.baselines import DLSSolver, NearestPoseSolver  # noqa: E402
from gplvm_ik.evaluation import pose_errors_deg  # noqa: E402
from gplvm_ik.mocap import home_pose, subsample  # noqa: E402

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from bench_ik import SHARED  # noqa: E402

EFFECTORS = ["right_hand", "left_hand", "head"]
GOALS = {"right hand": EFFECTORS[:1], "both hands + head": EFFECTORS}
# (root, limits): free and off first, the baseline of every other.
MODES = (("free", "off"), ("bounded", "off"), ("fixed", "off"), ("free", "data"), ("bounded", "data"))
LIFT = 25.0  # cm


def solvers(model, train, test, effectors, root, limits):
    sk = test.skeleton
    return {"learned": gplvm_ik.IKSolver(model, sk, effectors, root=root, limits=limits),
            "nn": NearestPoseSolver(train, sk, effectors, root=root, limits=limits),
            "dls": DLSSolver(sk, home_pose(train), effectors, root=root, limits=limits, train_poses=train.Y)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--N", type=int, default=500)
    ap.add_argument("--held", nargs="+", metavar="TRIAL", default=None,
                    help="leave out only these trials, e.g. 006_14 (default: each in turn)")
    ap.add_argument("--json", default=str(pathlib.Path(__file__).parent / "results" / "root.json"))
    args = ap.parse_args()
    files = sorted(SHARED.glob("0*.bvh")) if SHARED.is_dir() else []
    if len(files) < 2:
        print("bench_root: ../shared/data/cmu is not present; nothing to measure (the synthetic catches' root stays "
              "within its training range)")
        return 0
    trials = {f.stem: gplvm_ik.load_bvh(f).to_features(25.0, joints="arms", effectors=EFFECTORS)
              for f in files}  # 25 Hz, as the published numbers were made
    rows = []
    print(f"{'unseen':6} {'goals':18} {'method':8} {'root':8} {'limits':6} {'pose err (deg)':>14} {'vs free':>8} "
          f"{'met (own)':>9} {'lost (own)':>10} {'met (+25 cm)':>12} {'lost (+25 cm)':>13}")
    unknown = sorted(set(args.held or []) - set(trials))
    if unknown:
        ap.error(f"no trial {', '.join(unknown)}; the trials: {', '.join(trials)}")
    for held in args.held or list(trials):
        test = trials[held]
        train = subsample(gplvm_ik.PoseData.concatenate([t for k, t in trials.items() if k != held]), args.N)
        model = gplvm_ik.ScaledGPLVM(latent_dim=2).fit(train, max_iters=300, seed=0, progress=False)
        for label, effectors in GOALS.items():
            own = np.stack([test.skeleton.effector_positions(test.Y, e) for e in effectors], axis=1)
            raised = own.copy()
            third = len(own) // 3
            raised[third:2 * third, :, 1] += LIFT
            free_met: dict = {}
            free_err: dict = {}
            for root, limits in MODES:
                base = (root, limits) == MODES[0]
                for method, solver in solvers(model, train, test, effectors, root, limits).items():
                    row = {"unseen": held, "goals": label, "method": method, "root": root, "limits": limits,
                           "frames": len(own)}
                    for kind, targets in (("own", own), ("raised", raised)):
                        r = solver.solve_trajectory(targets)
                        met = np.asarray(r.statuses) != "infeasible"
                        if base:
                            free_met[method, kind] = met
                        row[f"met_{kind}"] = int(met.sum())
                        row[f"lost_{kind}"] = int((free_met[method, kind] & ~met).sum())
                        if kind == "own":
                            row["pose_error_deg"] = float(pose_errors_deg(test.skeleton, r.Y, test.Y).mean())
                    if base:
                        free_err[method] = row["pose_error_deg"]
                    row["vs_free_percent"] = 100.0 * (row["pose_error_deg"] / free_err[method] - 1.0)
                    rows.append(row)
                    print(f"{held:6} {label:18} {method:8} {root:8} {limits:6} {row['pose_error_deg']:14.2f} "
                          f"{row['vs_free_percent']:+7.1f}% {row['met_own']:9d} {row['lost_own']:10d} "
                          f"{row['met_raised']:12d} {row['lost_raised']:13d}", flush=True)
    for root, limits in MODES[1:]:
        mine = [r for r in rows if (r["root"], r["limits"]) == (root, limits)]
        worst = max(mine, key=lambda r: r["vs_free_percent"])
        lost = sum(r["lost_own"] + r["lost_raised"] for r in mine)
        learned = [r["vs_free_percent"] for r in mine if r["method"] == "learned"]
        print(f"root {root}, limits {limits}: the learned IK's mean pose error {np.mean(learned):+.1f}% against free "
              f"/ off on average, worst {worst['vs_free_percent']:+.1f}% ({worst['method']}, {worst['unseen']}, "
              f"{worst['goals']}); frames free / off meets that these miss: {lost} (own and raised targets, every "
              f"method); a default needs <= +1% and 0: "
              f"{'yes' if worst['vs_free_percent'] <= 1.0 and lost == 0 else 'no'}")
    pathlib.Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    with open(args.json, "w") as f:
        json.dump({"data": "CMU trials on the Character Creator rig, both arms modelled, each left out of a model "
                           "of the other five", "held_out": args.held or list(trials), "lift_cm": LIFT,
                   "paths": rows}, f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
