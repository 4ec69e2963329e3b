"""The cross-validated choice (``evaluate --method auto``) on the
three unseen CMU paths, with one goal (the right hand) and two (right hand
and head): which candidate the selection chose on the training files
alone, its pose error on each unseen path, the best single method of
``gplvm-ik evaluate`` on that path at the results' settings (docs/guides/evaluation.md) (q = 2, known
only afterwards; the oracle, which needs the truth, is left out) and the
nearest-pose lookup (nn).

Settings as the results' tables: 300 SCG iterations, seed 0, at most 400
training frames, the default joints. Every number is the one ``gplvm-ik
evaluate`` prints for the same arguments (the fits and solves are its own
functions). Prints a table per goal set and writes OUT/auto_selection.json.

Usage: python examples/auto_selection.py [OUT] [--goals hand,hand+head]   (needs ../shared/data/cmu; about
15 minutes on two cores)
"""

from __future__ import annotations

import json
import pathlib
import sys
import time

import cmu_examples
from cmu_examples import CMU
from gplvm_ik import PoseData, evaluation, methods, select
from gplvm_ik.cli.files import load_spec, parse_spec
from gplvm_ik.goals import Goals
from gplvm_ik.methods import fit_model, solve_test
from gplvm_ik.mocap import subsample

GOAL_SETS = {"hand": Goals(("right_hand",)), "hand+head": Goals(("right_hand", "head"))}
SINGLE = ["sgplvm", "paper", "bc", "gpdm", "bgpdm", "bc+gpdm", "lle", "bc+lle", "dls", "nn"]
SPLITS = [
    ("rig", ["006_02.bvh", "006_10.bvh", "006_12.bvh"], ["006_14.bvh", "002_05.bvh:0s-6s"]),
    ("catch", ["143_20_30fps.bvh:0s-7.2s"], ["143_20_30fps.bvh:7.2s-10.8s"]),
]


def pose_error(method, model, train, test, goals, restarts=None) -> float:
    result, _ = solve_test(method, model, train, test, goals=goals, restarts=restarts)
    return evaluation.pose_errors_deg(test.skeleton, result.Y, test.Y).mean()


def _key(options: dict) -> tuple:
    return tuple(sorted(options.items()))


def run(goal_names, out: pathlib.Path) -> dict:
    results: dict = {}
    for goal_name in goal_names:
        goals = GOAL_SETS[goal_name]
        for split, train_files, test_files in SPLITS:
            load = lambda text: load_spec(parse_spec(str(CMU / text)), 25.0, effectors=goals.effectors)  # noqa: E731
            train = subsample(PoseData.concatenate([load(f) for f in train_files]), 400)
            tests = [load(f) for f in test_files]
            t0 = time.perf_counter()
            sel = select(train, effectors=goals.effectors, max_iters=300, seed=0, workers=2)
            print(f"[{goal_name} {split}] chose {sel.chosen.label} in {time.perf_counter() - t0:.0f} s "
                  f"(selection {sel.seconds['selection_wall']:.0f} s)", file=sys.stderr)
            models: dict = {}  # paper uses the plain model: one fit per distinct kind
            for method in SINGLE:
                options = methods.MODEL_KINDS[method]
                if options is not None and _key(options) not in models:
                    models[_key(options)] = fit_model(train, 2, 300, 0, progress=False, **options)[0]
            for spec_text, test in zip(test_files, tests):
                single: dict = {}
                for method in SINGLE:
                    options = methods.MODEL_KINDS[method]
                    model = None if options is None else models[_key(options)]
                    single[method] = pose_error(method, model, train, test, goals)
                row = {"chosen": sel.chosen.label, "cv_score": sel.score(sel.chosen).mean,
                       "auto": pose_error("sgplvm", sel.model, train, test, goals, sel.chosen.restarts),
                       "single": single}
                results.setdefault(goal_name, {})[spec_text] = row
                print(f"[{goal_name} {spec_text}] auto {row['auto']:.2f}, "
                      + ", ".join(f"{m} {e:.2f}" for m, e in single.items()), file=sys.stderr)
            results.setdefault("tables", {}).setdefault(goal_name, {})[split] = sel.to_dict()
    out.mkdir(parents=True, exist_ok=True)
    (out / "auto_selection.json").write_text(json.dumps(results, indent=1) + "\n")
    return results


def print_tables(results: dict, goal_names) -> None:
    for goal_name in goal_names:
        print(f"\n### goals: {GOAL_SETS[goal_name].label} (mean pose error, degrees)\n")
        print("| unseen path | auto chose (CV score) | auto | best single method | auto / best | nn | auto vs nn |")
        print("|---|---|---|---|---|---|---|")
        for path, row in results[goal_name].items():
            best = min(row["single"], key=row["single"].get)
            b, nn, auto = row["single"][best], row["single"]["nn"], row["auto"]
            print(f"| {path} | {row['chosen']} ({row['cv_score']:.2f}) | {auto:.2f} | {best} {b:.2f} | "
                  f"{auto / b:.3f} | {nn:.2f} | {100 * (auto / nn - 1):+.1f}% |")


def main(argv=None) -> int:
    return cmu_examples.main(argv, __doc__, "out/auto_selection", "--goals", GOAL_SETS, GOAL_SETS,
                             "goal sets", run, print_tables)


if __name__ == "__main__":
    sys.exit(main())
