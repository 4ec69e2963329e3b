"""How much of the hierarchical model's gap to its oracle is the search:
the IK's settings (more restarts, more evaluations per restart, a larger
budget) under the hierarchical model of examples/prior_measure.py, on its
unseen punch and shot with both hands + head. Prints the mean pose error
and the median frame time of each.

Usage: python examples/hier_search.py   (needs ../shared/data/cmu)
"""

import sys
import time
from typing import Any, Dict, List

import numpy as np

import gplvm_ik
import prior_measure as pm
from gplvm_ik import PoseData
from gplvm_ik.evaluation import pose_errors_deg
from gplvm_ik.mocap import subsample

eff = ["right_hand", "left_hand", "head"]
if not pm.CMU.is_dir():
    sys.exit(f"needs the CMU trials in {pm.CMU}")
for split, train_files, test_file in pm.SPLITS[:2]:
    train = subsample(PoseData.concatenate([pm._load(f) for f in train_files]), 400)
    test = pm._load(test_file)
    hier = gplvm_ik.HierarchicalGPLVM(2).fit(train, max_iters=300, seed=0, progress=False)
    targets = np.stack([test.skeleton.effector_positions(test.Y, e) for e in eff], axis=1)
    settings: List[Dict[str, Any]] = [{}, {"restart_evaluations": 45}, {"restarts": 5},
                                      {"restarts": 5, "restart_evaluations": 45},
                                      {"max_evaluations": 1000, "restart_evaluations": 100}]
    for opts in settings:
        t0 = time.perf_counter()
        r = gplvm_ik.IKSolver(hier, test.skeleton, eff, **opts).solve_trajectory(targets)
        print(split, opts, f"{np.mean(pose_errors_deg(test.skeleton, r.Y, test.Y)):.2f} deg",
              f"{np.median(r.ms_per_frame):.1f} ms median", f"{time.perf_counter()-t0:.1f} s", flush=True)
