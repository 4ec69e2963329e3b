"""ScaledGPLVM: fitting, prediction, files and bad input."""

import os
import subprocess

import numpy as np
import pytest
from scipy.stats import spearmanr

import gplvm_ik
import reference


def curve(rng, n=60, noise=0.02):
    """An arc turning through 270 degrees with harmonics, t in [0, 1]."""
    t = rng.uniform(size=n)
    a = 1.5 * np.pi * t
    Y = np.column_stack([np.cos(a), np.sin(a), 0.3 * np.cos(2 * a), 0.3 * np.sin(2 * a),
                         0.2 * np.sin(3 * a)])
    return t, Y + rng.normal(scale=noise, size=Y.shape)


@pytest.fixture(scope="module")
def fitted():
    rng = np.random.default_rng(7)
    t, Y = curve(rng, n=40)
    return gplvm_ik.ScaledGPLVM(latent_dim=2).fit(Y, max_iters=80, seed=0, progress=False), Y


def test_fit_exposes_parameters_and_lowers_the_objective(fitted):
    model, Y = fitted
    N, D = Y.shape
    assert model.X.shape == (N, 2) and model.w.shape == (D,) and model.mean.shape == (D,)
    assert model.alpha > 0 and model.beta > 0 and model.gamma > 0 and np.all(model.w > 0)
    np.testing.assert_array_equal(model.Y, Y)
    np.testing.assert_allclose(model.mean, Y.mean(axis=0), rtol=1e-12, atol=1e-15)
    # objective() is L_GP at the learned parameters, independently recomputed.
    assert model.objective() == pytest.approx(
        reference.sgplvm_objective(Y, model.X, model.alpha, model.beta, model.gamma, model.w),
        rel=1e-9)
    assert np.all(np.diff(model.history) <= 0)
    start = reference.sgplvm_objective(Y, gplvm_ik._core.pca_latent(Y, 2, 0), 1.0, 100.0, 1.0,
                                       1 / Y.std(axis=0))
    assert model.objective() < start - 10


