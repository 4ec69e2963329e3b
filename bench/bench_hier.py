"""Benchmark: a frame of IK under the hierarchical GP-LVM against the flat
model's, the same goals, the same run.

Both models are fitted to the same frames (the whole body of the shared rig
trials but the shot 006_14, at most 400 frames at 25 Hz, q = 2; the
hierarchical model q_0 = 2 at the root and 2 per part, 300 SCG iterations,
seed 0) and solve the unseen shot 006_14 from home with both hands + head
and with the five goals (hands, head, feet); DLS from home, on the same
goals, is the baseline. Printed per goal set: ms per frame median / p99 /
max for each, hier / flat at the median and p99 (the issue's goal: within
2x), each over DLS, and the mean pose error (degrees). The frames are
solved twice, interleaved (flat, hier, flat, hier), and the faster of the
two kept per frame: the machine is shared.

Without ../shared/data/cmu it runs on the synthetic catches (the seated
catcher: torso and right arm) with the right hand and the head, and says so.

Usage: python bench/bench_hier.py [--json bench/results/hier.json]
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
from gplvm_ik import datasets  # noqa: E402
from gplvm_ik.baselines import DLSSolver  # noqa: E402
from gplvm_ik.evaluation import pose_errors_deg  # noqa: E402
from gplvm_ik.mocap import PoseData, home_pose, subsample  # noqa: E402

CMU = pathlib.Path(__file__).resolve().parents[1].parent / "shared" / "data" / "cmu"
TRAIN = ["006_02", "006_10", "006_12", "002_05", "002_06"]
GOALS = {"hands+head": ["right_hand", "left_hand", "head"],
         "five": ["right_hand", "left_hand", "head", "right_foot", "left_foot"]}


def _data():
    if all((CMU / f"{t}.bvh").exists() for t in TRAIN + ["006_14"]):
        eff = GOALS["five"]
        load = lambda t: gplvm_ik.load_bvh(CMU / f"{t}.bvh").to_features(25.0, joints="full", effectors=eff)  # noqa: E731
        return subsample(PoseData.concatenate([load(t) for t in TRAIN]), 400), load("006_14"), GOALS, "rig trials"
    print("../shared/data/cmu is absent: the synthetic catches, right hand and head", file=sys.stderr)
    data = datasets.synthetic_catches(n_trials=6, seed=1)
    sk = data.skeleton.with_effectors(["head"])
    train = PoseData(Y=data.poses.Y, skeleton=sk, fps=data.poses.fps, trials=data.trials)
    test = datasets.synthetic_catches(n_trials=2, seed=9).poses.trial(1)
    return train, PoseData(Y=test.Y, skeleton=sk, fps=test.fps), {"hand+head": ["right_hand", "head"]}, "synthetic"


def _stats(ms: np.ndarray) -> dict:
    return {"median": float(np.median(ms)), "p99": float(np.percentile(ms, 99)), "max": float(np.max(ms))}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--json", default=None, help="also write the numbers to this file")
    args = p.parse_args(argv)
    train, test, goal_sets, what = _data()
    flat = gplvm_ik.ScaledGPLVM(2).fit(train, max_iters=300, seed=0, progress=False)
    hier = gplvm_ik.HierarchicalGPLVM(2).fit(train, max_iters=300, seed=0, progress=False)
    print(f"{what}: {len(train.Y)} training frames, D = {train.Y.shape[1]}; {len(test.Y)} test frames; "
          f"hier parts {', '.join(n for n, _ in hier.parts)} (latent vector {hier.core.latent_dim} entries)")
    out: dict = {"data": what, "goal_sets": {}}
    print("| goals | flat ms median / p99 / max | hier ms median / p99 / max | DLS ms median / p99 / max | "
          "hier / flat median, p99 | flat / DLS, hier / DLS (median) | pose error deg flat / hier / DLS |")
    print("|---|---|---|---|---|---|---|")
    for name, effectors in goal_sets.items():
        targets = np.stack([test.skeleton.effector_positions(test.Y, e) for e in effectors], axis=1)
        dls = DLSSolver(test.skeleton, home_pose(train), effectors).solve_trajectory(targets)
        solvers = {"flat": gplvm_ik.IKSolver(flat, test.skeleton, effectors),
                   "hier": gplvm_ik.IKSolver(hier, test.skeleton, effectors)}
        runs: dict = {k: [] for k in solvers}
        for _ in range(2):  # interleaved, the faster per frame kept
            for k, s in solvers.items():
                runs[k].append(s.solve_trajectory(targets))
        ms = {k: np.minimum(r[0].ms_per_frame, r[1].ms_per_frame) for k, r in runs.items()}
        ms["dls"] = dls.ms_per_frame
        st = {k: _stats(v) for k, v in ms.items()}
        err = {k: float(np.mean(pose_errors_deg(test.skeleton, runs[k][0].Y, test.Y))) for k in solvers}
        err["dls"] = float(np.mean(pose_errors_deg(test.skeleton, dls.Y, test.Y)))
        missed = {k: int(np.sum(runs[k][0].missed)) for k in solvers}
        ratio = {"hier/flat median": st["hier"]["median"] / st["flat"]["median"],
                 "hier/flat p99": st["hier"]["p99"] / st["flat"]["p99"],
                 "flat/dls median": st["flat"]["median"] / st["dls"]["median"],
                 "hier/dls median": st["hier"]["median"] / st["dls"]["median"]}
        out["goal_sets"][name] = {"ms": st, "ratios": ratio, "pose_err_deg": err, "frames_missed": missed}
        cell = lambda s: f"{s['median']:.2f} / {s['p99']:.2f} / {s['max']:.2f}"  # noqa: E731
        print(f"| {name} | {cell(st['flat'])} | {cell(st['hier'])} | {cell(st['dls'])} | "
              f"{ratio['hier/flat median']:.2f}x, {ratio['hier/flat p99']:.2f}x | "
              f"{ratio['flat/dls median']:.0f}x, {ratio['hier/dls median']:.0f}x | "
              f"{err['flat']:.2f} / {err['hier']:.2f} / {err['dls']:.2f} |")
        if any(missed.values()):
            print(f"  frames missed: {missed}")
    for name, r in out["goal_sets"].items():
        within = r["ratios"]["hier/flat median"] <= 2 and r["ratios"]["hier/flat p99"] <= 2
        verdict = "within" if within else "NOT within"
        print(f"{name}: the hierarchical frame is {verdict} 2x the flat one's (median and p99)")
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps(out, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
