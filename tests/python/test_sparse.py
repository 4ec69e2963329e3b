"""Sparse scaled GPLVMs (inducing points): the objective against the numpy
reference and central differences, Z = X against the exact model, the VFE
bound, and sparse models through fitting, files, IK, streams and the
command line, up to a 20,000-frame fit."""

import subprocess
import sys

import numpy as np
import pytest

import gplvm_ik
import reference
from finite_diff import central_gradient, relative_error
from gplvm_ik import datasets, evaluation
from gplvm_ik.baselines import DLSSolver
from gplvm_ik.mocap import PoseData

APPROXIMATIONS = ["vfe", "dtc", "fitc"]


def problem(rng, N=24, M=6, D=5):
    return dict(Y=rng.normal(scale=2.0, size=(N, D)), X=rng.normal(size=(N, 2)), alpha=rng.uniform(0.3, 2.0),
                beta=rng.uniform(5.0, 50.0), gamma=rng.uniform(0.3, 2.0), w=rng.uniform(0.3, 3.0, size=D)), \
        rng.normal(size=(M, 2))


@pytest.mark.parametrize("approximation", APPROXIMATIONS)
def test_the_objective_equals_the_numpy_reference(rng, approximation):
    for _ in range(3):
        p, Z = problem(rng)
        value, grads = gplvm_ik.sgplvm_objective(**p, Z=Z, approximation=approximation)
        assert value == pytest.approx(reference.sparse_objective(**p, Z=Z, approximation=approximation), rel=1e-9)
        assert set(grads) == {"X", "Z", "alpha", "beta", "gamma", "w"}
        assert grads["Z"].shape == Z.shape


@pytest.mark.parametrize("approximation", APPROXIMATIONS)
def test_every_gradient_matches_central_differences(rng, approximation):
    p, Z = problem(rng, N=18, M=5, D=4)
    _, g = gplvm_ik.sgplvm_objective(**p, Z=Z, approximation=approximation)

    def f(**changed):
        q = dict(p, **{k: v for k, v in changed.items() if k != "Z"})
        return gplvm_ik.sgplvm_objective(**q, Z=changed.get("Z", Z), approximation=approximation)[0]
    assert relative_error(g["X"], central_gradient(lambda X: f(X=X), p["X"])) < 1e-6
    assert relative_error(g["Z"], central_gradient(lambda Zn: f(Z=Zn), Z)) < 1e-6
    assert relative_error(g["w"], central_gradient(lambda w: f(w=w), p["w"])) < 1e-6
    for name in ("alpha", "beta", "gamma"):
        numeric = central_gradient(lambda v: f(**{name: float(v[0])}), np.array([p[name]]))[0]
        assert g[name] == pytest.approx(numeric, rel=1e-5, abs=1e-6), name


@pytest.mark.parametrize("approximation", APPROXIMATIONS)
def test_with_z_equal_to_x_every_approximation_is_the_exact_objective(rng, approximation):
    p, _ = problem(rng, N=16)
    p["X"] = 1.5 * p["X"]
    exact, ge = gplvm_ik.sgplvm_objective(**p)
    value, g = gplvm_ik.sgplvm_objective(**p, Z=p["X"].copy(), approximation=approximation)
    assert value == pytest.approx(exact, rel=1e-10)
    np.testing.assert_allclose(g["X"] + g["Z"], ge["X"], rtol=1e-6, atol=1e-6)


def test_the_variational_bound_is_never_below_the_exact_objective(rng):
    for M in (1, 2, 4, 8, 16):
        p, Z = problem(rng, N=30, M=M)
        exact, _ = gplvm_ik.sgplvm_objective(**p)
        vfe, _ = gplvm_ik.sgplvm_objective(**p, Z=Z, approximation="vfe")
        assert vfe >= exact - 1e-9 * abs(exact)


