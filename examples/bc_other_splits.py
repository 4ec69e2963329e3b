"""Back constraints on two more unseen paths than examples/paper_results.sh:
the second half of the CMU catch when training on its first half, and rig
trial 006_14 left out of a five-trial training set (N = 500), the paths of
bench/bench_ik.py's tail benchmark; plus a held-out synthetic catch. Prints
the mean pose error of the plain model and of bc.

Usage: python examples/bc_other_splits.py   (needs ../shared/data/cmu for the CMU rows)
"""

import pathlib
import sys

import gplvm_ik
from gplvm_ik import datasets, evaluation

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "bench"))
import bench_ik  # noqa: E402


def main():
    paths = bench_ik.unseen_paths()
    d = datasets.synthetic_catches(n_trials=12, seed=0)
    a = d.trials[-1][0]
    paths.append(("synthetic catch 11, held out", gplvm_ik.PoseData(Y=d.poses.Y[:a], skeleton=d.skeleton,
                                                                   fps=d.poses.fps, trials=d.trials[:-1]),
                  d.poses.trial(11)))
    for label, train, test in paths:
        row = []
        for name, kind in (("plain", {}), ("bc", {"back_constraints": "rbf"})):
            model = gplvm_ik.ScaledGPLVM(2, **kind).fit(train, max_iters=300, progress=False, seed=0)
            targets = test.skeleton.effector_positions(test.Y)
            r = gplvm_ik.IKSolver(model, test.skeleton).solve_trajectory(targets)
            row.append(f"{name} {evaluation.pose_errors_deg(test.skeleton, r.Y, test.Y).mean():.2f}")
        print(f"{label}: mean pose error (deg) " + ", ".join(row))


if __name__ == "__main__":
    main()
