"""The measure of issue 26: a flat prior against a hierarchical one on
motions of another kind than the training ones. For each split (a trial of
another kind left out), the whole body modelled (``joints="full"``), at
most 400 training frames, q = 2 (the hierarchical model: q_0 = 2 at the
root, 2 per part), 300 SCG iterations, seed 0, 25 Hz:

  punch  the rig trials but 002_05, tested on the punch 002_05 (the first 6 s)
  shot   the rig trials but 006_14, tested on the shot 006_14
  catch  the catch 143_20's first 7.2 s, tested on its last 3.6 s (the one
         trial of its rig: the only split of a catch there is)

With one goal (the right hand), both hands + head, and the five goals
(hands, head, feet), every method's mean pose error (degrees): the learned
kinds, the lookup (nn), DLS from home and each model's oracle (the best
pose the model can give, found knowing the truth). Then missing markers
(``gplvm_ik.missing``) on the splits with legs: the right leg or the upper
body missing, every other modelled joint observed, scored on the missing
joints' mean geodesic error, with the mean training pose as one more
baseline. Prints markdown tables and writes every number to
OUT/prior_measure.json.

Usage: python examples/prior_measure.py [OUT] [--kinds sgplvm,hier]   (needs ../shared/data/cmu)
"""

from __future__ import annotations

import json
import pathlib
import sys
import time

import cmu_examples
from cmu_examples import CMU
import numpy as np

from gplvm_ik import PoseData, methods
from gplvm_ik.baselines import OracleSolver
from gplvm_ik.cli.files import load_spec, parse_spec
from gplvm_ik.evaluation import test_metrics
from gplvm_ik.goals import Goals
from gplvm_ik.methods import fit_model, solve_test
from gplvm_ik.missing import MissingJoints, solve_missing, with_task_effectors
from gplvm_ik.mocap import check_same_layout, subsample
from gplvm_ik.units import infer_mm_per_unit

RIG = ["006_02", "006_10", "006_12", "006_14", "002_05", "002_06"]
SPLITS = [
    ("punch", [f"{t}.bvh" for t in RIG if t != "002_05"], "002_05.bvh:0s-6s"),
    ("shot", [f"{t}.bvh" for t in RIG if t != "006_14"], "006_14.bvh"),
    ("catch", ["143_20_30fps.bvh:0s-7.2s"], "143_20_30fps.bvh:7.2s-10.8s"),
]
GOAL_SETS = {
    "hand": Goals(("right_hand",)),
    "hands+head": Goals(("right_hand", "left_hand", "head")),
    "five": Goals(("right_hand", "left_hand", "head", "right_foot", "left_foot")),
}
EFFECTORS = GOAL_SETS["five"].effectors
KINDS = ["sgplvm", "hier"]
BASELINES = ["nn", "dls"]
MISSING = ["right_leg", "upper"]
MISSING_BASELINES = ["nn", "dls", "mean"]


def _load(spec_text: str) -> PoseData:
    return load_spec(parse_spec(str(CMU / spec_text)), 25.0, joints="full", effectors=EFFECTORS)