def test_bad_sparse_input_gives_clear_errors(rng):
    p, Z = problem(rng)
    with pytest.raises(ValueError, match="approximation must be one of 'vfe', 'dtc', 'fitc'; got 'sor'"):
        gplvm_ik.sgplvm_objective(**p, Z=Z, approximation="sor")
    with pytest.raises(ValueError, match=r"Z must be \[M, q\]"):
        gplvm_ik.sgplvm_objective(**p, Z=np.zeros((3, 3)))
    with pytest.raises(ValueError, match="inducing points cannot be combined"):
        gplvm_ik.ScaledGPLVM(2, inducing=10, back_constraints="rbf")
    with pytest.raises(ValueError, match="inducing must be a positive integer"):
        gplvm_ik.ScaledGPLVM(2, inducing=0)
    with pytest.raises(ValueError, match="inducing_init must be"):
        gplvm_ik.ScaledGPLVM(2, inducing=5, inducing_init="random")
    data = datasets.synthetic_catches(n_trials=2, seed=1).poses
    with pytest.raises(ValueError, match="more than the N"):
        gplvm_ik.ScaledGPLVM(2, inducing=len(data.Y) + 1).fit(data, max_iters=2)


@pytest.fixture(scope="module")
def catches():
    return datasets.synthetic_catches(n_trials=12, seed=2)


@pytest.fixture(scope="module")
def sparse_model(catches):
    train = gplvm_ik.PoseData.concatenate([catches.poses.trial(i) for i in range(11)])
    return gplvm_ik.ScaledGPLVM(2, inducing=40).fit(train, max_iters=120, seed=0)


def test_a_sparse_fit_is_deterministic_and_round_trips_through_its_file(sparse_model, catches, tmp_path):
    m = sparse_model
    assert m.is_sparse and m.Z.shape == (40, 2) and m.approximation == "vfe"
    train = gplvm_ik.PoseData.concatenate([catches.poses.trial(i) for i in range(11)])
    again = gplvm_ik.ScaledGPLVM(2, inducing=40).fit(train, max_iters=120, seed=0)
    np.testing.assert_array_equal(again.Z, m.Z)
    np.testing.assert_array_equal(again.X, m.X)
    m.save(tmp_path / "s.gplvm")
    back = gplvm_ik.ScaledGPLVM.load(tmp_path / "s.gplvm")
    assert back.is_sparse and back.inducing == 40 and back.approximation == "vfe"
    assert back.objective() == m.objective()
    mean, var = m.predict(m.X[:7])
    mean2, var2 = back.predict(m.X[:7])
    np.testing.assert_array_equal(mean, mean2)
    np.testing.assert_array_equal(var, var2)
    assert "inducing=40" in repr(back)
    # Prediction reproduces the training poses closely, with a small variance there.
    assert np.abs(mean - train.Y[:7]).max() < 0.05
    assert np.all(var < m.predict(m.X[:7] + 10.0)[1])


def test_ik_and_streams_take_a_sparse_model(sparse_model, catches):
    test = catches.poses.trial(11)
    targets = catches.skeleton.effector_positions(test.Y)
    solver = gplvm_ik.IKSolver(sparse_model, catches.skeleton)
    result = solver.solve_trajectory(targets)
    assert result.errors.max() < 1e-6 and result.converged_fraction == 1.0
    stream = solver.stream()
    stepped = [stream.step(t) for t in targets]
    np.testing.assert_array_equal(np.array([r.y for r in stepped]), result.Y)
    # The prior still helps: closer to the truth than classical IK from home.
    dls = DLSSolver(catches.skeleton, catches.home_pose).solve_trajectory(targets)
    ours = evaluation.pose_errors_deg(catches.skeleton, result.Y, test.Y).mean()
    assert ours < evaluation.pose_errors_deg(catches.skeleton, dls.Y, test.Y).mean()


