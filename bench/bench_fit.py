"""Benchmark: what a model's structure costs to learn.

A fixed number of SCG iterations at N = 500 frames of the synthetic catches
(D = 27, q = 2, 11 trials as the sequences) for each model kind: plain
scaled GPLVM (the baseline of this run), RBF back constraints (X = K_bc A:
one N x N x q product per evaluation more), GPDM and balanced GPDM (a second
Cholesky, of the M x M dynamics kernel, M = N - sequences), both, and the
LLE topology prior (O(N k q) per evaluation, and the neighbour search and
local solves once, O(N^2 D + N k^3)). Prints
seconds per fit, ms per objective evaluation and the ratio to plain, all
measured in this run, in rounds that alternate the kinds.

Usage: python bench/bench_fit.py [--iters N] [--rounds R] [--json PATH]
"""

from __future__ import annotations

import argparse
import json
import pathlib
import time

import numpy as np

import gplvm_ik
from gplvm_ik import datasets

KINDS = {
    "sgplvm": {},
    "bc": {"back_constraints": "rbf"},
    "gpdm": {"dynamics": "gpdm"},
    "bgpdm": {"dynamics": "balanced"},
    "bc+gpdm": {"back_constraints": "rbf", "dynamics": "gpdm"},
    "lle": {"topology": "lle"},
}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--iters", type=int, default=100)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--frames", type=int, default=500)
    ap.add_argument("--json", default=str(pathlib.Path(__file__).parent / "results" / "fit.json"))
    args = ap.parse_args()
    data = datasets.synthetic_catches(n_trials=11, seed=0).poses
    idx = np.linspace(0, len(data.Y) - 1, min(args.frames, len(data.Y))).round().astype(int)
    # Keep the trials as sequences of the subsample.
    starts = sorted({int(np.searchsorted(idx, a)) for a, _ in data.trials})
    seqs = [(s, e) for s, e in zip(starts, starts[1:] + [len(idx)]) if e > s]
    Y = data.Y[idx]
    print(f"SCG fit, {args.iters} iterations, N = {len(Y)}, D = {Y.shape[1]}, q = 2, {len(seqs)} sequences")
    times = {k: [] for k in KINDS}
    evals = {}
    for _ in range(args.rounds):
        for name, kind in KINDS.items():
            t0 = time.perf_counter()
            m = gplvm_ik.ScaledGPLVM(2, **kind).fit(Y, sequences=seqs, max_iters=args.iters, seed=0, gtol=0,
                                                    xtol=0, ftol=0)
            times[name].append(time.perf_counter() - t0)
            evals[name] = m.fit_evaluations
    base = float(np.median(times["sgplvm"]))
    rows = []
    print(f"{'model':10s} {'s per fit':>10s} {'ms per eval':>12s} {'vs sgplvm':>10s}")
    for name in KINDS:
        s = float(np.median(times[name]))
        rows.append({"model": name, "seconds": s, "evaluations": evals[name], "ratio": s / base})
        print(f"{name:10s} {s:10.2f} {1e3 * s / evals[name]:12.2f} {s / base:9.2f}x")
    path = pathlib.Path(args.json)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"frames": len(Y), "iters": args.iters, "rows": rows}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