def run(kinds, out: pathlib.Path) -> dict:
    results: dict = {}
    for split, train_files, test_file in SPLITS:
        train = subsample(PoseData.concatenate([_load(f) for f in train_files]), 400)
        test = _load(test_file)
        check_same_layout(train, test, test_file)
        mm = infer_mm_per_unit(train.skeleton)[0]
        models = {}
        for kind in kinds:
            t0 = time.perf_counter()
            models[kind], _ = fit_model(train, 2, 300, 0, progress=False, **(methods.MODEL_KINDS[kind] or {}))
            print(f"[{split}] fitted {kind} in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
        table = results.setdefault(split, {"frames": len(test.Y), "goals": {}, "missing": {}})
        # Each model's oracle latent points: the truth's nearest, whatever the goals (found once).
        oracle_x = {}
        for kind in kinds:
            t0 = time.perf_counter()
            finder = OracleSolver(models[kind], test.skeleton, ["right_hand"])
            oracle_x[kind] = np.array([finder.nearest_latent(y) for y in test.Y])
            print(f"[{split}] the {kind} oracle's latent points in {time.perf_counter() - t0:.1f} s", file=sys.stderr)

        def oracle(kind, skeleton, effectors, targets, orientations):
            """The oracle's answer on these goals: its latent points' f(x) projected onto them."""
            return OracleSolver(models[kind], skeleton, list(effectors)).solver.project(targets, oracle_x[kind],
                                                                                         orientations)

        for goal_name, goals in GOAL_SETS.items():
            row = table["goals"].setdefault(goal_name, {})
            runs = [(k, k, models[k]) for k in kinds] + [(b, b, None) for b in BASELINES]
            runs += [(f"oracle:{k}", "oracle", models[k]) for k in kinds]
            for label, method, model in runs:
                t0 = time.perf_counter()
                if method == "oracle":
                    result = oracle(label.split(":")[1], test.skeleton, goals.solved_effectors, goals.targets(test),
                                    goals.orientations(test))
                else:
                    result, _ = solve_test(method, model, train, test, goals=goals)
                metrics = test_metrics(method, result, test, test_file, mm, model, train, goals)
                row[label] = {"pose_err_deg": metrics["pose_err_deg"]["mean"],
                              "ms_median": metrics["ms_per_frame"]["median"],
                              "ms_p99": metrics["ms_per_frame"]["p99"], "ms_max": metrics["ms_per_frame"]["max"],
                              "converged_fraction": metrics["converged_fraction"]}
                print(f"[{split}] {goal_name:10s} {label:14s} pose {row[label]['pose_err_deg']:.2f} deg "
                      f"({time.perf_counter() - t0:.1f} s)", file=sys.stderr)
        if split == "catch":
            continue  # missing markers: unseen trials with legs, split by trial (the rig's)
        for preset in MISSING:
            task = MissingJoints.of(train.skeleton, preset)
            errors = {}
            for label, method, model in ([(k, k, models[k]) for k in kinds]
                                         + [(b, b, None) for b in MISSING_BASELINES]):
                errors[label] = solve_missing(method, model, train, test, task).mean_deg
                print(f"[{split}] missing {preset:10s} {label:14s} {errors[label]:.2f} deg", file=sys.stderr)
            test_e = with_task_effectors(test, task)
            for kind in kinds:
                label = f"oracle:{kind}"
                r = oracle(kind, test_e.skeleton, task.goals.effectors, task.targets(test_e),
                           task.goals.orientations(test_e))
                errors[label] = float(np.mean(task.errors_deg(test_e.skeleton, r.Y, test_e.Y)))
                print(f"[{split}] missing {preset:10s} {label:14s} {errors[label]:.2f} deg", file=sys.stderr)
            table["missing"][preset] = errors
    out.mkdir(parents=True, exist_ok=True)
    (out / "prior_measure.json").write_text(json.dumps(results, indent=1) + "\n")
    return results


def _pct(a: float, b: float) -> str:
    return f"{100 * (1 - a / b):+.0f}%"


def print_tables(results: dict, kinds) -> None:
    print("\n### Goals: mean pose error (degrees)\n")
    labels = list(kinds) + BASELINES + [f"oracle:{k}" for k in kinds]
    print("| split | goals | " + " | ".join(labels) + " | best learned vs nn / dls |")
    print("|---|---|" + "---|" * (len(labels) + 1))
    for split, table in results.items():
        for goal_name, row in table["goals"].items():
            best = min(kinds, key=lambda k: row[k]["pose_err_deg"])
            b = row[best]["pose_err_deg"]
            print(f"| {split} ({table['frames']} frames) | {goal_name} | "
                  + " | ".join(f"{row[m]['pose_err_deg']:.2f}" for m in labels)
                  + f" | {best}: {_pct(b, row['nn']['pose_err_deg'])} / {_pct(b, row['dls']['pose_err_deg'])} |")
    print("\n### Frame times, ms median / p99 / max (the learned kinds and DLS, same run)\n")
    timed = list(kinds) + ["dls"]
    print("| split | goals | " + " | ".join(timed) + " |")
    print("|---|---|" + "---|" * len(timed))
    for split, table in results.items():
        for goal_name, row in table["goals"].items():
            print(f"| {split} | {goal_name} | " + " | ".join(
                f"{row[m]['ms_median']:.2f} / {row[m]['ms_p99']:.2f} / {row[m]['ms_max']:.2f}" for m in timed) + " |")
    print("\n### Missing markers: the missing joints' mean geodesic error (degrees)\n")
    mlabels = list(kinds) + MISSING_BASELINES + [f"oracle:{k}" for k in kinds]
    print("| split | missing | " + " | ".join(mlabels) + " | best learned vs nn / dls / mean |")
    print("|---|---|" + "---|" * (len(mlabels) + 1))
    for split, table in results.items():
        for preset, errors in table["missing"].items():
            best = min(kinds, key=lambda k: errors[k])
            vs = " / ".join(_pct(errors[best], errors[b]) for b in MISSING_BASELINES)
            print(f"| {split} | {preset} | " + " | ".join(f"{errors[m]:.2f}" for m in mlabels) + f" | {best}: {vs} |")


def main(argv=None) -> int:
    return cmu_examples.main(argv, __doc__, "out/prior_measure", "--kinds", KINDS, methods.TRAIN_KINDS,
                             "learned kinds", run, print_tables)


if __name__ == "__main__":
    sys.exit(main())
