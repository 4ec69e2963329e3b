"""Figures of the paper's experiment (matplotlib, written to PNG files)."""

from __future__ import annotations

import numpy as np


def _pyplot():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def latent_space(path, model, trials, solved=None, title="Learned latent space"):
    """The paper's Figure 1: predictive variance as the background (lighter =
    more certain), one coloured trace per trial, training points as red
    crosses; ``solved`` maps labels to solved latent paths [T, q] to overlay."""
    plt = _pyplot()
    X = model.X[:, :2] if model.X.shape[1] >= 2 else np.column_stack([model.X[:, 0], np.zeros(len(model.X))])
    lo, hi = X.min(0), X.max(0)
    pad = 0.15 * (hi - lo) + 1e-9
    gx, gy = np.meshgrid(np.linspace(lo[0] - pad[0], hi[0] + pad[0], 160),
                         np.linspace(lo[1] - pad[1], hi[1] + pad[1], 160))
    grid = np.column_stack([gx.ravel(), gy.ravel()])
    if model.X.shape[1] > 2:
        grid = np.column_stack([grid, np.tile(model.X[:, 2:].mean(0), (len(grid), 1))])
    elif model.X.shape[1] == 1:
        grid = grid[:, :1]
    _, var = model.predict(grid)
    fig, ax = plt.subplots(figsize=(7.5, 6.5))
    # Precision on a grey scale: light where the model is certain.
    ax.imshow(np.log(1.0 / var).reshape(gx.shape), origin="lower", cmap="gray",
              extent=(gx.min(), gx.max(), gy.min(), gy.max()), aspect="auto")
    colours = plt.cm.tab20(np.linspace(0, 1, max(len(trials), 2)))
    for i, (a, b) in enumerate(trials):
        ax.plot(X[a:b, 0], X[a:b, 1], "-", color=colours[i % len(colours)], lw=1.5)
    ax.plot(X[:, 0], X[:, 1], "x", color="red", ms=4, mew=1, label="training points")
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
