"""The hierarchical model's coupling: its root GP's fixed noise 1/beta_0
(default beta_0 = 100) sets how far a part's latent point may stray from
what the root predicts. Fits the model of examples/prior_measure.py with
beta_0 = 100, 1000 and 10000 on its unseen punch and shot, and prints with
both hands + head the IK's and the oracle's mean pose error (degrees), the
lookup's for reference. A diagnostic of what limits the hierarchical IK,
not a tuning: the default stays.

Usage: python examples/hier_coupling.py   (needs ../shared/data/cmu)
"""

import sys

import numpy as np

import gplvm_ik
import prior_measure as pm
from gplvm_ik import PoseData
from gplvm_ik.baselines import NearestPoseSolver, OracleSolver
from gplvm_ik.evaluation import pose_errors_deg
from gplvm_ik.mocap import subsample

EFFECTORS = ["right_hand", "left_hand", "head"]
if not pm.CMU.is_dir():
    sys.exit(f"needs the CMU trials in {pm.CMU}")
print("| split | beta_0 | hier IK | hier oracle | nn |")
print("|---|---|---|---|---|")
for split, train_files, test_file in pm.SPLITS[:2]:
    train = subsample(PoseData.concatenate([pm._load(f) for f in train_files]), 400)
    test = pm._load(test_file)
    targets = np.stack([test.skeleton.effector_positions(test.Y, e) for e in EFFECTORS], axis=1)
    nn = NearestPoseSolver(train, test.skeleton, EFFECTORS).solve_trajectory(targets)
    nn_err = np.mean(pose_errors_deg(test.skeleton, nn.Y, test.Y))
    for beta0 in (100.0, 1000.0, 10000.0):
        hier = gplvm_ik.HierarchicalGPLVM(2, root_beta=beta0).fit(train, max_iters=300, seed=0, progress=False)
        ik = gplvm_ik.IKSolver(hier, test.skeleton, EFFECTORS).solve_trajectory(targets)
        oracle = OracleSolver(hier, test.skeleton, EFFECTORS).solve_trajectory(targets, test.Y)
        print(f"| {split} | {beta0:g} | {np.mean(pose_errors_deg(test.skeleton, ik.Y, test.Y)):.2f} | "
              f"{np.mean(pose_errors_deg(test.skeleton, oracle.Y, test.Y)):.2f} | {nn_err:.2f} |", flush=True)
