"""Benchmark: one L_GP objective-plus-gradient evaluation, and a full SCG fit.

For N = 100 .. 2000 (D = 40, q = 2) it prints, all measured in this run:
  ours      gplvm_ik.sgplvm_objective (value + every gradient, C++ core)
  floor     dpotrf + dpotri + dpotrs on a ready K (numpy's LAPACK; no kernel,
            no gradient: a lower bound any exact implementation pays)
  numpy     a straightforward dense numpy implementation of value + gradient (N <= 1000)
  GPy       GPy's GPLVM (RBF + bias + white) objective and gradients (if installed, N <= 1000)
The candidates take turns in blocks (bench/_timing.py) so machine noise hits them alike.
and our achieved GFLOP/s (N^3 + 3 N^2 D flops, method.md section 2) next to
the machine's own Cholesky GFLOP/s (dpotrf, N^3/3 flops) at the same N.
Then a 200-iteration SCG fit at N = 1000, D = 40 (ours; GPy's when installed).

Usage: python bench/bench_objective.py [--quick] [--no-gpy-fit] [--json PATH]
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import platform
import sys
import time

import numpy as np
from scipy.linalg import lapack

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from _timing import compare_times, fmt_ms  # noqa: E402

import gplvm_ik  # noqa: E402

try:
    import GPy  # noqa: F401
    HAVE_GPY = True
except Exception:  # GPy is an optional bench extra
    HAVE_GPY = False


def problem(N, D=40, q=2, seed=0):
    rng = np.random.default_rng(seed)
    t = rng.uniform(size=N)
    basis = np.column_stack([np.cos(3 * t), np.sin(3 * t), t, t ** 2])
    Y = basis @ rng.normal(size=(4, D)) + 0.05 * rng.normal(size=(N, D))
    X = np.asfortranarray(rng.normal(size=(N, q)))
    return np.asfortranarray(Y), X, 1.0, 100.0, 1.0, 1.0 / Y.std(axis=0)


def kernel(X, alpha, beta, gamma):
    sq = np.sum(X ** 2, 1)
    d2 = np.maximum(sq[:, None] + sq[None, :] - 2 * X @ X.T, 0)
    return alpha * np.exp(-0.5 * gamma * d2) + np.eye(len(X)) / beta, d2


def lapack_floor(K, Yc):
    L, info = lapack.dpotrf(K, lower=1)
    A, _ = lapack.dpotrs(L, Yc, lower=1)
    Kinv, _ = lapack.dpotri(L, lower=1)
    return A, Kinv


def numpy_objective(Y, X, alpha, beta, gamma, w):
    """value + gradient, dense numpy/LAPACK, the obvious way."""
    N, D = Y.shape
    Yc = Y - Y.mean(0)
    K, d2 = kernel(X, alpha, beta, gamma)
    L, _ = lapack.dpotrf(K, lower=1)
    A, _ = lapack.dpotrs(L, Yc, lower=1)
    Kinv, _ = lapack.dpotri(L, lower=1)
    Kinv = np.tril(Kinv) + np.tril(Kinv, -1).T
    AW = A * w
    G = 0.5 * D * Kinv - 0.5 * AW @ AW.T
    E = (K - np.eye(N) / beta) / alpha
    GE = G * E
    ya = np.sum(Yc * A, 0)
    value = (D * np.sum(np.log(np.diag(L))) + 0.5 * np.sum(w ** 2 * ya) + 0.5 * np.sum(X ** 2)
             + np.log(alpha * beta * gamma) - N * np.sum(np.log(w)))
    gX = -2 * alpha * gamma * (GE.sum(1)[:, None] * X - GE @ X) + X
    return value, dict(X=gX, alpha=GE.sum() + 1 / alpha,
                       gamma=-alpha / 2 * np.sum(GE * d2) + 1 / gamma,
                       beta=-np.trace(G) / beta ** 2 + 1 / beta, w=w * ya - N / w)


def gpy_model(Y, q=2):
    import GPy
    k = GPy.kern.RBF(q) + GPy.kern.Bias(q) + GPy.kern.White(q)
    return GPy.models.GPLVM(Y, q, kernel=k)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="N up to 1000, no fit comparison")
    ap.add_argument("--no-gpy-fit", action="store_true", help="skip GPy's 200-iteration SCG fit (~90 s)")
    ap.add_argument("--json", default=str(pathlib.Path(__file__).parent / "results" / "objective.json"))
    args = ap.parse_args()

    sizes = [100, 250, 500, 1000] + ([] if args.quick else [2000])
    print(f"gplvm_ik {gplvm_ik.__version__} objective benchmark on {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} cores; D = 40, q = 2; median wall times in ms")
    header = (f"{'N':>6} {'ours':>9} {'floor':>9} {'numpy':>9} {'GPy':>9} | {'floor/ours':>10} "
              f"{'numpy/ours':>10} {'GPy/ours':>9} | {'GFLOP/s':>8} {'chol GF/s':>9} {'of chol':>7}")
    print(header)
    print("-" * len(header))
    rows = []
    for N in sizes:
        Y, X, a, b, g, w = problem(N)
        # Sanity: ours and the numpy implementation agree before being timed.
        v_ours, g_ours = gplvm_ik.sgplvm_objective(Y, X, a, b, g, w)
        v_np, g_np = numpy_objective(Y, X, a, b, g, w)
        assert abs(v_ours - v_np) <= 1e-8 * abs(v_np), (v_ours, v_np)
        assert np.allclose(g_ours["X"], g_np["X"], rtol=1e-6, atol=1e-6 * np.abs(g_np["X"]).max())
        K, _ = kernel(X, a, b, g)
        Kf, Yc = np.asfortranarray(K), np.asfortranarray(Y - Y.mean(0))
        fns = {
            "ours": lambda: gplvm_ik.sgplvm_objective(Y, X, a, b, g, w),
            "floor": lambda: lapack_floor(Kf, Yc),
            "chol": lambda: lapack.dpotrf(Kf, lower=1),
        }
        if N <= 1000:
            fns["numpy"] = lambda: numpy_objective(Y, X, a, b, g, w)
        if HAVE_GPY and N <= 1000:
            m = gpy_model(Y)
            x = m.optimizer_array.copy()
            fns["gpy"] = lambda: m._objective_grads(x)
        t = compare_times(fns)
        t_ours, t_floor, t_chol = t["ours"], t["floor"], t["chol"]
        t_numpy, t_gpy = t.get("numpy", float("nan")), t.get("gpy", float("nan"))
        flops = N ** 3 + 3 * N ** 2 * 40
        gflops, chol_gflops = flops / t_ours / 1e9, N ** 3 / 3 / t_chol / 1e9
        rows.append(dict(N=N, ours_ms=t_ours * 1e3, floor_ms=t_floor * 1e3, numpy_ms=t_numpy * 1e3,
                         gpy_ms=t_gpy * 1e3, gflops=gflops, cholesky_gflops=chol_gflops))
        print(f"{N:6d} {fmt_ms(t_ours)} {fmt_ms(t_floor)} {fmt_ms(t_numpy)} {fmt_ms(t_gpy)} | "
              f"{t_floor / t_ours:10.2f} {t_numpy / t_ours:10.2f} {t_gpy / t_ours:9.1f} | "
              f"{gflops:8.1f} {chol_gflops:9.1f} {gflops / chol_gflops:7.2f}")
    print("floor/ours > 1: faster than three bare LAPACK calls on a ready K while also building K "
          "and every gradient.")

    fit = {}
    if not args.quick:
        Y, *_ = problem(1000, seed=1)
        print("\nfull SCG fit, N = 1000, D = 40, q = 2, 200 iterations:")
        t0 = time.perf_counter()
        model = gplvm_ik.ScaledGPLVM(2).fit(Y, max_iters=200, gtol=0, xtol=0, ftol=0, progress=False)
        t_fit = time.perf_counter() - t0
        fit = dict(ours_s=t_fit, iterations=model.fit_iterations, evaluations=model.fit_evaluations)
        print(f"  ours: {t_fit:7.2f} s ({model.fit_iterations} iterations, {model.fit_evaluations} "
              f"evaluations, final L_GP {model.objective():.6g})")
        if HAVE_GPY and not args.no_gpy_fit:
            m = gpy_model(Y)
            t0 = time.perf_counter()
            m.optimize("scg", max_iters=200, messages=False)
            t_gpy = time.perf_counter() - t0
            fit.update(gpy_s=t_gpy)
            print(f"  GPy:  {t_gpy:7.2f} s  -> ours is {t_gpy / t_fit:.1f}x faster")
    pathlib.Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    with open(args.json, "w") as f:
        json.dump(dict(objective=rows, fit=fit, gpy=HAVE_GPY), f, indent=2)
    print(f"\nresults written to {args.json}")


if __name__ == "__main__":
    main()
