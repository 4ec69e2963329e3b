"""GPDM dynamics and back constraints through Python: the objective against
the slow numpy reference and central differences, models with structure
(fit, back projection, files), IK that uses the dynamics, and bad input."""

import json
import pathlib
import subprocess
import sys

import numpy as np
import pytest

import gplvm_ik
from gplvm_ik import datasets
from finite_diff import central_gradient, relative_error
import reference

CMU = pathlib.Path(__file__).resolve().parents[2].parent / "shared" / "data" / "cmu"
needs_cmu = pytest.mark.skipif(not (CMU / "006_02.bvh").is_file(), reason="../shared/data/cmu is not present")

@pytest.fixture(scope="module")
def catches():
    return datasets.synthetic_catches(n_trials=4, seed=3)


def paths(rng, n=30, q=2):
    t = np.arange(n)[:, None]
    return np.sin(0.3 * t + np.arange(q)) + 0.05 * rng.standard_normal((n, q))


@pytest.mark.parametrize("order", [1, 2])
def test_gpdm_objective_matches_reference_and_central_differences(rng, order):
    X = paths(rng)
    seqs = [(0, 13), (13, 30)]
    k = dict(alpha=0.6, gamma=1.7, linear=0.8, beta=60.0)
    value, g = gplvm_ik.gpdm_objective(X, seqs, **k, weight=3.0, order=order)
    assert value == pytest.approx(reference.gpdm_objective(X, seqs, **k, weight=3.0, order=order), rel=1e-10)
    num = central_gradient(lambda x: gplvm_ik.gpdm_objective(x, seqs, **k, weight=3.0, order=order)[0], X)
    assert relative_error(g["X"], num) < 1e-6
    for name in k:
        def f(v, name=name):
            return gplvm_ik.gpdm_objective(X, seqs, **{**k, name: v}, weight=3.0, order=order)[0]
        assert g[name] == pytest.approx(central_gradient(f, np.array(k[name]), h=1e-7), rel=1e-5), name


def test_bad_sequences_and_kinds_give_one_line_errors(rng, catches):
    X = paths(rng)
    cases = [([(0, 20), (10, 30)], "overlaps"), ([(0, 40)], "outside"), ([(0, 1), (1, 30)], "at least 2")]
    for seqs, message in cases:
        with pytest.raises(ValueError, match=message) as e:
            gplvm_ik.gpdm_objective(X, seqs)
        assert "\n" not in str(e.value)
    Y = catches.poses.Y
    with pytest.raises(ValueError, match="overlaps"):
        gplvm_ik.ScaledGPLVM(dynamics="gpdm").fit(Y, sequences=[(0, 50), (40, len(Y))], max_iters=2)
    with pytest.raises(ValueError, match="outside"):
        gplvm_ik.ScaledGPLVM().fit(Y, sequences=[(0, len(Y) + 5)], max_iters=2)
    with pytest.raises(ValueError, match="at least 2"):
        gplvm_ik.ScaledGPLVM(dynamics="gpdm").fit(Y, sequences=[(0, 1), (1, len(Y))], max_iters=2)
    with pytest.raises(ValueError, match="dynamics must be"):
        gplvm_ik.ScaledGPLVM(dynamics="lds")
    with pytest.raises(ValueError, match="back_constraints must be"):
        gplvm_ik.ScaledGPLVM(back_constraints="mlp2")
    with pytest.raises(ValueError, match="no back constraints"):
        gplvm_ik.ScaledGPLVM().fit(Y[:40], max_iters=2).back_project(Y[:2])


def test_pose_data_carries_sequences_into_the_model(catches):
    data = catches.poses
    assert data.sequences == data.trials and len(data.sequences) == 4
    model = gplvm_ik.ScaledGPLVM().fit(data, max_iters=5)
    assert model.sequences == [tuple(s) for s in data.sequences]
    one = data.trial(1)
    assert one.sequences == [(0, len(one.Y))]
    both = gplvm_ik.PoseData.concatenate([data.trial(0), data.trial(2)])
    n0 = data.trials[0][1] - data.trials[0][0]
    assert both.sequences == [(0, n0), (n0, len(both.Y))]
    m2 = gplvm_ik.ScaledGPLVM().fit(data.Y, sequences=[(0, 30), (30, len(data.Y))], max_iters=5)
    assert m2.sequences == [(0, 30), (30, len(data.Y))]


@pytest.mark.parametrize("kind", [dict(back_constraints="rbf"), dict(dynamics="gpdm"), dict(dynamics="balanced"),
                                  dict(back_constraints="rbf", dynamics="gpdm", dynamics_order=2)])
