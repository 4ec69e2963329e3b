"""A sparse model of a large motion library on catches it never saw, against
the nearest-pose lookup over the same library, a dense model of 500 frames
and the oracle (the sparse model's best pose, found knowing the truth).

    python examples/sparse_unseen.py      (about 2 minutes on 2 cores)

Trains on 500 synthetic catches (22,524 frames; seed 0) with M = 200 inducing
points (VFE, 100 SCG iterations), tests on 10 catches of another seed.
"""

import numpy as np

import gplvm_ik
from gplvm_ik import datasets, evaluation
from gplvm_ik.baselines import NearestPoseSolver, OracleSolver


def main():
    library = datasets.synthetic_catches(n_trials=500, seed=0)
    held = datasets.synthetic_catches(n_trials=10, seed=4321)
    sparse = gplvm_ik.ScaledGPLVM(2, inducing=200).fit(library.poses, max_iters=100, seed=0)
    small = datasets.synthetic_catches(n_trials=12, seed=0).poses.Y
    dense = gplvm_ik.ScaledGPLVM(2).fit(small[np.linspace(0, len(small) - 1, 500).round().astype(int)],
                                        max_iters=300, seed=0)
    methods = {
        f"sparse, N = {len(library.poses.Y)}, M = 200": lambda T, Y: gplvm_ik.IKSolver(sparse, held.skeleton)
        .solve_trajectory(T),
        "dense, N = 500": lambda T, Y: gplvm_ik.IKSolver(dense, held.skeleton).solve_trajectory(T),
        f"nn over the {len(library.poses.Y)} frames": lambda T, Y: NearestPoseSolver(library.poses, held.skeleton)
        .solve_trajectory(T),
        "oracle (the sparse model)": lambda T, Y: OracleSolver(sparse, held.skeleton).solve_trajectory(T, Y),
    }
    print(f"{len(held.poses.Y)} held-out frames in {len(held.trials)} catches; pose error (degrees)")
    for name, solve in methods.items():
        errors, ms = [], []
        for a, b in held.trials:
            Y = held.poses.Y[a:b]
            r = solve(held.skeleton.effector_positions(Y), Y)
            errors.append(evaluation.pose_errors_deg(held.skeleton, r.Y, Y))
            ms.append(r.ms_per_frame)
        e, t = np.concatenate(errors), np.concatenate(ms)
        print(f"{name:>34}: mean {e.mean():5.2f}  max {e.max():5.1f}   ms/frame median {np.median(t):.3f}  "
              f"p99 {np.percentile(t, 99):.3f}  max {t.max():.3f}")


if __name__ == "__main__":
    main()
