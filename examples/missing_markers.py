"""Missing markers on unseen trials, split by trial: the whole body of the
shared rig trials (``joints="full"``), one trial left out at a time and the
model trained on the other five (at most 400 frames, q = 2, 300 SCG
iterations, seed 0); on the left-out trial every modelled joint but the
missing ones is observed (its rotation, and the root height) and each
method fills in the rest (``gplvm_ik.missing``). Printed: the missing
joints' mean geodesic error (degrees) per method, and the best learned
method against the lookup, DLS and the mean training pose.

  sgplvm, bc  IK under the learned prior (plain; RBF back constraints)
  nn          the training pose whose observed joints lie nearest, then DLS
  dls         DLS from home: the missing joints stay at home
  mean        DLS from the mean training pose
  oracle      the plain model's best latent point knowing the truth (a diagnostic)

Usage: python examples/missing_markers.py [--missing right_leg,upper] [--test 006_14,002_05,002_06]
[--max-test-frames M] (needs ../shared/data/cmu). The frames of a left-out trial are never trained on.
"""

from __future__ import annotations

import argparse
import pathlib
import sys
from dataclasses import replace
from typing import Any, Dict

import gplvm_ik
from gplvm_ik.mocap import PoseData, subsample
from gplvm_ik.missing import MissingJoints, solve_missing

CMU = pathlib.Path(__file__).resolve().parents[1].parent / "shared" / "data" / "cmu"
TRIALS = ["006_02", "006_10", "006_12", "006_14", "002_05", "002_06"]
KIND = {"006_14": "shot", "002_05": "punch", "002_06": "reach", "006_02": "dribble", "006_10": "dribble",
        "006_12": "dribble"}
LEARNED: Dict[str, Dict[str, Any]] = {"sgplvm": {}, "bc": {"back_constraints": "rbf"}}
BASELINES = ["nn", "dls", "mean"]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--missing", default="right_leg,upper", help="presets, comma-separated (default %(default)s)")
    p.add_argument("--test", default="006_14,002_05,002_06", help="left-out trials (default %(default)s)")
    p.add_argument("--max-train-frames", type=int, default=400)
    p.add_argument("--max-iters", type=int, default=300)
    p.add_argument("--max-test-frames", type=int, default=None,
                   help="solve the first M frames (25 Hz) of each left-out trial (default: all of it)")
    args = p.parse_args(argv)
    if not (CMU / "006_02.bvh").is_file():
        print(f"needs {CMU}", file=sys.stderr)
        return 2
    # 25 Hz, as the published numbers were made.
    data = {t: gplvm_ik.load_bvh(CMU / f"{t}.bvh").to_features(25.0, joints="full") for t in TRIALS}
    presets = args.missing.split(",")
    print("| left out | missing | " + " | ".join(list(LEARNED) + BASELINES + ["oracle"]) +
          " | best learned vs nn / dls / mean |")
    print("|---|---|" + "---|" * (len(LEARNED) + len(BASELINES) + 2))
    for held in args.test.split(","):
        train = subsample(PoseData.concatenate([data[t] for t in TRIALS if t != held]), args.max_train_frames)
        test = data[held]
        if args.max_test_frames:
            test = replace(test, Y=test.Y[:args.max_test_frames], trials=[(0, min(len(test.Y), args.max_test_frames))])
        models = {m: gplvm_ik.ScaledGPLVM(2, **kind).fit(train, max_iters=args.max_iters, seed=0)
                  for m, kind in LEARNED.items()}
        for preset in presets:
            task = MissingJoints.of(train.skeleton, preset)
            err = {m: solve_missing(m, models[m], train, test, task).mean_deg for m in LEARNED}
            err.update({m: solve_missing(m, None, train, test, task).mean_deg for m in BASELINES})
            err["oracle"] = solve_missing("oracle", models["sgplvm"], train, test, task).mean_deg
            best = min(LEARNED, key=lambda m: err[m])
            vs = " / ".join(f"{100 * (1 - err[best] / err[b]):+.0f}%" for b in BASELINES)
            print(f"| {held} ({KIND[held]}, {len(test.Y)} frames) | {preset} ({len(task.missing)} joints) | "
                  + " | ".join(f"{err[m]:.2f}" for m in list(LEARNED) + BASELINES + ["oracle"])
                  + f" | {best}: {vs} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
