"""The hierarchical GP-LVM through the binding: its objective against a slow
numpy reference, its gradient against central differences, the fit, the
file, and the parts found from a real rig (the CMU trials in ../shared)."""

import numpy as np
import pytest

import gplvm_ik
from gplvm_ik import HierarchicalGPLVM, ScaledGPLVM, _core, body_parts, cli, load_bvh, load_model
from gplvm_ik.cli.files import load_model as cli_load_model
from gplvm_ik.model_rig import ModelRig

import reference
from conftest import SHARED
from finite_diff import central_gradient

CMU = SHARED / "data" / "cmu" / "006_02.bvh"
needs_cmu = pytest.mark.skipif(not CMU.is_file(), reason=f"the CMU trials are not here ({CMU})")

# Poses [N, 7] of three parts, column 3 constant.
PARTS = {"torso": [0, 3], "right_arm": [1, 2, 4], "left_arm": [5, 6]}
DIMS = {"torso": 1, "right_arm": 2, "left_arm": 2}


def poses(n=14, seed=0):
    rng = np.random.default_rng(seed)
    a, b = rng.normal(size=(2, n))
    Y = np.stack([np.sin(a), np.cos(b), a * b, np.full(n, 0.5), np.tanh(a + b), 0.3 * a - b, np.sin(a - b)], 1)
    Y[:, [0, 1, 2, 4, 5, 6]] += 0.05 * rng.normal(size=(n, 6))
    return Y


def options(root_beta=100.0):
    o = _core.HierarchicalFitOptions()
    o.parts = list(PARTS.items())
    o.part_latent_dims = [DIMS[p] for p in PARTS]
    o.root_latent_dim = 2
    o.root_beta = root_beta
    return o


def slow_objective(Y, theta, o):
    """sum_i [L_GP(Y_i | X_i) - 1/2 |X_i|^2] + L_GP(X_leaf | X_0, alpha_0, beta_0, gamma_0, w = 1), with
    theta = [vec X_0, per part (vec X_i, log alpha, log beta, log gamma, log w_i), log gamma_0] (vec column-major)."""
    N = len(Y)
    X0 = theta[:2 * N].reshape(2, N).T
    off, total, leaf = 2 * N, 0.0, []
    for (name, cols), q in zip(o.parts, o.part_latent_dims):
        active = [c for c in cols if c != 3]  # the constant column is left out
        X = theta[off:off + N * q].reshape(q, N).T
        off += N * q
        alpha, beta, gamma = np.exp(theta[off:off + 3])
        off += 3
        w = np.exp(theta[off:off + len(active)])
        off += len(active)
        total += reference.sgplvm_objective(Y[:, active], X, alpha, beta, gamma, w) - 0.5 * np.sum(X ** 2)
        leaf.append(X)
    Xl = np.hstack(leaf)
    return total + reference.sgplvm_objective(Xl, X0, o.root_alpha, o.root_beta, np.exp(theta[off]),
                                              np.ones(Xl.shape[1]))


def test_objective_matches_the_slow_reference():
    Y, o = poses(), options()
    f = _core.HierarchicalObjective(Y, o)
    rng = np.random.default_rng(1)
    for _ in range(3):
        theta = f.initial_theta + 0.3 * rng.normal(size=f.initial_theta.size)
        want = slow_objective(Y, theta, o)
        assert f.value(theta) == pytest.approx(want, rel=1e-9)
        assert f.value_and_gradient(theta)[0] == pytest.approx(want, rel=1e-9)


def test_gradient_matches_central_differences():
    Y, o = poses(12, seed=2), options()
    f = _core.HierarchicalObjective(Y, o)
    rng = np.random.default_rng(3)
    theta = f.initial_theta + 0.3 * rng.normal(size=f.initial_theta.size)
    _, g = f.value_and_gradient(theta)
    num = central_gradient(f.value, theta)
    np.testing.assert_allclose(g, num, rtol=1e-5, atol=1e-5 * np.abs(num).max())


