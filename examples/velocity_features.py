"""Velocity features (style-based IK): do they help on unseen motion?

Every learned kind of ``gplvm-ik evaluate`` is trained twice on the
results' splits (docs/guides/evaluation.md), on the poses alone and on the poses with their velocity
columns (``to_features(velocities=True)``: each pose entry's rate fps (y_t
- y_{t-1})), and solves the right hand's path of each unseen trial (and of
the catch's training frames 0-90); with velocities, twice: the velocity
columns left free (the default rule) and fixed from the previous solved
frame (``velocity_from_previous=True``). Settings as the results' table:
q = 2, 300 SCG iterations, seed 0, at most 400 training frames. Prints the
mean pose error (degrees) of each kind on every path: poses alone / with
velocities, fixed / free, and the lookup (nn) for reference (its poses are
the same either way), and writes OUT/velocity_features.json.

Usage: python examples/velocity_features.py [OUT] [--kinds sgplvm,bc,...]   (needs ../shared/data/cmu)
"""

from __future__ import annotations

import json
import pathlib
import sys
import time

import cmu_examples
from cmu_examples import CMU
from gplvm_ik import PoseData, evaluation, methods
from gplvm_ik.cli.files import load_spec, parse_spec
from gplvm_ik.methods import fit_model, solve_test
from gplvm_ik.mocap import subsample

LEARNED = ["sgplvm", "paper", "bc", "gpdm", "bc+gpdm", "lle", "bc+lle"]
SPLITS = [
    ("rig", ["006_02.bvh", "006_10.bvh", "006_12.bvh"], ["006_14.bvh", "002_05.bvh:0s-6s"]),
    ("catch", ["143_20_30fps.bvh:0s-7.2s"], ["143_20_30fps.bvh:7.2s-10.8s", "143_20_30fps.bvh:0s-3.6s"]),
]


def run(kinds, out: pathlib.Path) -> dict:
    results: dict = {}
    for split, train_files, test_files in SPLITS:
        for velocities in (False, True):
            load = lambda text: load_spec(parse_spec(str(CMU / text)), 25.0, velocities=velocities)  # noqa: E731
            train = subsample(PoseData.concatenate([load(f) for f in train_files]), 400)
            tests = [load(f) for f in test_files]
            models: dict = {}
            for method in kinds:
                options = methods.MODEL_KINDS[method] or {}
                key = tuple(sorted(options.items()))
                if key not in models:
                    t0 = time.perf_counter()
                    models[key] = fit_model(train, 2, 300, 0, progress=False, **options)[0]
                    print(f"[{split}{' +velocities' if velocities else ''}] fitted {method} in "
                          f"{time.perf_counter() - t0:.1f} s", file=sys.stderr)
                for spec_text, test in zip(test_files, tests):
                    row = results.setdefault(spec_text, {}).setdefault(method, {})
                    for rule in ([True, False] if velocities else [True]):
                        result, _ = solve_test(method, models[key], train, test, velocity_from_previous=rule)
                        err = float(evaluation.pose_errors_deg(test.skeleton, result.Y, test.Y).mean())
                        row["poses" if not velocities else "fixed" if rule else "free"] = err
            if not velocities:
                for spec_text, test in zip(test_files, tests):
                    result, _ = solve_test("nn", None, train, test)
                    results[spec_text]["nn"] = float(evaluation.pose_errors_deg(test.skeleton, result.Y,
                                                                                test.Y).mean())
    out.mkdir(parents=True, exist_ok=True)
    (out / "velocity_features.json").write_text(json.dumps(results, indent=1) + "\n")
    return results


def print_table(results: dict, kinds) -> None:
    paths = list(results)
    print("| method | " + " | ".join(f"{p}: poses / fixed / free" for p in paths) + " |")
    print("|---" * (len(paths) + 1) + "|")
    for method in kinds:
        cells = [" / ".join(f"{results[p][method][k]:.2f}" for k in ("poses", "fixed", "free")) for p in paths]
        print(f"| {method} | " + " | ".join(cells) + " |")
    print("| nn | " + " | ".join(f"{results[p]['nn']:.2f}" for p in paths) + " |")
    for rule in ("fixed", "free"):
        pairs = [(results[p][m]["poses"], results[p][m][rule]) for p in paths if "0-90" not in p for m in kinds]
        better = sum(v < base for base, v in pairs)
        print(f"\nwith velocities, {rule}: lower pose error than the poses alone in {better} of {len(pairs)} "
              f"(kind, unseen path) pairs; mean change {sum(v - b for b, v in pairs) / len(pairs):+.2f} deg")


def main(argv=None) -> int:
    return cmu_examples.main(argv, __doc__, "out/velocity_features", "--kinds", LEARNED, methods.TRAIN_KINDS,
                             "learned kinds", run, print_table)


if __name__ == "__main__":
    sys.exit(main())
