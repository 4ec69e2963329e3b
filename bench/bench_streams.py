"""Benchmark: how many three-goal avatars fit in a VR frame.

The model and path of bench_goals.py (both arms modelled, N = 500 frames of
five rig trials, the unseen shot 006_14; both hands and the head as goals;
the synthetic catches with two goals without ../shared). K avatars each
follow the path from their own start frame (avatar k starts k * 7 frames in,
wrapping, so the avatars do different work in a frame), stepped together by
IKSolver.streams(K) on 1 thread (serial) and on every core. Per frame of the
host: the time of the one step() call for all K, median / p99 / max. The
baseline, measured in the same run: the same avatars stepped one after the
other through K separate IKStream.step calls (the cost a host pays today),
and DLS from home stepping the same K paths (classical IK, the cost a game
pays now). Prints, for each way, the largest K whose p99 fits in 11.1 ms
(90 Hz), and the answers' agreement with the separate streams (exact).

Usage: python bench/bench_streams.py [--frames 60] [--json bench/results/streams.json]
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import sys
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

import gplvm_ik  # noqa: E402
from gplvm_ik.baselines import DLSSolver  # noqa: E402
from gplvm_ik.mocap import home_pose  # noqa: E402

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from bench_goals import data_and_paths  # noqa: E402
from bench_ik import tail  # noqa: E402

FRAME_MS = 1e3 / 90


def paths_for(targets: np.ndarray, K: int, frames: int) -> np.ndarray:
    """[frames, K, E, 3]: avatar k on the path from frame 7 k (wrapping)."""
    T = len(targets)
    return np.stack([targets[(np.arange(frames) + 7 * k) % T] for k in range(K)], axis=1)


def timed(step, frames: int) -> np.ndarray:
    ms = np.empty(frames)
    for t in range(frames):
        t0 = time.perf_counter()
        step(t)
        ms[t] = (time.perf_counter() - t0) * 1e3
    return ms


def run(solver, dls_home, effectors, targets, K: int, frames: int, threads: int):
    paths = paths_for(targets, K, frames)
    streams = solver.streams(K, threads=threads)
    together = []
    ms = timed(lambda t: together.append(streams.step(paths[t])), frames)
    separate = [solver.stream() for _ in range(K)]
    alone = []
    ms_alone = timed(lambda t: alone.append([separate[k].step(paths[t, k]) for k in range(K)]), frames)
    exact = all(np.array_equal(a.y, b.y) for fa, fb in zip(together, alone) for a, b in zip(fa, fb))
    dls = DLSSolver(solver.skeleton, dls_home, effectors)
    t0 = time.perf_counter()
    for k in range(K):  # DLS's own path per avatar, as a game's classical IK steps it
        dls.solve_trajectory(paths[:, k])
    dls_ms = (time.perf_counter() - t0) * 1e3 / frames
    return tail(ms), tail(ms_alone), dls_ms, exact


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--json", default=str(pathlib.Path(__file__).parent / "results" / "streams.json"))
    args = ap.parse_args()
    what, effectors, train, paths = data_and_paths(500)
    _, test, _ = paths[1]
    model = gplvm_ik.ScaledGPLVM(2).fit(train, max_iters=300, progress=False, seed=0)
    solver = gplvm_ik.IKSolver(model, test.skeleton, effectors)
    targets = np.stack([test.skeleton.effector_positions(test.Y, e) for e in effectors], axis=1)
    cores = os.cpu_count() or 1
    print(f"{what}; goals: {', '.join(effectors)}; {args.frames} host frames per K; {cores} cores")
    print(f"{'K':>3} {'threads':>7}  {'one call: median p99 max (ms)':>30}  {'K separate steps: median p99':>29}  "
          f"{'DLS, K paths (ms/frame)':>23}  exact")
    rows, fits = [], {}
    for K in (1, 2, 4, 8, 12, 16, 24, 32):
        for threads in sorted({1, cores}):
            one, sep, dls_ms, exact = run(solver, home_pose(train), effectors, targets, K, args.frames, threads)
            rows.append({"K": K, "threads": threads, "one_call": one, "separate": sep, "dls_ms": dls_ms,
                         "exact": exact})
            print(f"{K:3d} {threads:7d}  {one['median']:9.2f} {one['p99']:9.2f} {one['max']:9.2f}   "
                  f"{sep['median']:14.2f} {sep['p99']:13.2f}  {dls_ms:23.2f}  {exact}", flush=True)
            if one["p99"] <= FRAME_MS:
                fits[threads] = K
        if all(r["one_call"]["p99"] > FRAME_MS for r in rows if r["K"] == K):
            break  # no thread count fits this K: larger ones will not either
    for threads in sorted({1, cores}):
        print(f"avatars within an {FRAME_MS:.1f} ms frame at p99, {threads} thread(s): {fits.get(threads, 0)} "
              f"(goal: 16 on 2 cores)")
    pathlib.Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    with open(args.json, "w") as f:
        json.dump({"data": what, "effectors": effectors, "frames": args.frames, "cores": cores,
                   "frame_ms": FRAME_MS, "fits": fits, "rows": rows}, f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