@pytest.mark.parametrize("approximation", ["vfe", "dtc", "fitc"])
def test_sparse_gradient_matches_central_differences(approximation):
    Y, o = poses(12, seed=7), options()
    o.inducing, o.approximation = 4, approximation
    f = _core.HierarchicalObjective(Y, o)
    rng = np.random.default_rng(8)
    theta = f.initial_theta + 0.3 * rng.normal(size=f.initial_theta.size)
    value, g = f.value_and_gradient(theta)
    assert value == pytest.approx(f.value(theta), rel=1e-12)
    num = central_gradient(f.value, theta)
    np.testing.assert_allclose(g, num, rtol=1e-5, atol=1e-5 * np.abs(num).max())


def test_sparse_fit_saves_and_loads(tmp_path):
    Y = poses(40, seed=9)
    m = HierarchicalGPLVM(part_latent_dim=DIMS, parts=PARTS, inducing=10, approximation="fitc").fit(
        Y, max_iters=60, seed=0, progress=False)
    assert m.is_sparse and m.history[-1] < m.history[0]
    for name, model in m.part_models.items():
        assert model.Z.shape == (10, DIMS[name]) and 0.1 < model.X.std() < 10.0
    m.save(tmp_path / "s.gplvm")
    back = load_model(tmp_path / "s.gplvm")
    assert back.inducing == 10 and back.approximation == "fitc" and "inducing=10, approximation='fitc'" in repr(back)
    np.testing.assert_array_equal(back.predict(m.root_latent), m.predict(m.root_latent))
    with pytest.raises(ValueError, match="inducing must be a positive integer"):
        HierarchicalGPLVM(inducing=0)
    with pytest.raises(ValueError, match="approximation"):
        HierarchicalGPLVM(approximation="exact")


def test_fit_lowers_the_objective_without_collapsing_and_is_deterministic():
    Y = poses(30, seed=4)
    start = _core.HierarchicalObjective(Y, options()).value(_core.HierarchicalObjective(Y, options()).initial_theta)
    a = HierarchicalGPLVM(part_latent_dim=DIMS, parts=PARTS).fit(Y, max_iters=100, seed=5, progress=False)
    b = HierarchicalGPLVM(part_latent_dim=DIMS, parts=PARTS).fit(Y, max_iters=100, seed=5, progress=False)
    assert a.history[-1] < start - 1.0
    assert a.objective() == pytest.approx(a.history[-1], rel=1e-9)
    np.testing.assert_array_equal(a.latent, b.latent)
    np.testing.assert_array_equal(a.history, b.history)
    for name, cols in a.parts:
        X = a.part_models[name].X
        assert 0.1 < X.std() < 10.0, name
    assert a.latent.shape == (30, 2 + 5) and a.core.latent_dim == 7
    np.testing.assert_array_equal(a.latent[:, :2], a.root_latent)
    np.testing.assert_array_equal(a.Y, Y)
    pred = a.predict(a.root_latent)
    assert pred.shape == (30, 7) and np.all(pred[:, 3] == 0.5)
    assert np.linalg.norm(pred - Y) < 0.6 * np.linalg.norm(Y - Y.mean(0))
    assert a.predict(a.root_latent[0]).shape == (7,)
    assert "HierarchicalGPLVM(latent_dim=2, N=30, D=7" in repr(a)


