"""Search or density: on the unseen shot with both hands + head, the
hierarchical model of examples/prior_measure.py's L at the IK's answer
against L at the oracle's (the truth's nearest latent vector, projected
onto the same goals), every fourth frame. If the IK's is lower, its search
found what the density prefers, and the density (not the search) keeps it
from the truth.

Usage: python examples/hier_density.py   (needs ../shared/data/cmu)
"""

import sys

import numpy as np

import gplvm_ik
import prior_measure as pm
from gplvm_ik import PoseData
from gplvm_ik.baselines import OracleSolver
from gplvm_ik.mocap import subsample

if not pm.CMU.is_dir():
    sys.exit(f"needs the CMU trials in {pm.CMU}")
eff = ["right_hand", "left_hand", "head"]
split, train_files, test_file = pm.SPLITS[1]
train = subsample(PoseData.concatenate([pm._load(f) for f in train_files]), 400)
test = pm._load(test_file)
hier = gplvm_ik.HierarchicalGPLVM(2).fit(train, max_iters=300, seed=0, progress=False)
targets = np.stack([test.skeleton.effector_positions(test.Y, e) for e in eff], axis=1)
ik = gplvm_ik.IKSolver(hier, test.skeleton, eff).solve_trajectory(targets)
o = OracleSolver(hier, test.skeleton, eff)
idx = range(0, len(test.Y), 4)
prior = hier._pose_prior()
at_oracle, at_ik = [], []
for t in idx:
    x = o.nearest_latent(test.Y[t])
    r = o.solver.project(targets[t:t + 1], x[None, :])
    at_oracle.append(prior.objective(x, r.Y[0])[0])
    at_ik.append(ik.objectives[t])
gap = np.array(at_ik) - np.array(at_oracle)
print(split, "frames", len(gap), "L at the IK's answer - L at the oracle's: median", np.median(gap),
      "share of frames where the IK's is lower", np.mean(gap < 0))
