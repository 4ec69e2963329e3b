"""Benchmark: cross-validated model selection over the default grid.

``gplvm_ik.select`` with its default grid (kinds sgplvm, bc, gpdm,
bc+gpdm, lle, bc+lle; q = 2, 3, 4; restarts 0 and 2: 36 candidates, 18
fits per fold) on 400 frames of 3 trials: the CMU dribbling trials 006_02,
006_10 and 006_12 when ../shared/data/cmu is present, else 9 synthetic
catches stacked into 3 trials of about 130 frames. 300 SCG iterations
per fit (the results' setting), the folds on this machine's cores.

Prints the wall time of the whole selection (the issue's goal: under 5
minutes on this 2-core machine) and where it went: the fold fits by kind
and the IK solves (both summed over the worker threads, so their total
exceeds the wall time on several cores), and the refit of the winner.
A shared machine's load shows directly in these numbers: the run also
prints the load average at its start and end.

Usage: python bench/bench_select.py [--iters N] [--workers W] [--json PATH]
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import time

import numpy as np

import gplvm_ik
from gplvm_ik import datasets, selection
from gplvm_ik.cli.files import load_spec, parse_spec
from gplvm_ik.mocap import subsample

CMU = pathlib.Path(__file__).resolve().parents[1].parent / "shared" / "data" / "cmu"


def bench_data():
    if CMU.is_dir():
        parts = [load_spec(parse_spec(str(CMU / f)), 25.0) for f in ("006_02.bvh", "006_10.bvh", "006_12.bvh")]
        return subsample(gplvm_ik.PoseData.concatenate(parts), 400), "CMU 006_02, 006_10, 006_12"
    d = datasets.synthetic_catches(n_trials=9, seed=0).poses
    # Three trials of three catches each.
    cuts = [d.trials[0][0], d.trials[3][0], d.trials[6][0], d.trials[-1][1]]
    d.trials = [(a, b) for a, b in zip(cuts, cuts[1:])]
    return subsample(d, 400), "9 synthetic catches as 3 trials"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--iters", type=int, default=300)
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--json", default=str(pathlib.Path(__file__).parent / "results" / "select.json"))
    args = ap.parse_args()
    data, what = bench_data()
    print(f"selection over the default grid ({len(selection.Grid().candidates())} candidates), {what}: "
          f"N = {len(data.Y)}, D = {data.Y.shape[1]}, {len(data.trials)} trials, {args.iters} SCG iterations, "
          f"load average {os.getloadavg()[0]:.1f}")
    timings: dict = {}
    real = selection._fold_scores

    def timed(data, fold, kind, latent_dim, restarts, max_iters, seed, goals, rule=False):
        out = real(data, fold, kind, latent_dim, restarts, max_iters, seed, goals, rule)
        timings.setdefault(kind, []).append((out["fit_seconds"], out["solve_seconds"]))
        return out

    selection._fold_scores = timed  # a local run calls it in this process
    t0 = time.perf_counter()
    try:
        sel = gplvm_ik.select(data, max_iters=args.iters, workers=args.workers, progress=True)
    finally:
        selection._fold_scores = real
    total = time.perf_counter() - t0
    wall = sel.seconds["selection_wall"]
    print(f"\nchose {sel.chosen.label}; selection {wall:.1f} s wall, refit {sel.seconds['refit']:.1f} s, "
          f"total {total:.1f} s ({'under' if total < 300 else 'OVER'} the 5-minute goal), load average "
          f"{os.getloadavg()[0]:.1f}")
    print(f"{'kind':10s} {'fits':>5s} {'fit s (sum)':>12s} {'s per fit':>10s} {'IK s (sum)':>11s}")
    rows = []
    for kind in sel.settings["grid"]["kinds"]:
        t = np.array(timings[kind])
        rows.append({"kind": kind, "fits": len(t), "fit_seconds": float(t[:, 0].sum()),
                     "solve_seconds": float(t[:, 1].sum())})
        print(f"{kind:10s} {len(t):5d} {t[:, 0].sum():12.1f} {t[:, 0].mean():10.2f} {t[:, 1].sum():11.1f}")
    print(f"{'all':10s} {sum(r['fits'] for r in rows):5d} {sel.seconds['fits']:12.1f} {'':10s} "
          f"{sel.seconds['solves']:11.1f}")
    path = pathlib.Path(args.json)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"data": what, "frames": len(data.Y), "iters": args.iters, "chosen": sel.chosen.label,
                                "selection_wall_seconds": wall, "refit_seconds": sel.seconds["refit"],
                                "total_seconds": total, "rows": rows}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
