"""Benchmark: per-frame latency of warm-started IK along a hand trajectory.

At N = 250, 500 and 1000 training frames (real CMU trials on the Character
Creator rig, D = 47, when ../shared is present; else the synthetic catches,
D = 27), a 50-frame hand path of a training trial is solved frame by frame,
each frame warm-started from the previous answer, by:
  ours (paper)   gplvm_ik.IKSolver with restarts=0: SLSQP in C++ (the paper's method)
  ours (default) gplvm_ik.IKSolver with its default restarts
  scipy          scipy.optimize.minimize(method="SLSQP") over a numpy L_IK with
                 analytic gradients, the same variables, tolerances and warm starts
It prints median and p95 ms per frame, objective evaluations per frame, and
where the time goes (one L_IK + gradient evaluation versus the rest).

Usage: python bench/bench_ik.py [--sizes 250 500 1000] [--frames 50]
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys
import time

import numpy as np
from scipy.optimize import minimize

import gplvm_ik
from gplvm_ik import datasets

SHARED = pathlib.Path(__file__).resolve().parents[1].parent / "shared" / "data" / "cmu"


def training_data():
    files = sorted(SHARED.glob("0*.bvh")) if SHARED.is_dir() else []
    if files:
        data = gplvm_ik.PoseData.concatenate([gplvm_ik.load_bvh(f).to_features() for f in files])
        return data, "CMU trials on the Character Creator rig"
    d = datasets.synthetic_catches(n_trials=40, seed=0)
    return d.poses, "synthetic catches"


class NumpyIK:
    """The same problem as IKSolver(restarts=0), in numpy for scipy's SLSQP."""

    def __init__(self, model, skeleton, solver):
        m = model
        self.act = np.asarray(m.core.active_columns)
        self.X, self.alpha, self.gamma = m.X, m.alpha, m.gamma
        self.kxx = m.alpha + 1 / m.beta
        Kfull = np.exp(-0.5 * m.gamma * ((m.X[:, None] - m.X[None]) ** 2).sum(-1)) * m.alpha + np.eye(len(m.X)) / m.beta
        self.Kinv = np.linalg.inv(Kfull)
        Yc = m.Y - m.mean
        self.A = (self.Kinv @ Yc)[:, self.act]
        self.mu, self.w = m.mean[self.act], m.w[self.act]
        self.mean_full, self.w_full = m.mean, m.w
        self.c = 1 / m.beta
        self.rx = np.sqrt(m.gamma)
        self.q = m.X.shape[1]
        self.skel = skeleton
        self.core = skeleton.core
        self.e = skeleton.core.effector_index("right_hand")
        self.evals = 0

    def y_full(self, z):
        y = self.mean_full.copy()
        y[self.act] = self.mu + z[self.q:] / self.w
        return y

    def fun(self, z):
        self.evals += 1
        x = z[:self.q] / self.rx
        y = self.mu + z[self.q:] / self.w
        diff = x - self.X
        k = self.alpha * np.exp(-0.5 * self.gamma * np.sum(diff ** 2, 1))
        v = self.Kinv @ k
        s2 = max(self.kxx - k @ v, 1e-12 * self.kxx)
        f = self.mu + self.A.T @ k
        d = y - f
        r = self.w ** 2 * d
        s = d @ r
        Da = len(d)
        L = s / (2 * s2) + Da / 2 * np.log(s2) + x @ x / 2
        gy = r / s2
        dL = -s / (2 * s2 ** 2) + Da / (2 * s2)
        Ar = self.A @ r
        dfx_r = -self.gamma * ((k * Ar) @ diff)  # (df/dx)^T r, dk_i/dx = -gamma k_i (x - x_i)
        ds2 = 2 * self.gamma * ((k * v) @ diff)  # d sigma^2 / dx = -2 (K^-1 k)^T dk/dx
        gx = -dfx_r / s2 + dL * ds2 + x
        grad = np.concatenate([gx / self.rx, gy / self.w]) * self.c
        return L * self.c, grad

    def con(self, z, target):
        return self.skel.effector_positions(self.y_full(z)) - target

    def con_jac(self, z, target=None):
        J = self.skel.effector_jacobian(self.y_full(z))
        return np.hstack([np.zeros((3, self.q)), J[:, self.act] / self.w])

    def solve_trajectory(self, targets, x0, y0):
        z = np.concatenate([x0 * self.rx, (y0[self.act] - self.mu) * self.w])
        times, evals, errs = [], [], []
        for t in targets:
            self.evals = 0
            t0 = time.perf_counter()
            res = minimize(self.fun, z, jac=True, method="SLSQP",
                           constraints=[dict(type="eq", fun=self.con, jac=self.con_jac, args=(t,))],
                           options=dict(maxiter=300, ftol=1e-9))
            times.append(time.perf_counter() - t0)
            evals.append(self.evals)
            z = res.x
            errs.append(np.linalg.norm(self.con(z, t)))
        return np.array(times) * 1e3, np.array(evals), np.array(errs)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[250, 500, 1000])
    ap.add_argument("--frames", type=int, default=50)
    ap.add_argument("--json", default=str(pathlib.Path(__file__).parent / "results" / "ik.json"))
    args = ap.parse_args()
    data, what = training_data()
    print(f"IK benchmark on {what}: D = {data.Y.shape[1]}, {args.frames}-frame hand path of a training trial, "
          "warm-started; ms per frame")
    print(f"{'N':>6} | {'paper med':>9} {'p95':>7} {'evals':>6} | {'default med':>11} {'p95':>7} {'evals':>6} | "
          f"{'scipy med':>9} {'p95':>7} {'evals':>6} | {'scipy/paper':>11} | {'L_IK eval':>9}")
    rows = []
    for N in args.sizes:
        idx = np.linspace(0, len(data.Y) - 1, min(N, len(data.Y))).round().astype(int)
        Y = data.Y[idx]
        t0 = time.perf_counter()
        model = gplvm_ik.ScaledGPLVM(2).fit(Y, max_iters=100, progress=False)
        train_s = time.perf_counter() - t0
        start = len(Y) // 3
        targets = data.skeleton.effector_positions(Y[start:start + args.frames])
        paper = gplvm_ik.IKSolver(model, data.skeleton, restarts=0)
        default = gplvm_ik.IKSolver(model, data.skeleton)
        x0, y0 = model.X[start], Y[start]
        rp = paper.solve_trajectory(targets, x0=x0, y0=y0)
        rp = paper.solve_trajectory(targets, x0=x0, y0=y0)  # second run: warm caches
        rd = default.solve_trajectory(targets, x0=x0, y0=y0)
        ref = NumpyIK(model, data.skeleton, paper)
        z = np.concatenate([x0 * ref.rx, (y0[ref.act] - ref.mu) * ref.w]) + 0.01
        from scipy.optimize import check_grad
        assert check_grad(lambda v: ref.fun(v)[0], lambda v: ref.fun(v)[1], z) < 1e-4 * np.linalg.norm(ref.fun(z)[1]) + 1e-6
        ms, evals, errs = ref.solve_trajectory(targets, x0, y0)
        # One L_IK + gradient evaluation from Python, to split the time.
        n_rep = 200
        t1 = time.perf_counter()
        for _ in range(n_rep):
            gplvm_ik.pose_objective(model, x0, y0)
        eval_us = (time.perf_counter() - t1) / n_rep * 1e6
        row = dict(N=len(Y), train_seconds=train_s,
                   paper_ms=dict(median=float(np.median(rp.ms_per_frame)), p95=float(np.percentile(rp.ms_per_frame, 95)),
                                 evals=float(np.median(rp.iterations)), max_err=float(rp.errors.max())),
                   default_ms=dict(median=float(np.median(rd.ms_per_frame)), p95=float(np.percentile(rd.ms_per_frame, 95)),
                                   evals=float(np.median(rd.iterations)), max_err=float(rd.errors.max())),
                   scipy_ms=dict(median=float(np.median(ms)), p95=float(np.percentile(ms, 95)),
                                 evals=float(np.median(evals)), max_err=float(errs.max())),
                   eval_us_from_python=eval_us)
        rows.append(row)
        p, d, s = row["paper_ms"], row["default_ms"], row["scipy_ms"]
        print(f"{len(Y):6d} | {p['median']:9.3f} {p['p95']:7.3f} {p['evals']:6.0f} | {d['median']:11.3f} "
              f"{d['p95']:7.3f} {d['evals']:6.0f} | {s['median']:9.3f} {s['p95']:7.3f} {s['evals']:6.0f} | "
              f"{s['median'] / p['median']:11.1f} | {eval_us:7.1f}us")
        print(f"       where the time goes (paper): {p['evals']:.0f} evaluations x ~{eval_us:.0f} us "
              f"(L_IK+gradient, one N^2 K^-1 k product; from Python, so an upper bound) of "
              f"{p['median'] * 1e3:.0f} us; the rest is SLSQP's own work and the FK constraint. "
              f"Max hand error: paper {p['max_err']:.2g}, default {d['max_err']:.2g}, scipy {s['max_err']:.2g}")
    pathlib.Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    with open(args.json, "w") as f:
        json.dump(rows, f, indent=2)


if __name__ == "__main__":
    sys.exit(main())
