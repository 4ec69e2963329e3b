"""Benchmark: per-frame latency of warm-started IK along a hand trajectory.

At N = 250, 500 and 1000 training frames (real CMU trials on the Character
Creator rig, D = 47, when ../shared is present; else the synthetic catches,
D = 27), a 50-frame hand path of a training trial is solved frame by frame,
each frame warm-started from the previous answer, by:
  joint          IKSolver(formulation="joint", restarts=0): SLSQP in C++ over (x, y) with
                 the hand as an equality constraint (method.md section 4 as written)
  reduced        IKSolver(restarts=0): SLSQP over x, the pose the exact minimiser over y
  default        IKSolver(): reduced, plus 2 restarts from nearby training poses
  scipy          scipy.optimize.minimize(method="SLSQP") over a numpy L_IK with analytic
                 gradients: the joint problem, same variables, tolerances and warm starts
  +restarts      scipy as above, also started from the default's 2 seeds (the training
                 poses whose hands lie nearest the target, the same skip rule), best kept:
                 the default's work, for a like-for-like ratio
It prints median and p95 ms per frame, objective evaluations per frame, the
speed-ups over scipy (scipy/reduced: one start each; scipy+restarts/default:
three starts each), and where the time goes: the share of each frame spent
in the GP (k(x), K^-1 k, f, sigma^2, L_IK's gradient), in the kinematics (FK,
Jacobians, the reduced formulation's Gauss-Newton pose projection) and in
SLSQP's own work, with Gauss-Newton iterations per frame.

Then the tail on paths the model never saw (the second half of the CMU
catch trial when training on its first half; a Character Creator trial left
out of training, N = 500 of the others): median, p95, p99 and max ms per
frame of the default, of the default with a budget max_ms = 2x its own
median (status "deadline" where the budget cut a frame short), of paper mode
(restarts=0) and of scipy (one start, and with the default's restarts), with
each one's mean pose error and largest hand error. Our default and paper
mode solve each path 5 times (the same answers): each frame's time is its
median over the runs (a frame preempted by another process on a shared
machine is not the solver's tail), and the first run's tail is printed too.

Usage: python bench/bench_ik.py [--sizes 250 500 1000] [--frames 50] [--no-unseen]
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import sys
import time

# One core for everything (the goals are per core): BLAS threads left
# spinning by training would otherwise compete with numpy's own, which made
# scipy look 16x slower at N = 1000 than it is. Set before numpy loads BLAS.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
from scipy.optimize import minimize  # noqa: E402

import gplvm_ik  # noqa: E402
from gplvm_ik import datasets  # noqa: E402

SHARED = pathlib.Path(__file__).resolve().parents[1].parent / "shared" / "data" / "cmu"
REPEATS = 5  # runs of each unseen path by our solvers (per-frame median time)


def training_data():
    files = sorted(SHARED.glob("0*.bvh")) if SHARED.is_dir() else []
    if files:
        data = gplvm_ik.PoseData.concatenate([gplvm_ik.load_bvh(f).to_features(25.0) for f in files])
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
        self.Y = m.Y
        self.train_hands = skeleton.effector_positions(m.Y)
        self.scale = solver.scale
        self.evals = 0
        self.fun_s = self.con_s = 0.0

    def y_full(self, z):
        y = self.mean_full.copy()
        y[self.act] = self.mu + z[self.q:] / self.w
        return y

    def fun(self, z):
        t0 = time.perf_counter()
        try:
            return self._fun(z)
        finally:
            self.fun_s += time.perf_counter() - t0

    def _fun(self, z):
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
        t0 = time.perf_counter()
        out = self.skel.effector_positions(self.y_full(z)) - target
        self.con_s += time.perf_counter() - t0
        return out

    def con_jac(self, z, target=None):
        t0 = time.perf_counter()
        J = self.skel.effector_jacobian(self.y_full(z))
        out = np.hstack([np.zeros((3, self.q)), J[:, self.act] / self.w])
        self.con_s += time.perf_counter() - t0
        return out

    def z_of(self, x, y):
        return np.concatenate([x * self.rx, (y[self.act] - self.mu) * self.w])

    def solve_one(self, z, target):
        res = minimize(self.fun, z, jac=True, method="SLSQP",
                       constraints=[dict(type="eq", fun=self.con, jac=self.con_jac, args=(target,))],
                       options=dict(maxiter=300, ftol=1e-9))
        return res.x, float(res.fun), float(np.linalg.norm(self.con(res.x, target)))

    def solve_trajectory(self, targets, x0, y0, restarts=0):
        """Frame by frame from the previous answer; with restarts, also from
        the training poses whose hands lie nearest the target (skipping
        seeds within one kernel length of the answer so far), keeping the
        best answer, goals met first: IKSolver's rule, so that the default
        solver can be compared on the same work."""
        z = self.z_of(x0, y0)
        tol = 1e-5 * self.scale
        times, evals, errs, fun_ms, con_ms = [], [], [], [], []
        for t in targets:
            self.evals = 0
            self.fun_s = self.con_s = 0.0
            t0 = time.perf_counter()
            best = self.solve_one(z, t)
            if restarts:
                d = ((self.train_hands - t) ** 2).sum(1)
                for i in np.argsort(d, kind="stable")[:restarts]:
                    if self.gamma * np.sum((self.X[i] - best[0][:self.q] / self.rx) ** 2) < 1.0:
                        continue
                    r = self.solve_one(self.z_of(self.X[i], self.Y[i]), t)
                    def key(a):
                        return (True, -a[1]) if a[2] <= tol else (False, -a[2])
                    if key(r) > key(best):
                        best = r
            times.append(time.perf_counter() - t0)
            evals.append(self.evals)
            fun_ms.append(self.fun_s * 1e3)
            con_ms.append(self.con_s * 1e3)
            z = best[0]
            errs.append(best[2])
        return np.array(times) * 1e3, np.array(evals), np.array(errs), np.array(fun_ms), np.array(con_ms)


def unseen_paths():
    """(label, training PoseData, held-out PoseData) for the tail benchmark."""
    out = []
    catch = SHARED / "143_20_30fps.bvh"
    if catch.is_file():
        d = gplvm_ik.load_bvh(catch).to_features(25.0)
        half = len(d.Y) // 2
        out.append(("CMU catch 143_20, second half (trained on the first)",
                    gplvm_ik.PoseData(Y=d.Y[:half], skeleton=d.skeleton, fps=d.fps, trials=[(0, half)], rig=d.rig),
                    gplvm_ik.PoseData(Y=d.Y[half:], skeleton=d.skeleton, fps=d.fps, trials=[(0, len(d.Y) - half)],
                                      rig=d.rig)))
    files = sorted(SHARED.glob("0*.bvh")) if SHARED.is_dir() else []
    if len(files) >= 2:
        held = SHARED / "006_14.bvh"
        train = gplvm_ik.PoseData.concatenate([gplvm_ik.load_bvh(f).to_features(25.0) for f in files if f != held])
        idx = np.linspace(0, len(train.Y) - 1, min(500, len(train.Y))).round().astype(int)
        starts = sorted({int(np.searchsorted(idx, a)) for a, _ in train.trials})
        seqs = [(s, e) for s, e in zip(starts, starts[1:] + [len(idx)]) if e > s]
        train = gplvm_ik.PoseData(Y=train.Y[idx], skeleton=train.skeleton, fps=train.fps, trials=seqs, rig=train.rig)
        out.append(("CC rig 006_14 (shot), left out of training, N = 500", train,
                    gplvm_ik.load_bvh(held).to_features(25.0)))
    if not out:
        d = datasets.synthetic_catches(n_trials=12, seed=0)
        a = d.trials[-1][0]
        out.append(("synthetic catch, held out", gplvm_ik.PoseData(
            Y=d.poses.Y[:a], skeleton=d.skeleton, fps=d.poses.fps, trials=d.trials[:-1]), d.poses.trial(11)))
    return out


def repeated(solver, targets, runs=REPEATS):
    """The path solved ``runs`` times (the same answers each time): the
    first run's result with each frame's median time over the runs, and the
    first run's times as ``single_ms``. A frame preempted by another process
    on this shared machine then does not pass for the solver's own tail."""
    rs = [solver.solve_trajectory(targets) for _ in range(runs)]
    for r in rs[1:]:
        assert np.array_equal(r.Y, rs[0].Y), "a repeated run gave other answers"
    out = rs[0]
    out.single_ms = out.ms_per_frame
    out.ms_per_frame = np.median([r.ms_per_frame for r in rs], axis=0)
    return out


