"""Slow, obviously-correct numpy reference implementations of method.md.

Nothing here is fast or clever: dense inverses, explicit loops, the formulas
as written in docs method.md, so that the C++ core can be checked against
them entry by entry.
"""

from __future__ import annotations

import numpy as np


def rbf(X1, X2, alpha, gamma):
    """alpha * exp(-gamma/2 |x - x'|^2) for every pair (rows of X1, X2)."""
    K = np.empty((len(X1), len(X2)))
    for i in range(len(X1)):
        for j in range(len(X2)):
            d = X1[i] - X2[j]
            K[i, j] = alpha * np.exp(-0.5 * gamma * d @ d)
    return K


def kernel(X, alpha, beta, gamma):
    """K = rbf + I / beta (method.md section 2)."""
    return rbf(X, X, alpha, gamma) + np.eye(len(X)) / beta


def sgplvm_objective(Y, X, alpha, beta, gamma, w):
    """L_GP = D/2 ln|K| + 1/2 sum_k w_k^2 Yc_k^T K^-1 Yc_k + 1/2 sum_i |x_i|^2
    + ln(alpha beta gamma) - N sum_k ln w_k."""
    N, D = Y.shape
    Yc = Y - Y.mean(axis=0)
    K = kernel(X, alpha, beta, gamma)
    Kinv = np.linalg.inv(K)
    sign, logdet = np.linalg.slogdet(K)
    assert sign > 0
    value = 0.5 * D * logdet
    for k in range(D):
        value += 0.5 * w[k] ** 2 * Yc[:, k] @ Kinv @ Yc[:, k]
    value += 0.5 * np.sum(X ** 2)
    value += np.log(alpha * beta * gamma) - N * np.sum(np.log(w))
    return value


def sgplvm_gradient(Y, X, alpha, beta, gamma, w):
    """The gradients of method.md section 2, each from its own formula."""
    N, D = Y.shape
    Yc = Y - Y.mean(axis=0)
    K = kernel(X, alpha, beta, gamma)
    Kinv = np.linalg.inv(K)
    A = Kinv @ Yc
    G = 0.5 * D * Kinv - 0.5 * A @ np.diag(w ** 2) @ A.T
    E = rbf(X, X, 1.0, gamma)
    sq = np.array([[np.sum((X[i] - X[j]) ** 2) for j in range(N)] for i in range(N)])
    gX = np.zeros_like(X)
    for i in range(N):
        for j in range(N):
            gX[i] += -2 * alpha * gamma * G[i, j] * E[i, j] * (X[i] - X[j])
    gX += X
    return {
        "X": gX,
        "alpha": np.sum(G * E) + 1 / alpha,
        "gamma": -alpha / 2 * np.sum(G * E * sq) + 1 / gamma,
        "beta": -np.trace(G) / beta ** 2 + 1 / beta,
        "w": np.array([w[k] * Yc[:, k] @ A[:, k] - N / w[k] for k in range(D)]),
    }


def gp_predict(Y, X, alpha, beta, gamma, Xnew):
    """f(x) = mu + Yc^T K^-1 k(x), sigma^2(x) = alpha + 1/beta - k^T K^-1 k."""
    mu = Y.mean(axis=0)
    Yc = Y - mu
    Kinv = np.linalg.inv(kernel(X, alpha, beta, gamma))
    mean = np.empty((len(Xnew), Y.shape[1]))
    var = np.empty(len(Xnew))
    for m, x in enumerate(Xnew):
        k = rbf(x[None, :], X, alpha, gamma)[0]
        mean[m] = mu + Yc.T @ Kinv @ k
        var[m] = alpha + 1 / beta - k @ Kinv @ k
    return mean, var


def gpdm_transitions(X, sequences, order=1):
    """Dynamics inputs U [M, order q] (x_{t-1}, ..., x_{t-order}) and outputs
    X_out [M, q] (x_t) over every sequence."""
    U, out = [], []
    for a, b in sequences:
        for t in range(a + order, b):
            U.append(np.concatenate([X[t - 1 - o] for o in range(order)]))
            out.append(X[t])
    return np.array(U), np.array(out)


def dynamics_kernel(U1, U2, alpha, gamma, linear):
    """alpha exp(-gamma/2 |u - u'|^2) + linear u.u' (no white term)."""
    return rbf(U1, U2, alpha, gamma) + linear * U1 @ U2.T


