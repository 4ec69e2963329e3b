"""The LLE topology prior through Python: the weights and the prior against
the slow numpy reference and central differences, the properties a wrong
implementation would break, models fitted with it (alone, with back
constraints, dynamics, sparse), their files, and bad input."""

import numpy as np
import pytest

import gplvm_ik
from gplvm_ik import datasets
from finite_diff import central_gradient, relative_error
import reference


@pytest.fixture(scope="module")
def catches():
    return datasets.synthetic_catches(n_trials=4, seed=3)


def dense(neighbors, weights):
    W = np.zeros((len(weights), len(weights)))
    for i, (nb, w) in enumerate(zip(neighbors, weights)):
        np.add.at(W[i], nb, w)
    return W


def loops(rng, n=40, d=6):
    """Poses along a noisy curve, two passes (two 'trials')."""
    t = 0.25 * (np.arange(n) % (n // 2))
    base = np.column_stack([np.sin(t), np.cos(t), np.sin(2 * t), 0.3 * t, np.cos(t) * np.sin(t),
                            np.arange(n) >= n // 2])
    return base[:, :d] * np.linspace(0.5, 3.0, d) + 0.05 * rng.standard_normal((n, d))


def test_weights_equal_the_reference_including_duplicates_and_singular_grams(rng):
    Y = loops(rng)
    scales = rng.uniform(0.5, 2.0, Y.shape[1])
    for k in (3, 8):
        nb, w = gplvm_ik.lle_weights(Y, k, scales)
        assert nb.shape == w.shape == (len(Y), k) and nb.dtype == np.int64
        np.testing.assert_allclose(dense(nb, w), reference.lle_weights(Y, k, scales), atol=1e-10)
    # Duplicates (distance 0, listed lowest index first) and k > D: every
    # local Gram is singular before its regularisation.
    Yd = rng.standard_normal((25, 3))
    Yd[[6, 11]] = Yd[2]
    Yd[15:19] = Yd[14]
    nb, w = gplvm_ik.lle_weights(Yd, 4, np.ones(3))
    np.testing.assert_allclose(dense(nb, w), reference.lle_weights(Yd, 4, np.ones(3)), atol=1e-10)
    assert list(nb[2, :2]) == [6, 11]
    np.testing.assert_array_equal(w[14], 0.25)  # all four neighbours are copies: C = 0, uniform weights
    with pytest.raises(gplvm_ik.NumericalError, match="singular"):
        gplvm_ik.lle_weights(Yd, 4, np.ones(3), regularization=0.0)


def test_weights_reconstruct_affine_combinations_and_ignore_translation(rng):
    Y = 10 + 5 * rng.standard_normal((20, 6))
    Y[:5] = 0.3 * rng.standard_normal((5, 6))
    c = np.array([0.5, 0.4, 0.3, -0.2])  # affine, not convex
    Y[0] = c @ Y[1:5]
    nb, w = gplvm_ik.lle_weights(Y, 4, regularization=1e-12)
    np.testing.assert_allclose(np.sum(w, axis=1), 1.0, atol=1e-13)
    assert np.linalg.norm(Y[0] - w[0] @ Y[nb[0]]) < 1e-9 * np.linalg.norm(Y[0])
    np.testing.assert_allclose(w[0], c[nb[0] - 1], atol=1e-8)
    nb2, w2 = gplvm_ik.lle_weights(Y + rng.normal(size=6) * 3, 4, regularization=1e-12)
    np.testing.assert_array_equal(nb2, nb)
    np.testing.assert_allclose(w2[1:], w[1:], atol=1e-9)


def test_prior_matches_reference_central_differences_and_is_zero_on_affine_images(rng):
    Y = loops(rng, n=30)
    nb, w = gplvm_ik.lle_weights(Y, 5)
    X = rng.standard_normal((30, 2))
    value, g = gplvm_ik.topology_objective(X, nb, w, weight=3.5)
    want_value, want_grad = reference.topology_objective(X, dense(nb, w), 3.5)
    assert value == pytest.approx(want_value, rel=1e-12)
    np.testing.assert_allclose(g["X"], want_grad, rtol=1e-11, atol=1e-12)
    num = central_gradient(lambda x: gplvm_ik.topology_objective(x, nb, w, weight=3.5)[0], X)
    assert relative_error(g["X"], num) < 1e-7
    # Poses on a 2-dim affine subspace and X an affine image of them: the
    # reconstruction carries over exactly, the prior is 0; not for other X.
    X0 = rng.standard_normal((50, 2))
    Ys = X0 @ rng.standard_normal((2, 7)) + rng.standard_normal(7)
    nb, w = gplvm_ik.lle_weights(Ys, 5, regularization=1e-12)
    Xa = X0 @ rng.standard_normal((2, 2)) + rng.standard_normal(2)
    assert gplvm_ik.topology_objective(Xa, nb, w)[0] < 1e-14 * np.sum(Xa ** 2)
    assert gplvm_ik.topology_objective(X0 ** 2, nb, w)[0] > 1e-3 * np.sum(X0 ** 4)


def test_a_fit_uses_the_weights_of_its_starting_metric(catches):
    Y = np.column_stack([catches.poses.Y, np.full(len(catches.poses.Y), 0.3)])  # a constant column: scale 0
    nb, w = gplvm_ik.topology_prior_weights(Y, 6)
    scales = np.append(1 / catches.poses.Y.std(axis=0), 0.0)
    nb2, w2 = gplvm_ik.lle_weights(Y, 6, scales)
    np.testing.assert_array_equal(nb, nb2)
    np.testing.assert_allclose(w, w2, atol=1e-12)
    # Neighbours come from every sequence, not only the pose's own.
    trial = np.zeros(len(Y), int)
    for i, (a, b) in enumerate(catches.poses.trials):
        trial[a:b] = i
    assert np.any(trial[nb] != trial[:, None])


@pytest.mark.parametrize("kind", [{}, dict(back_constraints="rbf"), dict(dynamics="gpdm"),
                                  dict(back_constraints="rbf", dynamics="gpdm"), dict(inducing=20)])
def test_topology_fits_are_deterministic_differ_from_plain_and_survive_their_files(catches, tmp_path, kind):
    data = catches.poses
    a = gplvm_ik.ScaledGPLVM(2, topology="lle", topology_neighbors=6, **kind).fit(data, max_iters=30, seed=1)
    b = gplvm_ik.ScaledGPLVM(2, topology="lle", topology_neighbors=6, **kind).fit(data, max_iters=30, seed=1)
    plain = gplvm_ik.ScaledGPLVM(2, **kind).fit(data, max_iters=30, seed=1)
    np.testing.assert_array_equal(a.X, b.X)
    assert not np.allclose(a.X, plain.X, atol=1e-3)
    D = len(a.core.active_columns)
    assert a.has_topology and not plain.has_topology
    assert a.topology_spec == {"kind": "lle", "neighbors": 6, "weight": D / 2}
    assert "topology='lle'" in repr(a) and "topology" not in repr(plain)
    a.save(tmp_path / "m.gplvm")
    c = gplvm_ik.ScaledGPLVM.load(tmp_path / "m.gplvm")
    np.testing.assert_array_equal(c.X, a.X)
    assert c.topology_spec == a.topology_spec and c.topology == "lle" and c.topology_weight == D / 2
    assert (c.has_back_constraints, c.has_dynamics, c.is_sparse) == (a.has_back_constraints, a.has_dynamics,
                                                                     a.is_sparse)


def test_an_explicit_weight_is_used_and_zero_is_the_plain_objective(catches):
    data = catches.poses
    zero = gplvm_ik.ScaledGPLVM(2, topology="lle", topology_weight=0.0).fit(data, max_iters=15, seed=0)
    plain = gplvm_ik.ScaledGPLVM(2).fit(data, max_iters=15, seed=0)
    np.testing.assert_array_equal(zero.X, plain.X)
    np.testing.assert_array_equal(zero.history, plain.history)
    assert zero.topology_spec["weight"] == 0.0
    strong = gplvm_ik.ScaledGPLVM(2, topology="lle", topology_weight=250.0).fit(data, max_iters=15, seed=0)
    assert strong.topology_spec["weight"] == 250.0
    # The history is L_GP + L_topo; a strong prior keeps L_topo well below
    # the plain fit's.
    nb, w = gplvm_ik.topology_prior_weights(data.Y, 8)
    assert strong.history[-1] == pytest.approx(strong.objective() + gplvm_ik.topology_objective(
        strong.X, nb, w, 250.0)[0], rel=1e-9)
    assert gplvm_ik.topology_objective(strong.X, nb, w)[0] < 0.5 * gplvm_ik.topology_objective(plain.X, nb, w)[0]


@pytest.mark.parametrize("make, message", [
    (lambda: gplvm_ik.ScaledGPLVM(topology="isomap"), "topology must be None or 'lle'; got 'isomap'"),
    (lambda: gplvm_ik.ScaledGPLVM(topology="lle", topology_neighbors=0), "topology_neighbors must be .* got 0"),
    (lambda: gplvm_ik.ScaledGPLVM(topology="lle", topology_weight=-1.0), "topology_weight must be .* got -1"),
    (lambda: gplvm_ik.ScaledGPLVM(topology="lle", topology_weight=float("nan")), "got nan"),
    (lambda: gplvm_ik.ScaledGPLVM(topology="lle", topology_neighbors=40).fit(np.random.default_rng(0).normal(
        size=(40, 3)), max_iters=2), "topology_neighbors must be >= 1 and < N = 40 .*got 40"),
    (lambda: gplvm_ik.lle_weights(np.zeros((5, 2)), 5), "< N = 5"),
    (lambda: gplvm_ik.lle_weights(np.zeros((5, 2)), 2, [1.0, 1.0, 1.0]), "D = 2"),
    (lambda: gplvm_ik.lle_weights(np.zeros((5, 2)), 2.5), "k must be an integer"),
    (lambda: gplvm_ik.topology_objective(np.zeros((5, 2)), np.zeros((5, 2), int), np.ones((5, 2)), -3.0),
     "got -3"),
    (lambda: gplvm_ik.topology_objective(np.zeros((4, 2)), np.zeros((5, 2), int), np.ones((5, 2))), r"\[4, 2\]"),
    (lambda: gplvm_ik.topology_objective(np.zeros((5, 2)), np.full((5, 2), 7), np.ones((5, 2))), "got 7"),
    (lambda: gplvm_ik.topology_objective(np.zeros((5, 2)), np.zeros((5, 2)), np.ones((5, 2))), "integer"),
])
def test_bad_input_gives_one_line_errors(make, message):
    with pytest.raises(ValueError, match=message) as e:
        make()
    assert "\n" not in str(e.value)


def test_files_without_the_topology_record_load_with_their_other_structure(catches, tmp_path):
    """A file of the 0.3 format (it ends after the sparse record) loads as a
    model without a topology prior, keeping its back constraints."""
    import struct
    from mutations import fnv1a64
    model = gplvm_ik.ScaledGPLVM(2, back_constraints="rbf", topology="lle").fit(catches.poses, max_iters=5)
    model.save(tmp_path / "new.gplvm")
    raw = (tmp_path / "new.gplvm").read_bytes()
    payload = raw[24:-8]
    payload = payload[:-(8 + len(model.core.rig_json.encode()))]  # the rig description's part (since 0.5)
    kind, k, lam = struct.unpack("<IQd", payload[-20:])
    assert (kind, k, lam) == (1, 8, model.topology_spec["weight"])
    old = payload[:-20]
    (tmp_path / "old.gplvm").write_bytes(raw[:16] + struct.pack("<Q", len(old)) + old + struct.pack("<Q", fnv1a64(old)))
    back = gplvm_ik.ScaledGPLVM.load(tmp_path / "old.gplvm")
    assert back.has_back_constraints and not back.has_topology and back.topology is None
    np.testing.assert_array_equal(back.X, model.X)
    # A record naming an unknown prior, or more neighbours than frames, is refused.
    for bad in (struct.pack("<IQd", 7, 8, 1.0), struct.pack("<IQd", 1, 10 ** 6, 1.0), struct.pack("<IQd", 1, 8, -1.0)):
        new = old + bad
        (tmp_path / "bad.gplvm").write_bytes(raw[:16] + struct.pack("<Q", len(new)) + new
                                             + struct.pack("<Q", fnv1a64(new)))
        with pytest.raises(gplvm_ik.FileFormatError):
            gplvm_ik.ScaledGPLVM.load(tmp_path / "bad.gplvm")
