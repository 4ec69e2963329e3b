"""sgplvm_objective against the numpy reference and central differences."""

import numpy as np
import pytest
from scipy.stats import multivariate_normal

import gplvm_ik
import reference
from finite_diff import central_gradient, relative_error


def random_problem(rng, N=14, D=5, q=2):
    return dict(
        Y=rng.normal(scale=2.0, size=(N, D)),
        X=rng.normal(size=(N, q)),
        alpha=rng.uniform(0.3, 2.0),
        beta=rng.uniform(5.0, 50.0),
        gamma=rng.uniform(0.3, 2.0),
        w=rng.uniform(0.3, 3.0, size=D),
    )


@pytest.mark.parametrize("shape", [(14, 5, 2), (9, 3, 1), (20, 7, 3)])
def test_value_and_gradient_equal_reference(rng, shape):
    for _ in range(3):
        p = random_problem(rng, *shape)
        value, grads = gplvm_ik.sgplvm_objective(**p)
        assert value == pytest.approx(reference.sgplvm_objective(**p), rel=1e-10)
        expected = reference.sgplvm_gradient(**p)
        assert set(grads) == {"X", "alpha", "beta", "gamma", "w"}
        for name in expected:
            np.testing.assert_allclose(grads[name], expected[name], rtol=1e-8, atol=1e-9,
                                       err_msg=name)


def test_gradients_match_central_differences_through_binding(rng):
    for _ in range(3):
        p = random_problem(rng, N=12, D=4, q=2)
        _, grads = gplvm_ik.sgplvm_objective(**p)

        def partial(name):
            def f(v):
                q = dict(p)
                q[name] = v if np.ndim(p[name]) else float(v)
                return gplvm_ik.sgplvm_objective(**q)[0]
            return f

        for name in ["X", "alpha", "beta", "gamma", "w"]:
            numeric = central_gradient(partial(name), np.asarray(p[name], dtype=float))
            assert relative_error(grads[name], numeric) < 1e-6, name


def test_likelihood_part_is_the_gaussian_log_density(rng):
    # With w = 1 and the priors removed, L_GP is minus the sum over output
    # dimensions of log N(Yc_k | 0, K), up to the constant N D/2 ln(2 pi).
    p = random_problem(rng, N=16, D=6, q=2)
    p["w"] = np.ones(6)
    value, _ = gplvm_ik.sgplvm_objective(**p)
    N, D = p["Y"].shape
    K = reference.kernel(p["X"], p["alpha"], p["beta"], p["gamma"])
    Yc = p["Y"] - p["Y"].mean(axis=0)
    loglik = sum(multivariate_normal(np.zeros(N), K).logpdf(Yc[:, k]) for k in range(D))
    priors = 0.5 * np.sum(p["X"] ** 2) + np.log(p["alpha"] * p["beta"] * p["gamma"])
    assert value - priors + 0.5 * N * D * np.log(2 * np.pi) == pytest.approx(-loglik, rel=1e-10)


def test_accepts_lists_and_c_order_arrays(rng):
    p = random_problem(rng)
    value, _ = gplvm_ik.sgplvm_objective(**p)
    q = dict(p, Y=np.ascontiguousarray(p["Y"]).tolist(), w=list(p["w"]))
    assert gplvm_ik.sgplvm_objective(**q)[0] == value


@pytest.mark.parametrize("change, message", [
    (dict(alpha=0.0), "alpha"),
    (dict(beta=-1.0), "beta"),
    (dict(gamma=np.nan), "gamma"),
    (dict(alpha=np.inf), "alpha"),
    (dict(w=np.ones(3)), "w"),
    (dict(w=-np.ones(5)), "w"),
    (dict(X=np.zeros((13, 2))), "X must be"),
    (dict(X=np.zeros(14)), "X must be a 2-D"),
    (dict(Y=np.zeros((14, 0)), w=np.zeros(0)), "Y must be"),
    (dict(Y=np.full((14, 5), np.nan)), "Y must be finite"),
    (dict(Y=np.array([["a"] * 5] * 14)), "real numbers"),
    (dict(Y=np.ones((14, 5), dtype=complex)), "real numbers"),
    (dict(alpha=[1.0, 2.0]), "scalar"),
])
def test_bad_input_raises_value_error_naming_it(rng, change, message):
    p = random_problem(rng)
    p.update(change)
    with pytest.raises(ValueError, match=message):
        gplvm_ik.sgplvm_objective(**p)