def tail(ms):
    return dict(median=float(np.median(ms)), p95=float(np.percentile(ms, 95)), p99=float(np.percentile(ms, 99)),
                max=float(np.max(ms)))


def bench_unseen():
    from gplvm_ik.evaluation import pose_errors_deg
    print()
    print("Unseen paths: ms per frame (median / p95 / p99 / max, and p99 and max over the median), mean pose error, "
          "largest hand error (file units)")
    rows = []
    for label, train, test in unseen_paths():
        model = gplvm_ik.ScaledGPLVM(2).fit(train, max_iters=300, progress=False, seed=0)
        sk = test.skeleton
        targets = sk.effector_positions(test.Y)
        default = gplvm_ik.IKSolver(model, sk)
        default.solve_trajectory(targets[:5])  # warm caches
        results = {"default": repeated(default, targets)}
        budget = 2 * float(np.median(results["default"].ms_per_frame))
        results[f"default, max_ms={budget:.2f}"] = gplvm_ik.IKSolver(model, sk, max_ms=budget).solve_trajectory(targets)
        results["paper (restarts=0)"] = repeated(gplvm_ik.IKSolver(model, sk, restarts=0), targets)
        x0, y0 = default.start()
        ref = NumpyIK(model, sk, default)
        print(f"  {label}: N = {len(train.Y)}, {len(targets)} frames")
        lines = []
        for name, r in results.items():
            lines.append((name, r.ms_per_frame, r.Y, r.errors, r.statuses))
        for name, restarts in (("scipy SLSQP, one start", 0), ("scipy SLSQP + the default's restarts", 2)):
            ms, evals, errs, _, _ = ref.solve_trajectory(targets, x0, y0, restarts=restarts)
            lines.append((name, ms, None, errs, None))
        row = {"path": label, "N": len(train.Y), "frames": len(targets), "budget_ms": budget, "solvers": {}}
        for name, ms, Y, errs, statuses in lines:
            s = tail(ms)
            pose = float(np.mean(pose_errors_deg(sk, Y, test.Y))) if Y is not None else float("nan")
            deadline = statuses.count("deadline") if statuses else 0
            row["solvers"][name] = {**s, "pose_err_deg": pose, "max_hand_err": float(np.max(errs)),
                                    "deadline_frames": deadline}
            single = getattr(results.get(name), "single_ms", None)
            if single is not None:
                row["solvers"][name]["single_run"] = tail(single)
            note = f", {deadline} frames cut by the budget" if deadline else ""
            shown = f"{pose:6.2f} deg" if Y is not None else "     - (poses not kept)"
            print(f"    {name:38s} {s['median']:7.3f} {s['p95']:7.3f} {s['p99']:7.3f} {s['max']:7.3f}  "
                  f"(p99 {s['p99'] / s['median']:.1f}x, max {s['max'] / s['median']:.1f}x)  pose "
                  f"{shown}  hand {np.max(errs):.1g}{note}")
        for name in ("default", "paper (restarts=0)"):
            one = row["solvers"][name]["single_run"]
            print(f"    {name + ', one run':38s} {one['median']:7.3f} {one['p95']:7.3f} {one['p99']:7.3f} "
                  f"{one['max']:7.3f}  (p99 {one['p99'] / one['median']:.1f}x, max {one['max'] / one['median']:.1f}x)")
        d, sx = row["solvers"]["default"], row["solvers"]["scipy SLSQP + the default's restarts"]
        print(f"    like for like (three starts each): scipy/default {sx['median'] / d['median']:.1f}x median, "
              f"{sx['max'] / d['max']:.1f}x max")
        rows.append(row)
    return rows