def test_save_load_round_trips_and_either_loader_names_the_other(tmp_path):
    Y = poses(16, seed=6)
    m = HierarchicalGPLVM(part_latent_dim=DIMS, parts=PARTS).fit(Y, max_iters=10, sequences=[(0, 9), (9, 16)],
                                                                 progress=False)
    path = tmp_path / "h.gplvm"
    m.save(path)
    back = HierarchicalGPLVM.load(path)
    np.testing.assert_array_equal(back.latent, m.latent)
    assert back.parts == m.parts and back.sequences == [(0, 9), (9, 16)]
    X0 = np.random.default_rng(0).normal(size=(4, 2))
    np.testing.assert_array_equal(back.predict(X0), m.predict(X0))
    assert back.part_latent_dim == DIMS
    assert isinstance(load_model(path), HierarchicalGPLVM)
    with pytest.raises(ValueError, match="hierarchical GP-LVM.*HierarchicalGPLVM.load or gplvm_ik.load_model"):
        ScaledGPLVM.load(path)
    flat = tmp_path / "flat.gplvm"
    ScaledGPLVM().fit(Y, max_iters=5, progress=False).save(flat)
    assert isinstance(load_model(flat), ScaledGPLVM)
    with pytest.raises(ValueError, match="holds a scaled GPLVM.*ScaledGPLVM.load"):
        HierarchicalGPLVM.load(flat)


@pytest.mark.parametrize("parts, message", [
    ({"torso": [0, 3], "right_arm": [1, 2, 4, 5], "left_arm": [5, 6]},
     "column 5 is in both part 'right_arm' and part 'left_arm'"),
    ({"torso": [0, 3], "right_arm": [1, 2, 4], "left_arm": [5]}, "column 6 .* is in no part"),
    ({"torso": [0, 3], "right_arm": [1, 2, 4], "left_arm": [5, 6, 9]}, "outside the pose's D = 7"),
    ({"torso": [0, 1, 2, 4, 5, 6], "still": [3]}, "part 'still' has no varying column"),
])
def test_bad_column_parts_are_refused_naming_the_problem(parts, message):
    with pytest.raises(ValueError, match=message):
        HierarchicalGPLVM(parts=parts).fit(poses(), max_iters=1, progress=False)


def test_bad_options_are_refused():
    with pytest.raises(ValueError, match="root_beta"):
        HierarchicalGPLVM(root_beta=0)
    with pytest.raises(ValueError, match="root_latent_dim"):
        HierarchicalGPLVM(latent_dim=0)
    with pytest.raises(ValueError, match="part_latent_dim names elbow"):
        HierarchicalGPLVM(part_latent_dim={"elbow": 2}, parts=PARTS).fit(poses(), max_iters=1, progress=False)
    with pytest.raises(ValueError, match="bare poses needs parts"):
        HierarchicalGPLVM().fit(poses(), max_iters=1, progress=False)


@pytest.fixture(scope="module")
def cmu_motion():
    if not CMU.is_file():
        pytest.skip(f"the CMU trials are not here ({CMU})")
    return load_bvh(CMU)


@needs_cmu
def test_parts_from_a_real_rig(cmu_motion):
    full = cmu_motion.to_features(fps=15, joints="full")
    rig = ModelRig.of(full.skeleton, full.fps)
    parts = body_parts(rig)
    assert [name for name, _ in parts] == ["torso", "right_arm", "left_arm", "right_leg", "left_leg"]
    cols = sorted(c for _, cs in parts for c in cs)
    assert cols == list(range(rig.feature_dim))
    names = full.skeleton.feature_names()
    by_part = {name: {names[c].split(".")[0] for c in cs} for name, cs in parts}
    root = rig.joint_names[0]
    assert root in by_part["torso"] and any("Head" in j for j in by_part["torso"])
    assert all("R_" in j or "Right" in j for j in by_part["right_arm"]), by_part["right_arm"]
    assert all("L_" in j or "Left" in j for j in by_part["left_arm"]), by_part["left_arm"]
    assert any("Thigh" in j for j in by_part["right_leg"]) and any("Thigh" in j for j in by_part["left_leg"])
    assert "CC_Base_Pelvis" in by_part["torso"]  # both legs hang from it: the torso's, not one leg's

    upper = cmu_motion.to_features(fps=15, joints="upper")
    parts = body_parts(ModelRig.of(upper.skeleton, upper.fps))
    assert [name for name, _ in parts] == ["torso", "right_arm"]

    # Velocity columns go with their joint.
    vel = cmu_motion.to_features(fps=15, joints="upper", velocities=True)
    vrig = ModelRig.of(vel.skeleton, vel.fps)
    vparts = dict(body_parts(vrig))
    for name, cs in parts:
        assert vparts[name] == sorted(cs + [c + vrig.pose_dim for c in cs])


