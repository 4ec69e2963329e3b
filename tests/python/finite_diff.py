"""The Python side of the one finite-difference harness (see
tests/cpp/finite_diff.hpp): central differences of scalar and vector
functions, and a relative error."""

from __future__ import annotations

import numpy as np


def central_gradient(f, x, h=1e-6):
    x = np.asarray(x, dtype=float)
    g = np.empty_like(x)
    for i in np.ndindex(x.shape):
        step = h * max(1.0, abs(x[i]))
        xp, xm = x.copy(), x.copy()
        xp[i] += step
        xm[i] -= step
        g[i] = (f(xp) - f(xm)) / (2 * step)
    return g


def central_jacobian(f, x, h=1e-6):
    x = np.asarray(x, dtype=float)
    f0 = np.asarray(f(x))
    J = np.empty(f0.shape + x.shape)
    for i in np.ndindex(x.shape):
        step = h * max(1.0, abs(x[i]))
        xp, xm = x.copy(), x.copy()
        xp[i] += step
        xm[i] -= step
        J[(...,) + i] = (np.asarray(f(xp)) - np.asarray(f(xm))) / (2 * step)
    return J


def relative_error(analytic, numeric, floor=1e-8):
    analytic, numeric = np.asarray(analytic, float), np.asarray(numeric, float)
    return np.linalg.norm(analytic - numeric) / max(np.linalg.norm(numeric), floor)