def summary(ms, evals, errors, model_ms, kinematics_ms, projection_iterations=None):
    """Median and p95 ms per frame, median evaluations (and Gauss-Newton
    iterations), largest hand error, and the median share of a frame spent
    in the GP and in the kinematics."""
    out = dict(median=float(np.median(ms)), p95=float(np.percentile(ms, 95)), evals=float(np.median(evals)),
               max_err=float(np.max(errors)), model_share=float(np.median(model_ms / ms)),
               kinematics_share=float(np.median(kinematics_ms / ms)))
    if projection_iterations is not None:
        out["projection_iterations"] = float(np.median(projection_iterations))
    return out


def of(r):
    return summary(r.ms_per_frame, r.iterations, r.errors, r.model_ms, r.kinematics_ms, r.projection_iterations)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[250, 500, 1000])
    ap.add_argument("--frames", type=int, default=50)
    ap.add_argument("--json", default=str(pathlib.Path(__file__).parent / "results" / "ik.json"))
    ap.add_argument("--no-unseen", action="store_true", help="skip the unseen-path tail benchmark")
    args = ap.parse_args()
    data, what = training_data()
    print(f"IK benchmark on {what}: D = {data.Y.shape[1]}, {args.frames}-frame hand path of a training trial, "
          "warm-started; ms per frame")
    print(f"{'N':>6} | {'joint med':>9} {'p95':>7} {'evals':>5} | {'reduced':>7} {'p95':>7} {'evals':>5} | "
          f"{'default':>7} {'p95':>7} {'evals':>5} | {'scipy med':>9} {'p95':>7} {'evals':>5} | "
          f"{'+restarts':>9} {'p95':>7} {'evals':>5} | {'scipy/reduced':>13} {'scipy+r/default':>15}")
    rows = []
    for N in args.sizes:
        idx = np.linspace(0, len(data.Y) - 1, min(N, len(data.Y))).round().astype(int)
        Y = data.Y[idx]
        t0 = time.perf_counter()
        model = gplvm_ik.ScaledGPLVM(2).fit(Y, max_iters=100, progress=False)
        train_s = time.perf_counter() - t0
        start = len(Y) // 3
        targets = data.skeleton.effector_positions(Y[start:start + args.frames])
        paper = gplvm_ik.IKSolver(model, data.skeleton, restarts=0, formulation="joint")
        reduced = gplvm_ik.IKSolver(model, data.skeleton, restarts=0)
        default = gplvm_ik.IKSolver(model, data.skeleton)
        x0, y0 = model.X[start], Y[start]
        rp = paper.solve_trajectory(targets, x0=x0, y0=y0)
        rp = paper.solve_trajectory(targets, x0=x0, y0=y0)  # second run: warm caches
        rr = reduced.solve_trajectory(targets, x0=x0, y0=y0)
        rd = default.solve_trajectory(targets, x0=x0, y0=y0)
        ref = NumpyIK(model, data.skeleton, paper)
        # The numpy objective is ours: same value and gradient as the C++ L_IK.
        z = np.concatenate([x0 * ref.rx, (y0[ref.act] - ref.mu) * ref.w]) + 0.01
        v_np, g_np = ref.fun(z)
        v_c, gx_c, gy_c = gplvm_ik.pose_objective(model, z[:ref.q] / ref.rx, ref.y_full(z))
        g_c = ref.c * np.concatenate([gx_c / ref.rx, gy_c[ref.act] / ref.w])
        assert abs(v_np - ref.c * v_c) <= 1e-6 * abs(v_np) + 1e-9, (v_np, ref.c * v_c)
        assert np.linalg.norm(g_np - g_c) <= 1e-5 * np.linalg.norm(g_c), (g_np, g_c)
        ms, evals, errs, fun_ms, con_ms = ref.solve_trajectory(targets, x0, y0)
        sr = ref.solve_trajectory(targets, x0, y0, restarts=default.restarts)
        row = dict(N=len(Y), train_seconds=train_s, paper_ms=of(rp), reduced_ms=of(rr), default_ms=of(rd),
                   scipy_ms=summary(ms, evals, errs, fun_ms, con_ms), scipy_restarts_ms=summary(*sr))
        rows.append(row)
        p, r, d = row["paper_ms"], row["reduced_ms"], row["default_ms"]
        s, sx = row["scipy_ms"], row["scipy_restarts_ms"]
        print(f"{len(Y):6d} | {p['median']:9.3f} {p['p95']:7.3f} {p['evals']:5.0f} | {r['median']:7.3f} "
              f"{r['p95']:7.3f} {r['evals']:5.0f} | {d['median']:7.3f} {d['p95']:7.3f} {d['evals']:5.0f} | "
              f"{s['median']:9.3f} {s['p95']:7.3f} {s['evals']:5.0f} | {sx['median']:9.3f} {sx['p95']:7.3f} "
              f"{sx['evals']:5.0f} | {s['median'] / r['median']:13.1f} {sx['median'] / d['median']:15.1f}")
        per_eval = 1e3 * float(np.median(rd.model_ms / rd.iterations))
        print(f"       where the time goes (median share of a frame: GP model / kinematics / SLSQP and the rest): "
              f"joint {p['model_share']:.0%} / {p['kinematics_share']:.0%}; reduced {r['model_share']:.0%} / "
              f"{r['kinematics_share']:.0%}; default {d['model_share']:.0%} / {d['kinematics_share']:.0%} "
              f"(one GP evaluation ~{per_eval:.1f} us: k(x), K^-1 k from the lower triangle, f, sigma^2, gradient; "
              f"{d['projection_iterations']:.0f} Gauss-Newton iterations of the pose projection per frame); "
              f"scipy {s['model_share']:.0%} in the numpy objective, {s['kinematics_share']:.0%} in the "
              f"constraints, the rest in SLSQP and Python. Max hand error (file units): joint "
              f"{p['max_err']:.2g}, reduced {r['max_err']:.2g}, default {d['max_err']:.2g}, scipy {s['max_err']:.2g}")
    unseen = [] if args.no_unseen else bench_unseen()
    pathlib.Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    with open(args.json, "w") as f:
        json.dump({"training_paths": rows, "unseen_paths": unseen}, f, indent=2)


if __name__ == "__main__":
    sys.exit(main())