def test_train_and_evaluate_take_inducing_points(tmp_path, catches):
    files = []
    for i in range(4):
        files.append(tmp_path / f"c{i}.bvh")
        catches.poses.trial(i).to_bvh(files[-1])
    run = [sys.executable, "-m", "gplvm_ik"]
    r = subprocess.run(run + ["train", "--bvh", *map(str, files[:3]), "--out", str(tmp_path / "m.gplvm"),
                              "--max-iters", "30", "--inducing", "16", "--approximation", "fitc", "--quiet"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    m = gplvm_ik.ScaledGPLVM.load(tmp_path / "m.gplvm")
    assert m.is_sparse and m.inducing == 16 and m.approximation == "fitc"
    r = subprocess.run(run + ["evaluate", "--train", *map(str, files[:3]), "--test", str(files[3]), "--method",
                              "sgplvm", "--inducing", "16", "--max-iters", "30", "--json", str(tmp_path / "e.json"),
                              "--quiet"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    r = subprocess.run(run + ["evaluate", "--train", *map(str, files[:3]), "--test", str(files[3]), "--method",
                              "bc", "--inducing", "16", "--json", str(tmp_path / "e.json")], capture_output=True,
                       text=True)
    assert r.returncode == 2 and "--inducing works with the plain model" in r.stderr


def _many_catches(n_trials: int, copies: int, seed: int) -> PoseData:
    """``copies`` x ``n_trials`` catches: the trials of synthetic_catches(n_trials),
    each copy of each trial with the whole body moved by a seeded few
    centimetres (distinct frames, the same motions), so that tens of
    thousands of frames cost a few seconds to make rather than a minute."""
    base = datasets.synthetic_catches(n_trials=n_trials, seed=seed).poses
    rng = np.random.default_rng(seed)
    Ys, trials = [], []
    for _ in range(copies):
        for a, b in base.trials:
            Y = base.Y[a:b].copy()
            Y[:, :3] += rng.normal(0.0, 0.05, 3)
            trials.append((sum(len(y) for y in Ys), sum(len(y) for y in Ys) + len(Y)))
            Ys.append(Y)
    return PoseData(Y=np.vstack(Ys), skeleton=base.skeleton, fps=base.fps, trials=trials, rig=base.rig,
                    sources=[f"copy {k} of {s}" for k in range(copies) for s in base.sources])


def test_a_20k_frame_fit_and_ik_with_it():
    """The scale sparse models are for: about 22,000 frames (500 catches)."""
    data = _many_catches(50, 10, seed=7)
    assert len(data.Y) > 20000 and len(data.trials) == 500
    model = gplvm_ik.ScaledGPLVM(2, inducing=200).fit(data, max_iters=12, seed=0)
    assert model.fit_iterations == 12 and np.all(np.isfinite(model.X)) and model.Z.shape == (200, 2)
    assert model.history[-1] < model.history[0]
    held_out = datasets.synthetic_catches(n_trials=1, seed=1234)
    targets = held_out.skeleton.effector_positions(held_out.poses.Y)
    result = gplvm_ik.IKSolver(model, held_out.skeleton).solve_trajectory(targets)
    assert result.errors.max() < 1e-6 and result.converged_fraction == 1.0


def test_the_cpp_host_reads_a_sparse_model_and_gives_pythons_answers(sparse_model, catches, tmp_path,
                                                                     consumer_binary):
    sparse_model.save(tmp_path / "model.gplvm")
    catches.skeleton.save(tmp_path / "skeleton.skel")
    targets = catches.skeleton.effector_positions(catches.poses.trial(11).Y)
    np.savetxt(tmp_path / "targets.csv", targets, delimiter=",", fmt="%.17g")
    subprocess.run([consumer_binary, "ik", str(tmp_path / "model.gplvm"), str(tmp_path / "skeleton.skel"),
                    str(tmp_path / "targets.csv"), str(tmp_path / "poses.csv")], check=True, capture_output=True)
    poses = np.loadtxt(tmp_path / "poses.csv", delimiter=",", ndmin=2)
    expected = gplvm_ik.IKSolver(sparse_model, catches.skeleton).solve_trajectory(targets)
    np.testing.assert_array_equal(poses[:, :2], expected.X)
    np.testing.assert_array_equal(poses[:, 2:], expected.Y)
    Xnew = sparse_model.X[:5] + 0.1
    np.savetxt(tmp_path / "x.csv", Xnew, delimiter=",", fmt="%.17g")
    subprocess.run([consumer_binary, "predict", str(tmp_path / "model.gplvm"), str(tmp_path / "x.csv"),
                    str(tmp_path / "out.csv")], check=True)
    out = np.loadtxt(tmp_path / "out.csv", delimiter=",", ndmin=2)
    mean, var = sparse_model.predict(Xnew)
    np.testing.assert_array_equal(out[:, :-1], mean)
    np.testing.assert_array_equal(out[:, -1], var)