def test_predict_equals_reference(fitted, rng):
    model, Y = fitted
    Xnew = rng.normal(size=(6, 2))
    mean, var = model.predict(Xnew)
    ref_mean, ref_var = reference.gp_predict(Y, model.X, model.alpha, model.beta, model.gamma, Xnew)
    np.testing.assert_allclose(mean, ref_mean, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(var, ref_var, rtol=1e-7, atol=1e-12)
    assert np.all(var >= 1 / model.beta * (1 - 1e-9))
    one_mean, one_var = model.predict(Xnew[0])
    np.testing.assert_allclose(one_mean[0], mean[0], rtol=1e-10, atol=1e-10)
    assert one_var[0] == pytest.approx(var[0], rel=1e-12)


def test_recovers_the_order_of_a_1d_latent_curve():
    rng = np.random.default_rng(3)
    t, Y = curve(rng)
    model = gplvm_ik.ScaledGPLVM(latent_dim=1).fit(Y, max_iters=400, progress=False)
    rho = abs(spearmanr(model.X[:, 0], t)[0])
    assert rho > 0.95


def test_fit_is_deterministic(fitted):
    model, Y = fitted
    again = gplvm_ik.ScaledGPLVM(latent_dim=2).fit(Y, max_iters=80, seed=0, progress=False)
    np.testing.assert_array_equal(again.X, model.X)
    assert again.objective() == model.objective()


def test_lbfgs_and_callback(fitted):
    _, Y = fitted
    seen = []
    model = gplvm_ik.ScaledGPLVM(2).fit(Y, optimizer="lbfgs", max_iters=30, progress=False,
                                       callback=lambda info: seen.append(info.objective))
    assert len(seen) == model.fit_iterations and seen == sorted(seen, reverse=True)
    stopped = gplvm_ik.ScaledGPLVM(2).fit(Y, max_iters=30, progress=False,
                                         callback=lambda info: info.iteration < 5)
    assert stopped.fit_status == "stopped" and stopped.fit_iterations == 5


def test_failed_fit_leaves_the_model_and_the_data_intact(fitted):
    _, Y = fitted
    model = gplvm_ik.ScaledGPLVM(2).fit(Y, max_iters=10, progress=False)
    Y_copy = Y.copy()

    def interrupt(info):
        raise KeyboardInterrupt

    # Ctrl-C keeps the interrupted fit's iterate and says so (test_robustness.py).
    with pytest.raises(KeyboardInterrupt, match="interrupted at iteration 1"):
        model.fit(Y, max_iters=50, progress=False, callback=interrupt)
    assert model.fit_status == "interrupted"
    X_before = model.X
    bad = Y.copy()
    bad[3, 1] = np.nan
    with pytest.raises(ValueError, match="finite"):
        model.fit(bad, progress=False)
    np.testing.assert_array_equal(model.X, X_before)
    np.testing.assert_array_equal(Y, Y_copy)


def test_save_load_round_trip_is_exact(fitted, tmp_path, rng):
    model, _ = fitted
    path = tmp_path / "model.gplvm"
    model.save(path)
    back = gplvm_ik.ScaledGPLVM.load(path)
    for name in ["X", "Y", "w", "mean"]:
        np.testing.assert_array_equal(getattr(back, name), getattr(model, name))
    assert (back.alpha, back.beta, back.gamma) == (model.alpha, model.beta, model.gamma)
    assert back.objective() == model.objective()
    Xnew = rng.normal(size=(5, 2))
    for a, b in zip(back.predict(Xnew), model.predict(Xnew)):
        np.testing.assert_array_equal(a, b)


def test_bad_files_are_rejected(fitted, tmp_path):
    model, _ = fitted
    path = tmp_path / "model.gplvm"
    model.save(path)
    data = path.read_bytes()
    (tmp_path / "cut.gplvm").write_bytes(data[: len(data) // 2])
    with pytest.raises(gplvm_ik.FileFormatError, match="truncated"):
        gplvm_ik.ScaledGPLVM.load(tmp_path / "cut.gplvm")
    (tmp_path / "foreign.gplvm").write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(64))
    with pytest.raises(ValueError, match="not a gplvm_ik file"):
        gplvm_ik.ScaledGPLVM.load(tmp_path / "foreign.gplvm")
    with pytest.raises(ValueError, match="cannot open"):
        gplvm_ik.ScaledGPLVM.load(tmp_path / "missing.gplvm")


def test_failed_save_keeps_the_existing_file(fitted, tmp_path):
    model, _ = fitted
    path = tmp_path / "model.gplvm"
    model.save(path)
    before = path.read_bytes()
    with pytest.raises(Exception):
        model.save(tmp_path / "no_such_dir" / "model.gplvm")
    assert path.read_bytes() == before
    assert sorted(os.listdir(tmp_path)) == ["model.gplvm"]


@pytest.mark.parametrize("Y, latent_dim, message", [
    (np.full((10, 3), np.nan), 2, "finite"),
    (np.ones((10, 3)) * np.inf, 2, "finite"),
    (np.random.default_rng(0).normal(size=(2, 3)), 2, "N > latent_dim"),
    (np.zeros((10, 0)), 2, "D >= 1"),
    (np.random.default_rng(0).normal(size=10), 2, "2-D"),
    (np.array([["x", "y"]] * 10), 2, "real numbers"),
    (np.ones((10, 3)), 1, "no varying column"),
])
def test_fit_bad_input(Y, latent_dim, message):
    with pytest.raises(ValueError, match=message):
        gplvm_ik.ScaledGPLVM(latent_dim=latent_dim).fit(Y, progress=False)


@pytest.mark.parametrize("latent_dim", [0, -1, 1.5, True])
def test_bad_latent_dim(latent_dim):
    with pytest.raises(ValueError, match="latent_dim"):
        gplvm_ik.ScaledGPLVM(latent_dim=latent_dim)


def test_unfitted_model_and_unknown_optimizer(fitted):
    with pytest.raises(ValueError, match="not fitted"):
        gplvm_ik.ScaledGPLVM().predict(np.zeros((1, 2)))
    with pytest.raises(ValueError, match="optimizer"):
        gplvm_ik.ScaledGPLVM().fit(fitted[1], optimizer="adam", progress=False)
    with pytest.raises(ValueError, match="Xnew"):
        fitted[0].predict(np.zeros((3, 5)))


def test_cpp_host_predicts_the_same_numbers(fitted, tmp_path, rng, consumer_binary):
    model, _ = fitted
    model.save(tmp_path / "model.gplvm")
    Xnew = rng.normal(size=(7, 2))
    np.savetxt(tmp_path / "x.csv", Xnew, delimiter=",", fmt="%.17g")
    subprocess.run([consumer_binary, "predict", str(tmp_path / "model.gplvm"),
                    str(tmp_path / "x.csv"), str(tmp_path / "out.csv")], check=True)
    out = np.loadtxt(tmp_path / "out.csv", delimiter=",", ndmin=2)
    mean, var = model.predict(Xnew)
    np.testing.assert_array_equal(out[:, :-1], mean)
    np.testing.assert_array_equal(out[:, -1], var)


def test_constant_columns_are_left_out_and_predicted_exactly(fitted, rng):
    _, Y = fitted
    Yc = np.column_stack([Y[:, :2], np.full(len(Y), 0.1), Y[:, 2:]])
    a = gplvm_ik.ScaledGPLVM(2).fit(Yc, max_iters=30, progress=False)
    b = gplvm_ik.ScaledGPLVM(2).fit(Y, max_iters=30, progress=False)
    np.testing.assert_allclose(a.X, b.X, atol=1e-9)
    assert a.objective() == pytest.approx(b.objective(), rel=1e-10)
    mean, _ = a.predict(rng.normal(size=(3, 2)))
    np.testing.assert_allclose(mean[:, 2], 0.1, atol=1e-15)


def test_model_files_from_before_sequences_still_load(fitted, tmp_path):
    """Files written before sequences, dynamics and back constraints were
    stored (the record ended after the trial starts), before sparse models
    (0.2), before the topology prior (0.3) and before the rig description
    (0.4) load as plain models (with no rig)."""
    import struct
    from mutations import fnv1a64
    model, _ = fitted
    model.save(tmp_path / "new.gplvm")
    raw = (tmp_path / "new.gplvm").read_bytes()
    payload = raw[24:-8]
    n_seq = len(model.sequences)
    rig_part = 8 + len(model.core.rig_json.encode())  # its length, its text (since 0.5)
    topology_part = 4 + 8 + 8 + rig_part  # kind, k, lambda (since 0.4)
    sparse_part = 4 + 16  # approximation, an empty Z (since 0.3)
    extension = 8 + 16 * n_seq + 4 + 4 + 5 * 8 + 8 + 8 + 16  # sequences, dynamics, back constraints (none)
    for name, cut in [("0.1", extension + sparse_part + topology_part), ("0.2", sparse_part + topology_part),
                      ("0.3", topology_part), ("0.4", rig_part)]:
        old = payload[:-cut]
        path = tmp_path / f"old{name}.gplvm"
        path.write_bytes(raw[:16] + struct.pack("<Q", len(old)) + old + struct.pack("<Q", fnv1a64(old)))
        back = gplvm_ik.ScaledGPLVM.load(path)
        np.testing.assert_array_equal(back.X, model.X)
        assert not back.has_dynamics and not back.has_back_constraints and not back.is_sparse
        assert not back.has_topology and back.rig is None
        assert back.sequences[0][0] == 0


# -- the options cross the binding as one bound struct (_core.FitOptions) ------

FIELD_VALUES = {
    "latent_dim": 3, "optimizer": "lbfgs", "seed": 2**40 + 3, "sequences": [(0, 5), (7, 20)],
    "back_constraints": "rbf", "back_constraint_gamma": 0.25, "dynamics": "balanced", "dynamics_order": 2,
    "inducing": 12, "approximation": "fitc", "inducing_init": "farthest", "topology": "lle",
    "topology_neighbors": 5, "topology_weight": 1.5,
}


def test_every_fit_option_round_trips_through_the_bound_struct():
    defaults = gplvm_ik._core.FitOptions()
    o = gplvm_ik._core.FitOptions()
    for name, value in FIELD_VALUES.items():
        assert getattr(defaults, name) != value, name  # a real change, not the default read back
        setattr(o, name, value)
    for name, value in FIELD_VALUES.items():
        assert getattr(o, name) == value, name
    o.topology_weight = None
    assert o.topology_weight is None
    # Nested structs are fields too, changed in place.
    o.minimize.max_iters, o.minimize.gtol, o.minimize.xtol, o.minimize.ftol = 7, 1e-3, 1e-4, 1e-5
    assert (o.minimize.max_iters, o.minimize.gtol, o.minimize.xtol, o.minimize.ftol) == (7, 1e-3, 1e-4, 1e-5)
    o.initial_kernel.beta = 50.0
    o.initial_dynamics.linear = 0.5
    assert o.initial_kernel.beta == 50.0 and o.initial_dynamics.linear == 0.5
    assert defaults.minimize.max_iters == 1000 and defaults.initial_kernel.beta == 100.0


@pytest.mark.parametrize("field, allowed", [
    ("optimizer", "'scg' or 'lbfgs'"),
    ("back_constraints", "None or 'rbf'"),
    ("dynamics", "None, 'gpdm' or 'balanced'"),
    ("approximation", "one of 'vfe', 'dtc', 'fitc'"),
    ("inducing_init", "'kmeans' or 'farthest'"),
    ("topology", "None or 'lle'"),
])
def test_a_bad_kind_names_the_field_and_what_it_allows(field, allowed):
    o = gplvm_ik._core.FitOptions()
    before = getattr(o, field)
    with pytest.raises(ValueError) as e:
        setattr(o, field, "bogus")
    assert str(e.value) == f"{field} must be {allowed}; got 'bogus'"
    assert getattr(o, field) == before


@pytest.mark.parametrize("field, value, message", [
    ("latent_dim", 0, "latent_dim must be >= 1; got 0"),
    ("dynamics_order", 3, "dynamics_order must be 1 or 2; got 3"),
    ("back_constraint_gamma", -1.0, "back_constraint_gamma must be finite and >= 0 (0: from the data); got -1"),
    ("inducing", -2, "inducing must be >= 0 (0: the exact model); got -2"),
    ("topology_neighbors", 0, "topology_neighbors must be >= 1; got 0"),
    ("topology_weight", float("inf"), "topology_weight must be finite and >= 0 (None: D_a / q); got inf"),
])
def test_validate_names_the_option_out_of_range(field, value, message):
    o = gplvm_ik._core.FitOptions()
    o.validate()
    setattr(o, field, value)
    with pytest.raises(ValueError) as e:
        o.validate()
    assert str(e.value) == message
    with pytest.raises(ValueError) as e:  # the fit checks the same
        gplvm_ik._core.fit_scaled_gplvm(np.random.default_rng(0).normal(size=(20, 4)), o)
    assert str(e.value) == message


def test_a_fit_through_the_struct_is_the_fit_through_the_public_api():
    """A seeded fit with every kind of option set: _core.fit_scaled_gplvm
    with a FitOptions filled by hand gives the same numbers as ScaledGPLVM.fit."""
    rng = np.random.default_rng(3)
    _, Y = curve(rng, n=36)
    seqs = [(0, 18), (18, 36)]
    model = gplvm_ik.ScaledGPLVM(2, back_constraints="rbf", dynamics="gpdm", topology="lle", topology_neighbors=5,
                                 topology_weight=0.5).fit(
        Y, optimizer="lbfgs", max_iters=15, seed=4, sequences=seqs, gtol=1e-7, init_kernel=(1.5, 80.0, 0.8),
        progress=False)
    o = gplvm_ik._core.FitOptions()
    o.latent_dim, o.optimizer, o.seed, o.sequences = 2, "lbfgs", 4, seqs
    o.minimize.max_iters, o.minimize.gtol = 15, 1e-7
    o.initial_kernel = gplvm_ik._core.KernelParams(1.5, 80.0, 0.8)
    o.back_constraints, o.dynamics, o.topology = "rbf", "gpdm", "lle"
    o.topology_neighbors, o.topology_weight = 5, 0.5
    seen = []
    core, status, iters, evals, history = gplvm_ik._core.fit_scaled_gplvm(
        np.asfortranarray(Y), o, lambda info: seen.append(info.iteration))
    assert seen == list(range(1, iters + 1))
    assert (status, iters, evals) == (model.fit_status, model.fit_iterations, model.fit_evaluations)
    np.testing.assert_array_equal(history, model.history)
    np.testing.assert_array_equal(core.X, model.X)
    np.testing.assert_array_equal(core.w, model.w)
    assert (core.alpha, core.beta, core.gamma) == (model.alpha, model.beta, model.gamma)
    assert core.topology_weight == 0.5 and core.has_back_constraints and core.dynamics == "gpdm"
    # And a change in the struct is a change in the fit (the fields are read).
    o.seed, o.optimizer = 4, "scg"
    other = gplvm_ik._core.fit_scaled_gplvm(np.asfortranarray(Y), o)[0]
    assert not np.array_equal(other.X, model.X)


@pytest.mark.parametrize("make, message", [
    (lambda: gplvm_ik.ScaledGPLVM(approximation="sor"), "approximation must be one of 'vfe', 'dtc', 'fitc'; got 'sor'"),
    (lambda: gplvm_ik.ScaledGPLVM(approximation="exact"), "got 'exact'"),
    (lambda: gplvm_ik.ScaledGPLVM(dynamics_order=3), "dynamics_order must be 1 or 2; got 3"),
    (lambda: gplvm_ik.ScaledGPLVM(dynamics=3), "dynamics must be a string (or None); got 3"),
    (lambda: gplvm_ik.ScaledGPLVM(topology_weight=-1.0), "topology_weight must be finite and >= 0"),
    (lambda: gplvm_ik.ScaledGPLVM(inducing=4, dynamics="gpdm"), "inducing points cannot be combined"),
    (lambda: gplvm_ik.ScaledGPLVM().fit(np.eye(5), max_iters=-1, progress=False), "max_iters must be >= 0; got -1"),
    (lambda: gplvm_ik.ScaledGPLVM().fit(np.eye(5), gtol=-1.0, progress=False), "gtol, xtol and ftol must be >= 0"),
    (lambda: gplvm_ik.ScaledGPLVM().fit(np.eye(5), init_kernel=(1.0, -1.0, 1.0), progress=False), "beta"),
    (lambda: gplvm_ik.initial_inducing(np.eye(4), 2, "random"), "inducing_init must be 'kmeans' or 'farthest'"),
    (lambda: gplvm_ik.ScaledGPLVM.from_parameters(np.eye(3), np.eye(3)[:, :2], 1, 1, 1, np.ones(3), Z=np.eye(2),
                                                  approximation="exact"),
     "approximation must be one of 'vfe', 'dtc', 'fitc'; got 'exact'"),
])
def test_the_core_checks_options_and_python_reports_it_in_one_line(make, message):
    """Python converts; the C++ core owns the checks (docs: development, who validates)."""
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")) as e:
        make()
    assert "\n" not in str(e.value)
