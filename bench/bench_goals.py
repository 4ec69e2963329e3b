"""Benchmark: per-frame latency of IK with several goals at N = 500.

Both hands and the head (three position goals; then with the head's
orientation too, as a VR headset and two controllers give them) on the
Character Creator rig with both arms modelled (``joints="arms"``, D = 63),
trained on 500 frames of five real trials, solving:
  a training path   50 frames of a training trial, warm-started from its first pose
  an unseen path    rig trial 006_14 (the basketball shot), left out of training, from home
by:
  default          IKSolver(effectors=both hands and head)
  paper            the same with restarts=0
  +head rotation   the default with the head's orientation as a fourth goal
  scipy            scipy.optimize.minimize(method="SLSQP") over a numpy L_IK with analytic
                   gradients (bench_ik.NumpyIK), the three position goals as equality
                   constraints: the joint problem, same variables, tolerances and warm starts
  scipy+restarts   scipy, also from the default's 2 seeds (nearest training effectors)
It prints the median, p95, p99 and max ms per frame, p99 and max over the
median, mean pose error and the largest goal error (mm), and the speed-ups
scipy/paper (one start each) and scipy+restarts/default (three starts each).

Without ../shared/data/cmu it runs on the synthetic catches with the right
hand and the head (two goals) and says so.

Usage: python bench/bench_goals.py [--json bench/results/goals.json]
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import sys

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # one core, as bench_ik.py (see its comment)
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

import gplvm_ik  # noqa: E402
from gplvm_ik import datasets  # noqa: E402
from gplvm_ik.evaluation import pose_errors_deg  # noqa: E402

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from bench_ik import SHARED, NumpyIK, tail  # noqa: E402

EFFECTORS = ["right_hand", "left_hand", "head"]


class NumpyMultiIK(NumpyIK):
    """NumpyIK with several position goals: the constraints stack each effector's [3] rows."""

    def __init__(self, model, skeleton, solver, effectors):
        super().__init__(model, skeleton, solver)
        self.effectors = list(effectors)
        self.train_hands = np.hstack([skeleton.effector_positions(model.Y, e) for e in self.effectors])

    def con(self, z, target):
        y = self.y_full(z)
        return np.concatenate([self.skel.effector_positions(y, e) for e in self.effectors]) - target

    def con_jac(self, z, target=None):
        y = self.y_full(z)
        J = np.vstack([self.skel.effector_jacobian(y, e) for e in self.effectors])
        return np.hstack([np.zeros((J.shape[0], self.q)), J[:, self.act] / self.w])


