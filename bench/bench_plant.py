"""Benchmark: planted feet on unseen rig trials.

Both hands and the head as goals on the Character Creator rig with the legs
modelled (``joints="full"``), solved on a trial left out of training (no
frame of it on both sides), by the learned IK (sgplvm), the lookup + DLS
(nn) and DLS, with the feet
  free     no goal on the feet (what the solvers did before planting)
  first    both feet planted where the test's first frame has them
  source   both feet planted where the test trial has them, frame by frame
It prints per method and variant: the feet's sliding (mm per frame, the
mean and the max over both feet of the displacement between consecutive
frames), the mean pose error (degrees, against the true poses), the
frames that missed a hard goal, the largest goal error of the hands and
head and of the feet (against their plant), and ms per frame (median).

Without ../shared/data/cmu it says so and exits 0.

Usage: python bench/bench_plant.py [--json bench/results/plant.json] [--frames N]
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
from gplvm_ik.evaluation import effector_steps, test_metrics  # noqa: E402
from gplvm_ik.frame_status import FrameStatus  # noqa: E402
from gplvm_ik.goals import Goals  # noqa: E402
from gplvm_ik.methods import solve_test  # noqa: E402
from gplvm_ik.mocap import subsample  # noqa: E402

SHARED = pathlib.Path(__file__).resolve().parents[2] / "shared" / "data" / "cmu"
REACH = ("right_hand", "left_hand", "head")
FEET = ("left_foot", "right_foot")
MM = 10.0  # the rig is in centimetres
# (training trials, the unseen test trial): every frame of a test trial is unseen.
SPLITS = [(("002_05", "006_02", "006_10"), "002_06"),
          (("002_05", "002_06", "006_02"), "006_14")]
VARIANTS = {"free": Goals(REACH), "first": Goals(REACH, planted=FEET),
            "source": Goals(REACH, planted=FEET, plant_from="source")}
METHODS = ("sgplvm", "nn", "dls")


def load(name: str):
    # 25 Hz, as the published numbers were made.
    return gplvm_ik.load_bvh(SHARED / f"{name}.bvh").to_features(25.0, joints="full", effectors=list(REACH + FEET))


def row(method, variant, goals, result, test, label) -> dict:
    m = test_metrics(method, result, test, label, MM, goals=goals)
    status = FrameStatus.of(result, test.skeleton, goals.solved_effectors, goals.targets(test), MM)
    slides = np.concatenate([effector_steps(test.skeleton, result.Y, f) for f in FEET]) * MM
    return {"test": label, "method": method, "feet": variant, "frames": m["frames"],
            "sliding_mm_mean": float(np.mean(slides)), "sliding_mm_max": float(np.max(slides)),
            "pose_err_deg": m["pose_err_deg"]["mean"], "missed": len(status.missed_frames),
            "reach_err_mm_max": max(m["effectors"][e]["err_mm"]["max"] for e in REACH),
            "feet_err_mm_max": max((m["effectors"][f]["err_mm"]["max"] for f in goals.planted), default=None),
            "ms_median": m["ms_per_frame"]["median"]}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", default="bench/results/plant.json")
    ap.add_argument("--frames", type=int, default=400, help="training frames, evenly spaced (default 400)")
    ap.add_argument("--max-iters", type=int, default=300)
    args = ap.parse_args()
    if not (SHARED / "002_06.bvh").is_file():
        print(f"bench_plant: {SHARED} is not present; nothing measured")
        return 0
    rows = []
    for train_names, test_name in SPLITS:
        train = subsample(gplvm_ik.PoseData.concatenate([load(n) for n in train_names]), args.frames)
        test = load(test_name)
        true_slides = np.concatenate([effector_steps(test.skeleton, test.Y, f) for f in FEET]) * MM
        print(f"train {'+'.join(train_names)} ({len(train.Y)} frames), test {test_name} ({len(test.Y)} frames at "
              f"{test.fps:g} Hz; its own feet slide {np.mean(true_slides):.3g} mm/frame mean, "
              f"{np.max(true_slides):.3g} max)", flush=True)
        model = gplvm_ik.ScaledGPLVM(2).fit(train, max_iters=args.max_iters, seed=0, progress=False)
        for method in METHODS:
            for variant, goals in VARIANTS.items():
                result, _ = solve_test(method, model, train, test, goals=goals)
                rows.append(row(method, variant, goals, result, test, test_name))
                r = rows[-1]
                feet = "-" if r["feet_err_mm_max"] is None else f"{r['feet_err_mm_max']:.3g}"
                print(f"  {method:7s} feet {variant:6s}  sliding {r['sliding_mm_mean']:7.3g} mm/frame mean "
                      f"{r['sliding_mm_max']:7.3g} max  pose err {r['pose_err_deg']:6.3g} deg  missed "
                      f"{r['missed']:3d}/{r['frames']}  hands+head err max {r['reach_err_mm_max']:8.3g} mm  "
                      f"feet err max {feet:>8s} mm  {r['ms_median']:6.3g} ms/frame", flush=True)
    path = pathlib.Path(args.json)
    path.parent.mkdir(parents=True, exist_ok=True)
    splits = [{"train": list(t), "test": s} for t, s in SPLITS]
    path.write_text(json.dumps({"splits": splits, "train_frames": args.frames, "rows": rows}, indent=2) + "\n")
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
