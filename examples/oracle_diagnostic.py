"""Is the IK's remaining pose error the search's or the objective's?

For the plain and the back-constrained model on the held-out CMU paths of
examples/paper_results.sh, it compares, frame by frame, the IK's answer with
the oracle's (the model's latent point whose f(x) is nearest the true pose,
projected onto the hand goal): in the frames where the oracle's pose is more
than a degree better, which of the two has the lower L_IK? If the IK's does,
the optimiser found what L_IK asks for and a better search cannot help.

Usage: python examples/oracle_diagnostic.py   (needs ../shared/data/cmu; about a minute)
"""

import pathlib

import numpy as np

import gplvm_ik
from gplvm_ik import evaluation
from gplvm_ik.cli.files import load_spec, parse_spec
from gplvm_ik.mocap import subsample
from gplvm_ik.baselines import OracleSolver

CMU = pathlib.Path(__file__).resolve().parents[1].parent / "shared" / "data" / "cmu"


def load(*specs):
    return [load_spec(parse_spec(str(CMU / s)), 25.0) for s in specs]


def main():
    splits = [
        ("catch", gplvm_ik.PoseData.concatenate(load("143_20_30fps.bvh:0s-7.2s")), load("143_20_30fps.bvh:7.2s-10.8s")),
        ("rig", subsample(
            gplvm_ik.PoseData.concatenate(load("006_02.bvh", "006_10.bvh", "006_12.bvh")), 400),
         load("006_14.bvh", "002_05.bvh:0s-6s")),
    ]
    total = exceptions = 0
    for name, train, tests in splits:
        for kind in ({}, {"back_constraints": "rbf"}):
            model = gplvm_ik.ScaledGPLVM(2, **kind).fit(train, max_iters=300, seed=0)
            for test in tests:
                targets = test.skeleton.effector_positions(test.Y)
                ik = gplvm_ik.IKSolver(model, test.skeleton).solve_trajectory(targets)
                oracle = OracleSolver(model, test.skeleton).solve_trajectory(targets, test.Y)
                L_ik = np.array([gplvm_ik.pose_objective(model, x, y)[0] for x, y in zip(ik.X, ik.Y)])
                L_or = np.array([gplvm_ik.pose_objective(model, x, y)[0] for x, y in zip(oracle.X, oracle.Y)])
                e_ik = evaluation.pose_errors_deg(test.skeleton, ik.Y, test.Y)
                e_or = evaluation.pose_errors_deg(test.skeleton, oracle.Y, test.Y)
                better = e_or < e_ik - 1.0
                lower = int(np.sum(L_or[better] < L_ik[better]))
                total += int(better.sum())
                exceptions += lower
                print(f"{name} {test.sources[0]} ({'bc' if kind else 'plain'}): the oracle's pose is > 1 deg better in "
                      f"{better.sum()}/{len(e_ik)} frames; in {lower} of those it also has the lower L_IK")
    print(f"all: {exceptions} of {total} such frames have the oracle's L_IK lower than the IK's")


if __name__ == "__main__":
    main()
