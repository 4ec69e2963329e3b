"""The LLE topology prior at a few settings of k (topology_neighbors) and
lambda (topology_weight) on the three unseen paths of the README's results
table, with its settings (q = 2, 300 SCG iterations, seed 0, at most 400
training frames): the mean pose error of lle and bc+lle, and the share of
the gap between the nearest-pose lookup (nn) and the oracle each closes.
The default is k = 8, lambda = D_a / q; the others are reported beside it,
not chosen from it (the defaults were fixed before these numbers). Also
prints, per training set, the share of LLE neighbours in another trial and
L_topo (at lambda = 1) at the plain fit's and the default lle fit's X.

Usage: python examples/lle_settings.py   (needs ../shared/data/cmu)
"""

import pathlib
import sys

import numpy as np

import gplvm_ik
from gplvm_ik import _core
from gplvm_ik.cli.files import load_spec, parse_spec
from gplvm_ik.evaluation import test_metrics
from gplvm_ik.methods import fit_model, solve_test
from gplvm_ik.mocap import PoseData, subsample

CMU = pathlib.Path(__file__).resolve().parents[2] / "shared" / "data" / "cmu"
SPLITS = [  # (label, training files, unseen test paths): those of examples/paper_results.sh
    ("rig", ["006_02.bvh", "006_10.bvh", "006_12.bvh"], ["006_14.bvh", "002_05.bvh:0s-6s"]),
    ("catch", ["143_20_30fps.bvh:0s-7.2s"], ["143_20_30fps.bvh:7.2s-10.8s"]),
]


def pose_error(method, model, train, test):
    result, _ = solve_test(method, model, train, test)
    return test_metrics(method, result, test, "", 1.0)["pose_err_deg"]["mean"]


def main() -> int:
    if not CMU.is_dir():
        print(f"needs the CMU trials in {CMU}", file=sys.stderr)
        return 1
    for label, train_files, test_files in SPLITS:
        train = subsample(PoseData.concatenate([load_spec(parse_spec(str(CMU / f)), 25.0) for f in train_files]), 400)
        tests = [(f, load_spec(parse_spec(str(CMU / f)), 25.0)) for f in test_files]
        plain, _ = fit_model(train, 2, 300, 0, progress=False)
        da = len(plain.core.active_columns)
        default = _core.default_topology_weight(da, 2)
        base = {f: (pose_error("nn", None, train, t), pose_error("oracle", plain, train, t)) for f, t in tests}
        for f, (nn, oracle) in base.items():
            print(f"{label} {f}: nn {nn:.2f}, oracle {oracle:.2f} deg (D_a = {da}, default lambda = {default:.4g})")
        nb, w = gplvm_ik.topology_prior_weights(train.Y, 8)
        trial = np.zeros(len(train.Y), int)
        for i, (a, b) in enumerate(train.trials):
            trial[a:b] = i
        print(f"  {len(train.trials)} training trial(s); LLE neighbours in another trial: "
              f"{np.mean(trial[nb] != trial[:, None]):.1%}; L_topo (lambda = 1) at the plain fit's X: "
              f"{gplvm_ik.topology_objective(plain.X, nb, w)[0]:.4g}")
        for k, lam in ((8, None), (16, None), (8, 10 * default), (8, 1.0)):
            for name, kind in (("lle", {}), ("bc+lle", {"back_constraints": "rbf"})):
                model, _ = fit_model(train, 2, 300, 0, progress=False, topology="lle", topology_neighbors=k,
                                     topology_weight=lam, **kind)
                if (k, lam, name) == (8, None, "lle"):
                    print(f"  L_topo (lambda = 1) at the default lle fit's X: "
                          f"{gplvm_ik.topology_objective(model.X, nb, w)[0]:.4g}")
                cells = []
                for f, t in tests:
                    e = pose_error(name, model, train, t)
                    nn, oracle = base[f]
                    cells.append(f"{f} {e:.2f} deg (share {(nn - e) / (nn - oracle):.2f})")
                weight = "D_a/q" if lam is None else f"{lam:.4g}"
                print(f"  {name:6s} k = {k:2d}, lambda = {weight:>6s}: " + ", ".join(cells))
    return 0


if __name__ == "__main__":
    sys.exit(main())