def gpdm_objective(X, sequences, alpha, gamma, linear, beta, weight=1.0, order=1):
    """L_dyn = weight (q/2 ln|K_X| + 1/2 tr(K_X^-1 X_out X_out^T)) + ln(alpha gamma linear beta)."""
    U, Xout = gpdm_transitions(X, sequences, order)
    K = dynamics_kernel(U, U, alpha, gamma, linear) + np.eye(len(U)) / beta
    q = X.shape[1]
    _, logdet = np.linalg.slogdet(K)
    return (weight * (0.5 * q * logdet + 0.5 * np.trace(np.linalg.inv(K) @ Xout @ Xout.T))
            + np.log(alpha * gamma * linear * beta))


def gpdm_predict(X, sequences, alpha, gamma, linear, beta, recent, order=1):
    """Mean [q] and variance of x_t given recent = [x_{t-1}, ..., x_{t-order}]."""
    U, Xout = gpdm_transitions(X, sequences, order)
    K = dynamics_kernel(U, U, alpha, gamma, linear) + np.eye(len(U)) / beta
    u = np.concatenate(recent)[None, :]
    k = dynamics_kernel(U, u, alpha, gamma, linear)[:, 0]
    Kinv = np.linalg.inv(K)
    return Xout.T @ Kinv @ k, float(dynamics_kernel(u, u, alpha, gamma, linear)[0, 0] + 1 / beta - k @ Kinv @ k)


def back_constraint_kernel(Ya, Yb, weights, gamma):
    """exp(-gamma/2 |V (y - y')|^2) for every pair, V = diag(weights)."""
    K = np.empty((len(Ya), len(Yb)))
    for i in range(len(Ya)):
        for j in range(len(Yb)):
            d = weights * (Ya[i] - Yb[j])
            K[i, j] = np.exp(-0.5 * gamma * d @ d)
    return K


def sparse_objective(Y, X, Z, alpha, beta, gamma, w, approximation="vfe"):
    """The sparse objectives of method.md section 7, with the N x N matrices
    formed: C = Q + 1/beta I (DTC, VFE) or + diag(K - Q) too (FITC),
    Q = K_nm K_mm^-1 K_mn; VFE adds beta D/2 tr(K_nn - Q_nn). Each output
    dimension k is a GP with covariance C / w_k^2."""
    N, D = Y.shape
    Yc = Y - Y.mean(axis=0)
    Knm = rbf(X, Z, alpha, gamma)
    Q = Knm @ np.linalg.inv(rbf(Z, Z, alpha, gamma)) @ Knm.T
    C = Q + np.eye(N) / beta
    if approximation == "fitc":
        C = C + np.diag(alpha - np.diag(Q))
    value = 0.0
    for k in range(D):  # the log density of each output under N(0, C / w_k^2)
        sign, logdet = np.linalg.slogdet(C / w[k] ** 2)
        assert sign > 0
        value += 0.5 * logdet + 0.5 * w[k] ** 2 * Yc[:, k] @ np.linalg.solve(C, Yc[:, k])
    if approximation == "vfe":
        value += 0.5 * beta * D * (N * alpha - np.trace(Q))
    return value + 0.5 * np.sum(X ** 2) + np.log(alpha * beta * gamma)


def lle_weights(Y, k, scales, regularization=1e-3):
    """Dense LLE weights W [N, N] (method.md section 8), as Roweis and Saul
    and scikit-learn's barycenter weights write them: for each pose, its k
    nearest other poses in the metric |diag(scales) (y - y')| (ties by lower
    index), C = Z Z^T of their scaled differences, C + r I with r =
    regularization * trace(C) (regularization when the trace is 0), w = C^-1 1
    normalised to sum 1."""
    Ys = np.asarray(Y, float) * np.asarray(scales, float)
    N = len(Ys)
    W = np.zeros((N, N))
    for i in range(N):
        d2 = np.array([np.sum((Ys[j] - Ys[i]) ** 2) for j in range(N)])
        others = [j for j in range(N) if j != i]
        nb = sorted(others, key=lambda j: (d2[j], j))[:k]
        Z = Ys[nb] - Ys[i]
        C = Z @ Z.T
        tr = np.trace(C)
        C = C + np.eye(k) * (regularization * tr if tr > 0 else regularization)
        w = np.linalg.solve(C, np.ones(k))
        W[i, nb] = w / w.sum()
    return W


def topology_objective(X, W, weight):
    """L_topo = weight/2 |(I - W) X|_F^2 and its gradient weight (I - W)^T (I - W) X."""
    R = (np.eye(len(X)) - W) @ X
    return 0.5 * weight * np.sum(R ** 2), weight * (np.eye(len(X)) - W).T @ R