@needs_cmu
def test_explicit_joint_parts_are_checked(cmu_motion):
    data = cmu_motion.to_features(fps=15, joints="upper")
    rig = ModelRig.of(data.skeleton, data.fps)
    auto = body_parts(rig)
    arm = [j for j in rig.rotated_joints if j not in {data.skeleton.feature_names()[c].split(".")[0]
                                                       for c in dict(auto)["torso"]}]
    rest = [j for j in rig.rotated_joints if j not in arm]
    assert body_parts(rig, {"body": rest, "arm": arm}) == [("body", dict(auto)["torso"]),
                                                            ("arm", dict(auto)["right_arm"])]
    with pytest.raises(ValueError, match=f"in none: {arm[-1]}"):
        body_parts(rig, {"body": rest, "arm": arm[:-1]})
    with pytest.raises(ValueError, match=f"joint '{arm[0]}' is in both part 'body' and part 'arm'"):
        body_parts(rig, {"body": rest + arm[:1], "arm": arm})
    with pytest.raises(ValueError, match="'Nose', not a joint of this rig"):
        body_parts(rig, {"body": rest + ["Nose"], "arm": arm})


@needs_cmu
def test_fit_on_a_real_rig_keeps_its_rig_and_does_not_collapse(cmu_motion, tmp_path):
    data = cmu_motion.to_features(fps=15, joints="upper")
    m = HierarchicalGPLVM().fit(data, max_iters=60, seed=0, progress=False)
    assert m.history[-1] < m.history[0]
    assert [n for n, _ in m.parts] == ["torso", "right_arm"]
    assert m.rig is not None and m.rig.feature_dim == data.Y.shape[1]
    for name, model in m.part_models.items():
        assert 0.1 < model.X.std() < 10.0, name
    m.save(tmp_path / "h.gplvm")
    back = gplvm_ik.load_model(tmp_path / "h.gplvm")
    assert back.rig == m.rig


def test_train_kind_hier_takes_part_latent_dim_and_the_commands_load_either_kind(catch_files, tmp_path, capsys):
    out = tmp_path / "h.gplvm"
    code = cli.main(["train", "--bvh", *map(str, catch_files[:2]), "--kind", "hier", "--part-latent-dim", "3",
                     "--latent-dim", "2", "--max-iters", "10", "--out", str(out), "--quiet"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert "trained a hier model (q = 2)" in captured.out and "; L = " in captured.out
    model = cli_load_model(out, "solve")
    assert isinstance(model, HierarchicalGPLVM) and model.rig is not None
    assert [(p.name, p.model.latent_dim) for p in model.core.parts] == [("torso", 3), ("right_arm", 3)]
    for args, message in ((["--kind", "sgplvm", "--part-latent-dim", "3"], "--part-latent-dim applies to the "
                           "hierarchical model (--kind hier)"),
                          (["--kind", "hier", "--part-latent-dim", "0"], "--part-latent-dim must be >= 1")):
        code = cli.main(["train", "--bvh", str(catch_files[0]), *args, "--out", str(tmp_path / "x.gplvm"),
                         "--quiet"])
        assert code == 2 and message in capsys.readouterr().err
    code = cli.main(["train", "--bvh", *map(str, catch_files[:2]), "--kind", "hier", "--inducing", "12",
                     "--max-iters", "5", "--out", str(tmp_path / "s.gplvm"), "--quiet"])
    assert code == 0, capsys.readouterr().err
    sparse = load_model(tmp_path / "s.gplvm")
    assert sparse.is_sparse and all(p.model.inducing.shape[0] == 12 for p in sparse.core.parts)
