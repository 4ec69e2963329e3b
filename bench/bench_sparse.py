"""Benchmark: sparse scaled GPLVMs at tens of thousands of frames, and batch IK.

All measured in this run:
  1. One objective + gradient (D = 40, q = 2) at N x M = 2000 x 100, 5000 x 100,
     5000 x 200 and 20000 x 200: ours (VFE; DTC and FITC at 5000 x 100)
     against GPy's SparseGPLVM (RBF + white, if installed), and against the
     floor N M^2 + N M D multiply-adds at the machine's measured peak GEMM
     rate (the faster of numpy's dgemm and the OpenBLAS the library links,
     2000 x 2000), with the rate of one GEMM of the objective's own shape
     ([M, M] x [M, N]) beside it.
  2. A 100-iteration fit on about 22,000 synthetic catch frames with M = 200.
  3. IK per frame on held-out synthetic catches with that sparse model
     against a dense model of N = 500 frames (median, p99, and pose error).
  4. Batch IK of 64 held-out clips: one thread, local threads, and a local
     Dask cluster with 1 and 2 worker processes (if dask is installed), the
     answers checked equal to the one-thread ones.

Usage: python bench/bench_sparse.py [--quick] [--json PATH]
"""

from __future__ import annotations

import argparse
import ctypes
import ctypes.util
import json
import os
import pathlib
import platform
import sys
import time

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from _timing import compare_times, fmt_ms  # noqa: E402

import gplvm_ik  # noqa: E402
from gplvm_ik import datasets, evaluation  # noqa: E402
from gplvm_ik.batch import solve_clips  # noqa: E402

try:
    import GPy  # noqa: F401
    HAVE_GPY = True
except Exception:  # an optional bench extra
    HAVE_GPY = False
try:
    import distributed  # noqa: F401
    HAVE_DASK = True
except Exception:
    HAVE_DASK = False


def gemm_rate(n=2000):
    """Peak dgemm GFLOP/s (2 n^3 flops): numpy's, and the linked OpenBLAS's via ctypes."""
    rng = np.random.default_rng(0)
    A, B = np.asfortranarray(rng.random((n, n))), np.asfortranarray(rng.random((n, n)))
    rates = {"numpy": 2 * n ** 3 / compare_times({"g": lambda: A @ B}, rounds=2)["g"] / 1e9}
    path = ctypes.util.find_library("openblas")
    if path:
        lib = ctypes.CDLL(path)
        lib.cblas_dgemm.argtypes = [ctypes.c_int] * 6 + [ctypes.c_double, ctypes.c_void_p, ctypes.c_int,
                                                         ctypes.c_void_p, ctypes.c_int, ctypes.c_double,
                                                         ctypes.c_void_p, ctypes.c_int]
        C = np.zeros((n, n), order="F")

        def call():
            lib.cblas_dgemm(102, 111, 111, n, n, n, 1.0, A.ctypes.data, n, B.ctypes.data, n, 0.0, C.ctypes.data, n)
        rates["openblas"] = 2 * n ** 3 / compare_times({"g": call}, rounds=2)["g"] / 1e9
    return rates


def shape_rate(N, M):
    rng = np.random.default_rng(1)
    S, V = rng.random((M, M)), np.asfortranarray(rng.random((M, N)))
    return 2 * M * M * N / compare_times({"g": lambda: S @ V}, rounds=2)["g"] / 1e9


def problem(N, M, D=40, seed=0):
    rng = np.random.default_rng(seed)
    t = rng.uniform(size=N)
    basis = np.column_stack([np.cos(3 * t), np.sin(3 * t), t, t ** 2])
    Y = np.asfortranarray(basis @ rng.normal(size=(4, D)) + 0.05 * rng.normal(size=(N, D)))
    X = np.asfortranarray(rng.normal(size=(N, 2)))
    Z = np.asfortranarray(X[rng.choice(N, M, replace=False)] + 0.01 * rng.normal(size=(M, 2)))
    return Y, X, Z, 1.0 / Y.std(axis=0)