def data_and_paths(N: int):
    files = sorted(SHARED.glob("0*.bvh")) if SHARED.is_dir() else []
    if len(files) >= 2:
        held = SHARED / "006_14.bvh"
        load = [gplvm_ik.load_bvh(f).to_features(25.0, joints="arms", effectors=EFFECTORS) for f in files if f != held]
        train = gplvm_ik.PoseData.concatenate(load)
        test = gplvm_ik.load_bvh(held).to_features(25.0, joints="arms", effectors=EFFECTORS)
        what, effectors = "CMU trials on the Character Creator rig, both arms modelled", EFFECTORS
    else:
        d = datasets.synthetic_catches(n_trials=40, seed=0)
        sk = d.skeleton.with_effectors(["head"])
        train = gplvm_ik.PoseData(Y=d.poses.Y[:d.trials[-1][0]], skeleton=sk, fps=d.poses.fps, trials=d.trials[:-1])
        test = gplvm_ik.PoseData(Y=d.poses.trial(39).Y, skeleton=sk, fps=d.poses.fps, trials=[(0, len(d.trials))])
        what, effectors = "synthetic catches (no ../shared: two goals, the right hand and the head)", ["right_hand",
                                                                                                       "head"]
    idx = np.linspace(0, len(train.Y) - 1, min(N, len(train.Y))).round().astype(int)
    starts = sorted({int(np.searchsorted(idx, a)) for a, _ in train.trials})
    seqs = [(s, e) for s, e in zip(starts, starts[1:] + [len(idx)]) if e > s]
    train = gplvm_ik.PoseData(Y=train.Y[idx], skeleton=train.skeleton, fps=train.fps, trials=seqs)
    start = len(train.Y) // 3
    on_training = gplvm_ik.PoseData(Y=train.Y[start:start + 50], skeleton=train.skeleton, fps=train.fps,
                                    trials=[(0, 50)])
    return what, effectors, train, [("a training path (50 frames)", on_training, start),
                                    ("unseen: rig trial 006_14 left out" if len(files) >= 2 else "unseen: a held-out "
                                     "catch", test, None)]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--N", type=int, default=500)
    ap.add_argument("--json", default=str(pathlib.Path(__file__).parent / "results" / "goals.json"))
    args = ap.parse_args()
    what, effectors, train, paths = data_and_paths(args.N)
    model = gplvm_ik.ScaledGPLVM(2).fit(train, max_iters=300, progress=False, seed=0)
    print(f"IK with {len(effectors)} goals ({', '.join(effectors)}) on {what}: N = {len(train.Y)}, "
          f"D = {train.Y.shape[1]}; ms per frame")
    rows = []
    for label, path, start in paths:
        sk = path.skeleton
        targets = np.stack([sk.effector_positions(path.Y, e) for e in effectors], axis=1)
        head_q = {"head": sk.effector_orientations(path.Y, "head")}
        default = gplvm_ik.IKSolver(model, sk, effectors)
        x0, y0 = (model.X[start], train.Y[start]) if start is not None else default.start()
        default.solve_trajectory(targets[:5], x0=x0, y0=y0)  # warm caches
        results = {
            "default": default.solve_trajectory(targets, x0=x0, y0=y0),
            "paper (restarts=0)": gplvm_ik.IKSolver(model, sk, effectors, restarts=0).solve_trajectory(
                targets, x0=x0, y0=y0),
            "default + head rotation": default.solve_trajectory(targets, x0=x0, y0=y0, orientations=head_q),
        }
        ref = NumpyMultiIK(model, sk, default, effectors)
        flat = targets.reshape(len(targets), -1)
        lines = [(name, r.ms_per_frame, r.Y, r.errors) for name, r in results.items()]
        for name, restarts in (("scipy SLSQP, one start", 0), ("scipy SLSQP + the default's restarts", 2)):
            ms, _, errs, _, _ = ref.solve_trajectory(flat, x0, y0, restarts=restarts)
            lines.append((name, ms, None, errs))
        print(f"  {label}: {len(targets)} frames")
        row = {"path": label, "N": len(train.Y), "frames": len(targets), "effectors": effectors, "solvers": {}}
        mm = 10.0 if "Character Creator" in what else 1000.0
        for name, ms, Y, errs in lines:
            s = tail(ms)
            pose = float(np.mean(pose_errors_deg(sk, Y, path.Y))) if Y is not None else float("nan")
            row["solvers"][name] = {**s, "pose_err_deg": pose, "max_goal_err_mm": float(np.max(errs)) * mm}
            shown = f"{pose:6.2f} deg" if Y is not None else "     - (poses not kept)"
            print(f"    {name:38s} {s['median']:7.3f} {s['p95']:7.3f} {s['p99']:7.3f} {s['max']:7.3f}  "
                  f"(p99 {s['p99'] / s['median']:.1f}x, max {s['max'] / s['median']:.1f}x)  pose {shown}  "
                  f"goals {np.max(errs) * mm:.1g} mm")
        d, p = row["solvers"]["default"], row["solvers"]["paper (restarts=0)"]
        s1, sx = row["solvers"]["scipy SLSQP, one start"], row["solvers"]["scipy SLSQP + the default's restarts"]
        print(f"    like for like: scipy/paper (one start each) {s1['median'] / p['median']:.1f}x median, "
              f"{s1['p99'] / p['p99']:.1f}x p99; scipy+restarts/default (three starts each) "
              f"{sx['median'] / d['median']:.1f}x median, {sx['p99'] / d['p99']:.1f}x p99")
        rows.append(row)
    pathlib.Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    with open(args.json, "w") as f:
        json.dump({"data": what, "paths": rows}, f, indent=2)


if __name__ == "__main__":
    sys.exit(main())