def test_structured_models_fit_deterministically_and_survive_their_files(catches, tmp_path, kind):
    data = catches.poses
    a = gplvm_ik.ScaledGPLVM(2, **kind).fit(data, max_iters=40, seed=1)
    b = gplvm_ik.ScaledGPLVM(2, **kind).fit(data, max_iters=40, seed=1)
    np.testing.assert_array_equal(a.X, b.X)
    assert a.has_back_constraints == ("back_constraints" in kind)
    assert a.has_dynamics == ("dynamics" in kind)
    if a.has_dynamics:
        dk = a.dynamics_kernel
        D = len(a.core.active_columns)
        assert dk["weight"] == (D / 2 if kind["dynamics"] == "balanced" else 1.0)
        assert dk["order"] == kind.get("dynamics_order", 1)
    if a.has_back_constraints:
        # X is the learned map of the training poses, and the map is the RBF
        # kernel expansion written in numpy.
        np.testing.assert_allclose(a.back_project(data.Y), a.X, atol=1e-9)
        core = a.core
        K = reference.back_constraint_kernel(data.Y[:5], data.Y, core.back_constraint_weights,
                                             core.back_constraint_gamma)
        np.testing.assert_allclose(a.back_project(data.Y[:5]), K @ core.back_constraint_A, atol=1e-9)
        np.testing.assert_allclose(a.back_project(data.Y[3]), a.X[3], atol=1e-9)
    a.save(tmp_path / "m.gplvm")
    c = gplvm_ik.ScaledGPLVM.load(tmp_path / "m.gplvm")
    assert c.sequences == a.sequences and c.dynamics == a.dynamics and c.back_constraints == a.back_constraints
    np.testing.assert_array_equal(c.X, a.X)
    if a.has_back_constraints:
        np.testing.assert_array_equal(c.back_project(data.Y[:4]), a.back_project(data.Y[:4]))


def test_ik_adds_the_dynamics_predictive_density_to_l_ik(catches):
    """Each frame's objective is L_IK(x_t, y_t) plus the dynamics' negative
    log predictive density of x_t given the solved x_{t-1}, from the numpy
    reference; every frame meets its hand goal."""
    data = catches.poses
    model = gplvm_ik.ScaledGPLVM(2, dynamics="gpdm").fit(data, max_iters=60, seed=0)
    held = catches.poses.trial(3)
    targets = data.skeleton.effector_positions(held.Y[::2])
    solver = gplvm_ik.IKSolver(model, data.skeleton)
    r = solver.solve_trajectory(targets)
    assert np.max(r.errors) < 1e-6 * solver.scale
    dk = model.dynamics_kernel
    kern = {k: dk[k] for k in ("alpha", "gamma", "linear", "beta")}
    q = model.latent_dim
    for t in (0, 1, 5, len(targets) - 1):
        want = gplvm_ik.pose_objective(model, r.X[t], r.Y[t])[0]
        if t > 0:
            mean, var = reference.gpdm_predict(model.X, model.sequences, **kern, recent=[r.X[t - 1]])
            want += dk["weight"] * (np.sum((r.X[t] - mean) ** 2) / (2 * var) + 0.5 * q * np.log(var))
        assert r.objectives[t] == pytest.approx(want, rel=1e-7, abs=1e-7), t
    # Without the dynamics term (weight 0) the same frames give other answers.
    r0 = gplvm_ik.IKSolver(model, data.skeleton, dynamics_weight=0.0).solve_trajectory(targets)
    assert not np.allclose(r0.X, r.X)
    with pytest.raises(ValueError, match="dynamics_weight"):
        gplvm_ik.IKSolver(model, data.skeleton, dynamics_weight=-1.0)


def test_back_constraints_fit_poses_with_a_column_that_barely_varies_about_a_large_value(catches):
    """A whole-body rig's hinge joints have quaternion entries that vary by
    1e-9 about a value near 1. Weighted by 1/std their entries reach 1e9, and
    the back-constraint kernel expanded about the origin lost every distance
    to rounding: K_bc was indefinite, the fit started from garbage and ended
    with X at 1e146 ("X entries must be at most 1e100"). The kernel must
    equal the direct one, and the fit must stay near its PCA start."""
    Y = catches.poses.Y[:80].copy()
    rng = np.random.default_rng(4)
    Y[:, 3] = 0.99 + 1e-9 * rng.standard_normal(len(Y))  # the w entry of a quaternion that barely turns
    model = gplvm_ik.ScaledGPLVM(2, back_constraints="rbf").fit(Y, max_iters=30, seed=0)
    assert np.all(np.isfinite(model.X)) and np.max(np.abs(model.X)) < 10
    core = model.core
    K = reference.back_constraint_kernel(Y[:6], Y, core.back_constraint_weights, core.back_constraint_gamma)
    np.testing.assert_allclose(model.back_project(Y[:6]), K @ core.back_constraint_A, atol=1e-7)


@needs_cmu
def test_back_constraints_on_the_whole_body_of_two_rig_trials_fit_and_solve(tmp_path):
    """The issue's case, small: ``evaluate --method bc --joints full`` on two
    rig trials with the five goals stopped with "the objective is not finite
    at the starting point"; it must train and meet every goal."""
    out = tmp_path / "bc.json"
    r = subprocess.run([sys.executable, "-m", "gplvm_ik", "evaluate", "--method", "bc", "--joints", "full",
                        "--train", CMU / "006_02.bvh", CMU / "006_10.bvh", "--test", f"{CMU / '006_14.bvh'}:0-40",
                        "--max-train-frames", "150", "--max-iters", "20", "--quiet",
                        "--effectors", "right_hand,left_hand,head,right_foot,left_foot", "--json", out],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    test = json.loads(out.read_text())["tests"][0]
    assert test["goal_status"]["missed"] == 0
    assert np.isfinite(test["pose_err_deg"]["mean"])