def objective_table(sizes, peak_gflops):
    print(f"\n1. Sparse objective + gradient, D = 40, q = 2 (median ms); floor = (N M^2 + N M D) multiply-adds at "
          f"{peak_gflops:.0f} GFLOP/s")
    header = (f"{'N':>6} {'M':>4} {'approx':>6} {'ours':>9} {'GPy':>10} {'GPy/ours':>9} {'floor':>8} "
              f"{'ours/floor':>10} {'shape GF/s':>10}")
    print(header)
    print("-" * len(header))
    rows = []
    for N, M, approximations in sizes:
        Y, X, Z, w = problem(N, M)
        fns = {a: (lambda a=a: gplvm_ik.sgplvm_objective(Y, X, 1.0, 100.0, 1.0, w, Z=Z, approximation=a))
               for a in approximations}
        if HAVE_GPY:
            k = GPy.kern.RBF(2) + GPy.kern.White(2)
            m = GPy.models.SparseGPLVM(np.asarray(Y), 2, kernel=k, num_inducing=M)
            x = m.optimizer_array.copy()
            fns["gpy"] = lambda: m._objective_grads(x)
        big = N * M * M > 4e8
        t = compare_times(fns, rounds=2 if big else 3, block_seconds=0.5 if big else 0.3)
        floor = 2 * (N * M * M + N * M * 40) / (peak_gflops * 1e9)
        rate = shape_rate(N, M)
        for a in approximations:
            gpy = t.get("gpy", float("nan"))
            rows.append(dict(N=N, M=M, approximation=a, ours_ms=t[a] * 1e3, gpy_ms=gpy * 1e3, floor_ms=floor * 1e3,
                             shape_gemm_gflops=rate))
            print(f"{N:6d} {M:4d} {a:>6} {fmt_ms(t[a])} {fmt_ms(gpy):>10} {gpy / t[a]:9.1f} {floor * 1e3:8.2f} "
                  f"{t[a] / floor:10.1f} {rate:10.0f}")
    print("GPy/ours: how many times faster we are than GPy's SparseGPLVM on the same N, M, D.\n"
          "ours/floor: our time over the floor; 'shape GF/s' is what one [M, M] x [M, N] gemm reaches here "
          "(the objective needs two such products' worth of work and four N M D ones).")
    return rows


def fit_20k(quick):
    n_trials = 100 if quick else 500
    t0 = time.perf_counter()
    data = datasets.synthetic_catches(n_trials=n_trials, seed=0)
    t_data = time.perf_counter() - t0
    t0 = time.perf_counter()
    model = gplvm_ik.ScaledGPLVM(2, inducing=200).fit(data.poses, max_iters=100, seed=0, progress=False)
    t_fit = time.perf_counter() - t0
    N = len(data.poses.Y)
    print(f"\n2. A 100-iteration SCG fit, N = {N} synthetic frames ({n_trials} catches, made in {t_data:.1f} s), "
          f"M = 200, VFE: {t_fit:.1f} s ({model.fit_evaluations} objective evaluations, "
          f"{t_fit / max(model.fit_evaluations, 1) * 1e3:.0f} ms each); goal: under 120 s")
    return model, dict(N=N, trials=n_trials, data_seconds=t_data, fit_seconds=t_fit,
                       evaluations=model.fit_evaluations)


def ik_table(sparse):
    held = datasets.synthetic_catches(n_trials=10, seed=4321)
    dense_data = datasets.synthetic_catches(n_trials=12, seed=0).poses
    idx = np.linspace(0, len(dense_data.Y) - 1, 500).round().astype(int)
    dense = gplvm_ik.ScaledGPLVM(2).fit(dense_data.Y[idx], max_iters=300, seed=0, progress=False)
    print(f"\n3. IK on 10 held-out synthetic catches ({len(held.poses.Y)} frames), default solver, warm-started")
    print(f"{'model':>24} {'median ms':>10} {'p99 ms':>8} {'max ms':>8} {'pose err deg':>13}")
    rows = {}
    for name, model in [(f"dense, N = {len(dense.X)}", dense), (f"sparse, N = {len(sparse.X)}, M = 200", sparse)]:
        solver = gplvm_ik.IKSolver(model, held.skeleton)
        ms, err = [], []
        for a, b in held.trials:
            trial = held.poses.Y[a:b]
            solver.solve_trajectory(held.skeleton.effector_positions(trial[:3]))  # warm caches
            r = solver.solve_trajectory(held.skeleton.effector_positions(trial))
            ms.append(r.ms_per_frame)
            err.append(evaluation.pose_errors_deg(held.skeleton, r.Y, trial))
        ms, err = np.concatenate(ms), np.concatenate(err)
        rows[name] = dict(median_ms=float(np.median(ms)), p99_ms=float(np.percentile(ms, 99)),
                          max_ms=float(ms.max()), pose_err_deg=float(err.mean()))
        print(f"{name:>24} {np.median(ms):10.3f} {np.percentile(ms, 99):8.3f} {ms.max():8.3f} {err.mean():13.2f}")
    (d_name, d), (s_name, s) = rows.items()
    print(f"sparse / dense median: {s['median_ms'] / d['median_ms']:.2f} (goal: <= 1)")
    return dense, rows


