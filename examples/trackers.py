"""Whole poses from a few trackers: train on some real trials, then
reconstruct unseen ones from 1, 2, 3 and 4 goals (the right hand; hand and
head; both hands and head; both hands and the head with its rotation, as a
VR headset and two controllers give them), with every method: the learned
kinds, the lookup (nn), classical IK (dls) and the oracle diagnostic.

The modelled joints are both arms, the torso and head (``joints="arms"``),
so one model of each kind serves every goal set. Settings as the README's
other tables: q = 2, 300 SCG iterations, seed 0, at most 400 training
frames. Prints one table per unseen path (pose error, pose step error, the
largest goal errors, frame-time median / p99 / max) and writes every number
to OUT/trackers.json.

Usage: python examples/trackers.py [OUT] [--kinds sgplvm,bc,...]   (needs ../shared/data/cmu)
"""

from __future__ import annotations

import json
import pathlib
import sys
import time

import cmu_examples
from cmu_examples import CMU
from gplvm_ik import PoseData, methods
from gplvm_ik.cli.files import load_spec, parse_spec
from gplvm_ik.evaluation import test_metrics
from gplvm_ik.goals import Goals
from gplvm_ik.methods import fit_model, solve_test
from gplvm_ik.mocap import check_same_layout, subsample
from gplvm_ik.units import infer_mm_per_unit

GOAL_SETS = {
    "hand": Goals(("right_hand",)),
    "hand+head": Goals(("right_hand", "head")),
    "hands+head": Goals(("right_hand", "left_hand", "head")),
    "hands+head+rot": Goals(("right_hand", "left_hand", "head"), ("head",)),
}
LEARNED = ["sgplvm", "paper", "bc", "gpdm", "bgpdm", "bc+gpdm", "lle", "bc+lle"]
BASELINES = ["nn", "dls", "oracle"]
# (label, training specs, test specs): the README's splits, with both arms modelled.
SPLITS = [
    ("rig", ["006_02.bvh", "006_10.bvh", "006_12.bvh"], ["006_14.bvh", "002_05.bvh:0s-6s"]),
    ("catch", ["143_20_30fps.bvh:0s-7.2s"], ["143_20_30fps.bvh:7.2s-10.8s"]),
]


def _row(metrics: dict, goals: Goals) -> dict:
    effectors = metrics["effectors"]
    return {
        "pose_err_deg": metrics["pose_err_deg"]["mean"],
        "pose_step_err_deg": metrics["pose_step_err_deg"]["mean"],
        "goal_err_mm_max": max(e["err_mm"]["max"] for e in effectors.values()),
        "orientation_err_deg_max": max((e["orientation_err_deg"]["max"] for e in effectors.values()
                                        if "orientation_err_deg" in e), default=None),
        "ms_median": metrics["ms_per_frame"]["median"], "ms_p99": metrics["ms_per_frame"]["p99"],
        "ms_max": metrics["ms_per_frame"]["max"], "converged_fraction": metrics["converged_fraction"],
    }


def run(kinds, out: pathlib.Path) -> dict:
    results: dict = {}
    effectors = ("right_hand", "left_hand", "head")
    for split, train_files, test_files in SPLITS:
        train = PoseData.concatenate(
            [load_spec(parse_spec(str(CMU / f)), 25.0, joints="arms", effectors=effectors) for f in train_files])
        train = subsample(train, 400)
        mm = infer_mm_per_unit(train.skeleton)[0]
        models, fitted = {}, {}  # paper and the oracle use the plain model: one fit per distinct kind
        for kind in list(kinds) + ["oracle"]:
            options = methods.MODEL_KINDS[kind] or {}
            key = tuple(sorted(options.items()))
            if key not in fitted:
                t0 = time.perf_counter()
                fitted[key], _ = fit_model(train, 2, 300, 0, progress=False, **options)
                print(f"[{split}] fitted {kind} in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
            models[kind] = fitted[key]
        for spec_text in test_files:
            spec = parse_spec(str(CMU / spec_text))
            test = load_spec(spec, 25.0, joints="arms", effectors=effectors)
            check_same_layout(train, test, spec.label)
            table = results.setdefault(spec.label, {})
            for goal_name, goals in GOAL_SETS.items():
                for method in list(kinds) + BASELINES:
                    model = models.get(method)
                    result, _ = solve_test(method, model, train, test, goals=goals)
                    metrics = test_metrics(method, result, test, spec.label, mm, model, train, goals)
                    table.setdefault(goal_name, {})[method] = _row(metrics, goals)
                    print(f"[{spec.label}] {goal_name:15s} {method:8s} pose {metrics['pose_err_deg']['mean']:.2f} deg",
                          file=sys.stderr)
    out.mkdir(parents=True, exist_ok=True)
    (out / "trackers.json").write_text(json.dumps(results, indent=1) + "\n")
    return results


def print_tables(results: dict, kinds) -> None:
    for label, table in results.items():
        print(f"\n### {label}: mean pose error / pose step error (degrees)\n")
        print("| method | " + " | ".join(GOAL_SETS) + " |")
        print("|---" * (len(GOAL_SETS) + 1) + "|")
        for method in list(kinds) + BASELINES:
            cells = [f"{table[g][method]['pose_err_deg']:.2f} / {table[g][method]['pose_step_err_deg']:.2f}"
                     for g in GOAL_SETS]
            print(f"| {method} | " + " | ".join(cells) + " |")
        print("\nbest learned method vs the lookup (nn) and DLS; the largest goal errors of every method but the "
              "oracle (a single projection, no search: it may miss) and the oracle's; the best method's frame "
              "times and the default's (sgplvm):\n")
        print("| goals | best learned | vs nn | vs dls | goal err max, mm (deg) | oracle's | best: ms median / p99 / "
              "max | sgplvm: ms median / p99 / max |")
        print("|---|---|---|---|---|---|---|---|")
        methods = [m for m in list(kinds) + BASELINES if m != "oracle"]
        for g in GOAL_SETS:
            best = min(kinds, key=lambda m: table[g][m]["pose_err_deg"])
            b, nn, dls = (table[g][m]["pose_err_deg"] for m in (best, "nn", "dls"))

            def goal_text(ms):
                mm = max(table[g][m]["goal_err_mm_max"] for m in ms)
                rot = [table[g][m]["orientation_err_deg_max"] for m in ms]
                return f"{mm:.2g}" + ("" if rot[0] is None else f" ({max(rot):.2g})")

            def times(m):
                r = table[g][m]
                return f"{r['ms_median']:.2f} / {r['ms_p99']:.2f} / {r['ms_max']:.2f}"

            print(f"| {g} | {best} {b:.2f} | {100 * (1 - b / nn):+.0f}% | {100 * (1 - b / dls):+.0f}% | "
                  f"{goal_text(methods)} | {goal_text(['oracle'])} | {times(best)} | "
                  f"{times('sgplvm') if 'sgplvm' in kinds else '-'} |")


def main(argv=None) -> int:
    return cmu_examples.main(argv, __doc__, "out/trackers", "--kinds", LEARNED, methods.TRAIN_KINDS,
                             "learned kinds", run, print_tables)


if __name__ == "__main__":
    sys.exit(main())
