"""The ``gplvm-ik`` command (also ``python -m gplvm_ik``)."""

from __future__ import annotations

import argparse
import pathlib
import sys
import time

import numpy as np

from gplvm_ik.model import ScaledGPLVM


class CommandError(Exception):
    """A problem with the command line or its inputs: one line, exit 2."""


def _generated_poses(n_trials: int = 6, frames: int = 40, seed: int = 0):
    """A small generated pose set: each trial sweeps a smooth 1-D family of
    poses (a 270-degree arc with harmonics in 8 feature dimensions) at its own
    speed and offset, plus sensor noise. Returns (Y, trial ranges, phase)."""
    rng = np.random.default_rng(seed)
    Ys, phases, ranges, start = [], [], [], 0
    for _ in range(n_trials):
        t = np.clip(np.linspace(0, 1, frames) ** rng.uniform(0.7, 1.4), 0, 1)
        a = 1.5 * np.pi * t
        Y = np.column_stack([np.cos(a), np.sin(a), 0.3 * np.cos(2 * a), 0.3 * np.sin(2 * a),
                             0.2 * np.sin(3 * a), 0.5 * t, 0.1 * np.cos(4 * a), 0.2 * t ** 2])
        Y += rng.normal(scale=0.01, size=Y.shape) + rng.normal(scale=0.02, size=(1, Y.shape[1]))
        Ys.append(Y)
        phases.append(t)
        ranges.append((start, start + frames))
        start += frames
    return np.vstack(Ys), ranges, np.concatenate(phases)


def cmd_demo(args) -> int:
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    Y, trials, phase = _generated_poses(seed=args.seed)
    print(f"gplvm_ik demo: {len(trials)} generated trials, Y is {Y.shape[0]} x {Y.shape[1]}")
    t0 = time.perf_counter()
    model = ScaledGPLVM(latent_dim=args.latent_dim).fit(
        Y, max_iters=args.max_iters, seed=args.seed, progress=True)
    seconds = time.perf_counter() - t0
    mean, var = model.predict(model.X)
    rms = float(np.sqrt(np.mean((mean - Y) ** 2)))
    from scipy.stats import spearmanr

    rho = max(abs(spearmanr(model.X[:, k], phase)[0]) for k in range(model.latent_dim))
    print(f"trained in {seconds:.2f} s: {model.fit_iterations} SCG iterations "
          f"({model.fit_status}), {model.fit_evaluations} objective evaluations")
    print(f"  L_GP = {model.objective():.6g}")
    print(f"  alpha = {model.alpha:.6g}, beta = {model.beta:.6g} (noise std "
          f"{model.beta ** -0.5:.3g}), gamma = {model.gamma:.6g}")
    print(f"  w = {np.array2string(model.w, precision=3)}")
    print(f"  reconstruction RMS at the training points: {rms:.4g} "
          f"(data std {Y.std():.3g}); mean predictive variance {var.mean():.3g}")
    print(f"  best rank correlation of a latent coordinate with the motion phase: {rho:.3f}")
    path = out / "model.gplvm"
    model.save(path)
    print(f"  model saved to {path}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="gplvm-ik", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    demo = sub.add_parser("demo", help="fit a scaled GPLVM on generated poses and report it")
    demo.add_argument("--out", default="out", help="output directory (default: out/)")
    demo.add_argument("--latent-dim", type=int, default=2)
    demo.add_argument("--max-iters", type=int, default=300)
    demo.add_argument("--seed", type=int, default=0)
    demo.set_defaults(func=cmd_demo)
    return parser


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (CommandError, ValueError, OSError) as exc:
        print(f"gplvm-ik {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