def batch_table(model):
    held = datasets.synthetic_catches(n_trials=64, seed=99)
    clips = [held.skeleton.effector_positions(held.poses.Y[a:b]) for a, b in held.trials]
    frames = sum(len(c) for c in clips)
    print(f"\n4. Batch IK of {len(clips)} held-out clips ({frames} frames), dense model N = {len(model.X)}")
    t0 = time.perf_counter()
    solver = gplvm_ik.IKSolver(model, held.skeleton)
    serial = [solver.solve_trajectory(c) for c in clips]
    runs = {"one thread": time.perf_counter() - t0}
    t0 = time.perf_counter()
    local = solve_clips(model, held.skeleton, clips)
    runs["local threads"] = time.perf_counter() - t0
    same = {"local threads": all(np.array_equal(a.Y, b.Y) for a, b in zip(local, serial))}
    if HAVE_DASK:
        from distributed import Client, LocalCluster
        for workers in (1, 2):
            with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None) as cl, \
                    Client(cl) as client:
                solve_clips(model, held.skeleton, clips[:2], client=client)  # start-up and the scatter, not timed
                t0 = time.perf_counter()
                out = solve_clips(model, held.skeleton, clips, client=client)
                name = f"dask, {workers} worker{'s' if workers > 1 else ''}"
                runs[name] = time.perf_counter() - t0
                same[name] = all(np.array_equal(a.Y, b.Y) for a, b in zip(out, serial))
    else:
        print("(dask.distributed not installed: pip install gplvm_ik[distributed] for the cluster rows)")
    base = runs["one thread"]
    print(f"{'run':>16} {'seconds':>8} {'clips/s':>8} {'frames/s':>9} {'speed-up':>9} {'= serial':>9}")
    rows = {}
    for name, sec in runs.items():
        rows[name] = dict(seconds=sec, clips_per_s=len(clips) / sec, frames_per_s=frames / sec,
                          same_as_serial=same.get(name, True))
        print(f"{name:>16} {sec:8.2f} {len(clips) / sec:8.1f} {frames / sec:9.0f} {base / sec:9.2f} "
              f"{str(same.get(name, True)):>9}")
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="smaller sizes, a 4,500-frame fit")
    ap.add_argument("--json", default=str(pathlib.Path(__file__).parent / "results" / "sparse.json"))
    args = ap.parse_args()
    print(f"gplvm_ik {gplvm_ik.__version__} sparse benchmark on {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} cores{'' if HAVE_GPY else '; GPy not installed (pip install GPy)'}")
    rates = gemm_rate()
    peak = max(rates.values())
    print("peak dgemm GFLOP/s: " + ", ".join(f"{k} {v:.0f}" for k, v in rates.items()))
    sizes = [(2000, 100, ["vfe"]), (5000, 100, ["vfe", "dtc", "fitc"]), (5000, 200, ["vfe"])]
    if not args.quick:
        sizes.append((20000, 200, ["vfe"]))
    out = {"gemm_gflops": rates, "objective": objective_table(sizes, peak)}
    sparse, out["fit"] = fit_20k(args.quick)
    dense, out["ik"] = ik_table(sparse)
    out["batch"] = batch_table(dense)
    path = pathlib.Path(args.json)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(out, indent=2) + "\n")
    print(f"\nwrote {path}")


if __name__ == "__main__":
    main()
