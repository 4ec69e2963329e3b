"""Benchmark: does the learned IK meet every goal classical IK meets?

On every unseen path we have: each of the six Character Creator rig trials
left out in turn, a model (q = 2, both arms modelled, ``joints="arms"``) of
500 frames of the other five; and a model of the three dribbles alone (the
issue's case) on the other three; solving the unseen trial from home with one,
two and three goals (the right hand; and the head; and the left hand), on
the trial's own targets and with its middle third raised 25 cm (a jump
above every training frame). For each: the frames DLS from home meets, the
frames the default learned IK meets, how many of those needed the reach
stage (status "reached": the learned search ended unmet within its pose
bounds and damped least squares carried its answer to the goals; before
that stage these frames ended "infeasible"), the frames the learned IK
misses where DLS meets them (the goal: 0), and the mean pose error (degrees,
own targets only: the raised ones have no truth) with the reached frames and
without them (what the solver gave before the stage counted the same frames
as misses).

Without ../shared/data/cmu it says so and stops: the synthetic catches stay
within the training range.

Usage: python bench/bench_reach.py [--json bench/results/reach.json]
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import sys
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

import gplvm_ik  # noqa: E402
from gplvm_ik.baselines import DLSSolver  # noqa: E402
from gplvm_ik.evaluation import pose_errors_deg  # noqa: E402
from gplvm_ik.mocap import home_pose, subsample  # noqa: E402

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from bench_ik import SHARED  # noqa: E402

EFFECTORS = ["right_hand", "head", "left_hand"]
GOALS = {"right hand": EFFECTORS[:1], "right hand + head": EFFECTORS[:2], "both hands + head": EFFECTORS}
LIFT = 25.0  # cm


def count(statuses, *names) -> np.ndarray:
    return np.isin(np.asarray(statuses), names)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--N", type=int, default=500)
    ap.add_argument("--json", default=str(pathlib.Path(__file__).parent / "results" / "reach.json"))
    args = ap.parse_args()
    files = sorted(SHARED.glob("0*.bvh")) if SHARED.is_dir() else []
    if len(files) < 2:
        print("bench_reach: ../shared/data/cmu is not present; nothing to measure (the synthetic catches stay "
              "within the training range)")
        return 0
    trials = {f.stem: gplvm_ik.load_bvh(f).to_features(25.0, joints="arms", effectors=EFFECTORS) for f in files}
    # (the training trials, the unseen one): each left out of the other
    # five; and a model of the three dribbles alone (the issue's case: their
    # hips never rise as the shot's and the reach's do) on the other three.
    dribbles = [k for k in ("006_02", "006_10", "006_12") if k in trials]
    cases = [([k for k in trials if k != held], held) for held in trials]
    cases += [(dribbles, held) for held in trials if held not in dribbles and len(dribbles) == 3]
    rows = []
    print(f"{'model of':18} {'unseen':6} {'goals':18} {'targets':8} {'frames':>6} {'DLS met':>7} {'learned met':>11} "
          f"{'reached':>7} {'missed where DLS met':>20} {'pose err (deg)':>14} {'without reached':>15}")
    for trained, held in cases:
        test = trials[held]
        train = subsample(gplvm_ik.PoseData.concatenate([trials[k] for k in trained]), args.N)
        t0 = time.perf_counter()
        model = gplvm_ik.ScaledGPLVM(latent_dim=2).fit(train, max_iters=300, seed=0, progress=False)
        fit_s = time.perf_counter() - t0
        model_of = "the three dribbles" if trained == dribbles else "the other five"
        for label, effectors in GOALS.items():
            own = np.stack([test.skeleton.effector_positions(test.Y, e) for e in effectors], axis=1)
            raised = own.copy()
            third = len(own) // 3
            raised[third:2 * third, :, 1] += LIFT
            for kind, targets in (("own", own), (f"+{LIFT:.0f} cm", raised)):
                dls = DLSSolver(test.skeleton, home_pose(train), effectors).solve_trajectory(targets)
                r = gplvm_ik.IKSolver(model, test.skeleton, effectors).solve_trajectory(targets)
                dls_met = ~count(dls.statuses, "infeasible")
                met = ~count(r.statuses, "infeasible")
                reached = count(r.statuses, "reached")
                row = {"model_of": model_of, "unseen": held, "goals": label, "targets": kind, "frames": len(targets),
                       "dls_met": int(dls_met.sum()), "learned_met": int(met.sum()), "reached": int(reached.sum()),
                       "missed_where_dls_met": int((dls_met & ~met).sum()), "fit_seconds": round(fit_s, 1),
                       "ms_median": float(np.median(r.ms_per_frame))}
                err = ""
                if kind == "own":
                    per = pose_errors_deg(test.skeleton, r.Y, test.Y)
                    row["pose_error_deg"] = float(per.mean())
                    row["pose_error_deg_without_reached"] = float(per[~reached].mean()) if (~reached).any() else None
                    err = f"{row['pose_error_deg']:14.2f} {row['pose_error_deg_without_reached']:15.2f}"
                rows.append(row)
                print(f"{model_of:18} {held:6} {label:18} {kind:8} {row['frames']:6d} {row['dls_met']:7d} "
                      f"{row['learned_met']:11d} {row['reached']:7d} {row['missed_where_dls_met']:20d} {err}",
                      flush=True)
    total = sum(r["missed_where_dls_met"] for r in rows)
    print(f"frames the learned IK missed where DLS met them, over all {len(rows)} paths: {total}; frames carried by "
          f"the reach stage: {sum(r['reached'] for r in rows)} of {sum(r['frames'] for r in rows)}")
    pathlib.Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    with open(args.json, "w") as f:
        json.dump({"data": "CMU trials on the Character Creator rig, both arms modelled: each left out of a model of "
                           "the other five, and a model of the three dribbles on the other three",
                   "lift_cm": LIFT, "paths": rows}, f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
