"""Figures of the paper's experiment, written to PNG files. They need
matplotlib, the ``plots`` extra: ``pip install 'gplvm_ik[plots]'``."""

from __future__ import annotations

import numpy as np

from gplvm_ik._extras import require


def _pyplot():
    """matplotlib.pyplot on the file-only Agg backend (MissingExtraError without matplotlib)."""
    require("matplotlib", "plots", "plotting").use("Agg")
    return require("matplotlib.pyplot", "plots", "plotting")


def latent_plane(X) -> np.ndarray:
    """The plane the latent figures show: the first two coordinates of
    latent points X [N, q] ([N, 2]; a zero second coordinate when q = 1)."""
    X = np.asarray(X, float)
    return X[:, :2] if X.shape[1] >= 2 else np.column_stack([X[:, 0], np.zeros(len(X))])


def latent_grid(model, n: int = 160):
    """The model's predictive variance over the latent plane: ``gx``, ``gy``
    [n, n] grid coordinates (the training points' box, padded by 15%) and
    the variance [n * n] at each (row-major, gy rising with the row); other
    latent coordinates at their training mean."""
    X = latent_plane(model.X)
    lo, hi = X.min(0), X.max(0)
    pad = 0.15 * (hi - lo) + 1e-9
    gx, gy = np.meshgrid(np.linspace(lo[0] - pad[0], hi[0] + pad[0], n),
                         np.linspace(lo[1] - pad[1], hi[1] + pad[1], n))
    grid = np.column_stack([gx.ravel(), gy.ravel()])
    if model.X.shape[1] > 2:
        grid = np.column_stack([grid, np.tile(model.X[:, 2:].mean(0), (len(grid), 1))])
    elif model.X.shape[1] == 1:
        grid = grid[:, :1]
    _, var = model.predict(grid)
    return gx, gy, np.asarray(var)


def latent_space(path, model, trials, solved=None, title="Learned latent space"):
    """The paper's Figure 1: predictive variance as the background (lighter =
    more certain), one coloured trace per trial, training points as red
    crosses; ``solved`` maps labels to solved latent paths [T, q] to overlay."""
    plt = _pyplot()
    X = latent_plane(model.X)
    gx, gy, var = latent_grid(model)
    fig, ax = plt.subplots(figsize=(7.5, 6.5))
    # Precision on a grey scale: light where the model is certain.
    ax.imshow(np.log(1.0 / var).reshape(gx.shape), origin="lower", cmap="gray",
              extent=(gx.min(), gx.max(), gy.min(), gy.max()), aspect="auto")
    colours = plt.cm.tab20(np.linspace(0, 1, max(len(trials), 2)))
    for i, (a, b) in enumerate(trials):
        ax.plot(X[a:b, 0], X[a:b, 1], "-", color=colours[i % len(colours)], lw=1.5)
    ax.plot(X[:, 0], X[:, 1], "x", color="red", ms=4, mew=1, label="training points")
    if getattr(model, "is_sparse", False) and model.Z.shape[1] >= 2:
        ax.plot(model.Z[:, 0], model.Z[:, 1], "o", mfc="none", mec="white", ms=6, mew=1.2,
                label=f"inducing points (M = {len(model.Z)})")
    for (label, trace), style in zip((solved or {}).items(), ["o-", "s-", "^-"]):
        P = np.asarray(trace)
        if P.shape[1] == 1:
            P = np.column_stack([P[:, 0], np.zeros(len(P))])
        ax.plot(P[:, 0], P[:, 1], style, ms=3, lw=1, color="yellow" if "test" in label else "cyan", label=label)
    ax.set_xlabel("x1")
    ax.set_ylabel("x2")
    ax.set_title(title + " (background: log precision, lighter = more certain)")
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def ik_result(path, fps, targets, achieved, pose_err, title, baseline=None, baseline_err=None,
              units="m"):
    """Target vs achieved hand path per axis over time, and pose error over time."""
    plt = _pyplot()
    t = np.arange(len(targets)) / fps
    fig, axes = plt.subplots(4, 1, figsize=(8, 9), sharex=True)
    for k, name in enumerate("xyz"):
        ax = axes[k]
        ax.plot(t, targets[:, k], "k-", lw=2.5, alpha=0.5, label="target")
        ax.plot(t, achieved[:, k], "b--", lw=1.2, label="scaled GPLVM IK")
        if baseline is not None:
            ax.plot(t, baseline[:, k], "g:", lw=1.2, label="DLS (no prior)")
        ax.set_ylabel(f"hand {name} ({units})")
        if k == 0:
            ax.legend(fontsize=8, loc="best")
    axes[3].plot(t, pose_err, "b-", label="scaled GPLVM IK")
    if baseline_err is not None:
        axes[3].plot(t, baseline_err, "g-", label="DLS (no prior)")
    axes[3].set_ylabel("pose error (deg)")
    axes[3].set_xlabel("time (s)")
    axes[3].legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _oblique(P, yaw=-0.6, pitch=0.3):
    """An orthographic view of points [..., 3] (y up) turned by ``yaw`` about
    the vertical and tilted by ``pitch``: screen (x, y) [..., 2]."""
    cy, sy, cp, sp = np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch)
    x, y, z = P[..., 0], P[..., 1], P[..., 2]
    x1, z1 = cy * x + sy * z, -sy * x + cy * z
    return np.stack([x1, cp * y - sp * z1], axis=-1)


def pose_strip(path, skeleton, figures, targets, n_frames=6, title="Poses", truth="truth"):
    """The poses of each entry of ``figures`` (name -> poses [T, D], truth
    first) as stick figures at ``n_frames`` evenly spaced frames: one row per
    figure, one column per frame, each position goal (targets [T, 3] or
    [T, E, 3]) as a red dot. Rows other than the truth draw the true pose
    faintly behind their own."""
    plt = _pyplot()
    targets = np.asarray(targets, float)
    if targets.ndim == 2:
        targets = targets[:, None, :]
    T = len(targets)
    frames = np.unique(np.linspace(0, T - 1, min(n_frames, T)).round().astype(int))
    parents = skeleton.parents
    views = {name: _oblique(skeleton.joint_positions(np.asarray(Y, float))[frames]) for name, Y in figures.items()}
    goal = _oblique(targets[frames])
    every = np.concatenate([v.reshape(-1, 2) for v in views.values()] + [goal.reshape(-1, 2)])
    centre = 0.5 * (every.min(0) + every.max(0))
    half = 0.55 * np.ptp(every, axis=0).max() + 1e-9
    colours = ["#444444", "#1f5fbf", "#2a9a3a", "#9a3ab0", "#c07a10"]
    rows, cols = len(views), len(frames)
    fig, axes = plt.subplots(rows, cols, figsize=(1.9 * cols + 0.6, 2.3 * rows + 0.4), squeeze=False)
    for r, (name, V) in enumerate(views.items()):
        for c, f in enumerate(frames):
            ax = axes[r, c]
            for j, p in enumerate(parents):
                if p < 0:
                    continue
                if name != truth and truth in views:
                    ax.plot(*views[truth][c, [p, j]].T, "-", color="#bbbbbb", lw=3, solid_capstyle="round")
                ax.plot(*V[c, [p, j]].T, "-", color=colours[r % len(colours)], lw=2, solid_capstyle="round")
            ax.plot(*goal[c].T, "o", color="#d04040", ms=4, ls="none")
            ax.set_xlim(centre[0] - half, centre[0] + half)
            ax.set_ylim(centre[1] - half, centre[1] + half)
            ax.set_aspect("equal")
            ax.set_xticks([])
            ax.set_yticks([])
            if r == 0:
                ax.set_title(f"frame {f}", fontsize=9)
            if c == 0:
                ax.set_ylabel(name, fontsize=9)
    goals = "the hand target" if targets.shape[1] == 1 else "the goals' targets"
    fig.suptitle(title + f" (grey: the true pose; red: {goals})", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
