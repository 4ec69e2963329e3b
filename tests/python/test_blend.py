"""Style blending (IKSolver over several models with blend weights): the
blended density is the weighted sum of the models' L_IK with its exact
gradient; at s = 0 and s = 1 the answer is each model's own; it moves
continuously with s; bad blends are refused."""

import numpy as np
import pytest

import gplvm_ik
from gplvm_ik import _core, datasets
from gplvm_ik.ik import pose_objective

import solved_csv
from finite_diff import central_gradient, relative_error


@pytest.fixture(scope="module")
def styles():
    """Two models of one rig: catches of two generated catchers (other
    seeds, other latent dimensions), and held-out targets."""
    a = datasets.synthetic_catches(n_trials=5, seed=1)
    b = datasets.synthetic_catches(n_trials=5, seed=4)
    model_a = gplvm_ik.ScaledGPLVM(2).fit(a.poses, max_iters=120, progress=False)
    model_b = gplvm_ik.ScaledGPLVM(3).fit(b.poses, max_iters=120, progress=False)
    sk = a.skeleton
    test = datasets.synthetic_catches(n_trials=2, seed=9).poses.trial(1).Y[::4][:10]
    targets = sk.effector_positions(test, "right_hand")
    return model_a, model_b, sk, targets


def smooth(model):
    """The model with a smoother kernel (beta = 100, gamma = 1): a fitted
    one's sigma^2 floor of 1/beta ~ 1e-4 makes L ~ 1e6 near its data, where
    sigma^2's rounding swamps central differences."""
    core = model.core
    return gplvm_ik.ScaledGPLVM.from_parameters(core.Y, core.X, 1.0, 100.0, 1.0, np.asarray(model.w))


def test_the_blend_is_the_weighted_sum_of_the_models_densities_with_its_exact_gradient(styles, rng):
    model_a, model_b, sk, _ = styles
    model_a, model_b = smooth(model_a), smooth(model_b)
    for s in (0.3, 0.75):
        prior = _core.BlendPrior([model_a._pose_prior(), model_b._pose_prior()], [1 - s, s])
        assert prior.latent_dim == 5 and list(prior.offsets) == [0, 2]
        for _ in range(3):
            # Near each model's latent cloud, a pose near the blend's centre there.
            i, j = rng.integers(len(model_a.core.Y)), rng.integers(len(model_b.core.Y))
            z = np.concatenate([model_a.core.X[i], model_b.core.X[j]]) + 0.05 * rng.normal(size=5)
            y = model_a.core.Y[i].copy()
            y[prior.active] = prior.centre(z)[0] + 1e-2 * rng.normal(size=len(prior.active))
            value, gz, gy = prior.objective(z, y)
            va, gxa, gya = pose_objective(model_a, z[:2], y)
            vb, gxb, gyb = pose_objective(model_b, z[2:], y)
            np.testing.assert_allclose(value, (1 - s) * va + s * vb, rtol=1e-12)
            np.testing.assert_allclose(gz, np.concatenate([(1 - s) * gxa, s * gxb]), rtol=1e-10, atol=1e-12)
            np.testing.assert_allclose(gy, (1 - s) * gya + s * gyb, rtol=1e-10, atol=1e-12)
            num_z = central_gradient(lambda v: prior.objective(v, y)[0], z, 1e-5)
            assert relative_error(gz, num_z) < 1e-5
            num_y = central_gradient(lambda v: prior.objective(z, v)[0], y, 1e-6)
            assert relative_error(gy, num_y) < 1e-5
            # Its centre and precision: L's quadratic in y completes to them.
            m, c = prior.centre(z)
            ma, ca = model_a._pose_prior().centre(z[:2])
            mb, cb = model_b._pose_prior().centre(z[2:])
            np.testing.assert_allclose(c, (1 - s) * ca + s * cb, rtol=1e-12)
            np.testing.assert_allclose(m, ((1 - s) * ca * ma + s * cb * mb) / c, rtol=1e-12)


@pytest.mark.parametrize("formulation", ["reduced", "joint"])
def test_at_s_0_and_1_the_answer_is_each_models_own(styles, formulation):
    model_a, model_b, sk, targets = styles
    for s, model in ((0.0, model_a), (1.0, model_b)):
        alone = gplvm_ik.IKSolver(model, sk, formulation=formulation).solve_trajectory(targets)
        blended_solver = gplvm_ik.IKSolver([model_a, model_b], sk, blend=s, formulation=formulation)
        blended = blended_solver.solve_trajectory(targets)
        np.testing.assert_allclose(blended.Y, alone.Y, rtol=0, atol=1e-8)
        np.testing.assert_allclose(blended.X, alone.X, rtol=0, atol=1e-8)
        assert blended.statuses == alone.statuses
        parts = blended_solver.latent_parts(blended.X[-1])
        assert (parts[1] is None) == (s == 0.0) and (parts[0] is None) == (s == 1.0)


def test_the_answer_moves_continuously_with_s(styles):
    """Near the ends the answer is the end's; and at any s, a slider's
    nudge of s (warm-started from the answer there) moves the pose by about
    as much as the nudge. Between those points the answer can jump, where
    the local minimum the slider follows vanishes into a better one (the
    blend is not convex): continuity is local."""
    model_a, model_b, sk, targets = styles
    target = targets[5]
    ends = [gplvm_ik.IKSolver(m, sk, restarts=0).solve(target).y for m in (model_a, model_b)]
    scale = gplvm_ik.IKSolver(model_a, sk).scale
    spread = np.max(np.abs(ends[0] - ends[1]))
    assert spread > 0.1  # two styles: their answers differ
    for s, end in ((1e-7, ends[0]), (1 - 1e-7, ends[1])):
        y = gplvm_ik.IKSolver([model_a, model_b], sk, blend=s, restarts=0).solve(target).y
        assert np.max(np.abs(y - end)) < 1e-4, s
    nudge = 1e-3
    for s in (0.25, 0.5, 0.75):
        here = gplvm_ik.IKSolver([model_a, model_b], sk, blend=s).solve(target)
        assert here.status != "infeasible" and here.error < 1e-4 * scale
        assert np.max(np.abs(here.y - ends[0])) > 0.01 * spread and np.max(np.abs(here.y - ends[1])) > 0.01 * spread
        for t in (s - nudge, s + nudge):
            moved = gplvm_ik.IKSolver([model_a, model_b], sk, blend=t, restarts=0).solve(target, x0=here.x,
                                                                                           y0=here.y)
            assert np.max(np.abs(moved.y - here.y)) < 20 * nudge * spread, (s, t)


def test_blended_ik_meets_its_goals_along_a_path(styles):
    model_a, model_b, sk, targets = styles
    solver = gplvm_ik.IKSolver([model_a, model_b], sk, blend=[0.4, 0.6])
    assert solver.blend == pytest.approx((0.4, 0.6)) and solver.latent_dim == 5
    r = solver.solve_trajectory(targets)
    assert not r.missed.any()
    assert np.max(r.errors) < 1e-4 * solver.scale
    assert r.X.shape == (len(targets), 5)
    stream = solver.stream()
    first = stream.step(targets[0])
    np.testing.assert_array_equal(first.y, r.Y[0])


def test_bad_blends_are_refused(styles):
    model_a, model_b, sk, _ = styles
    with pytest.raises(ValueError, match="blends two models"):
        gplvm_ik.IKSolver([model_a, model_b, model_a], sk, blend=0.5)
    with pytest.raises(ValueError, match=r"in \[0, 1\]"):
        gplvm_ik.IKSolver([model_a, model_b], sk, blend=1.5)
    with pytest.raises(ValueError, match="one weight per model"):
        gplvm_ik.IKSolver([model_a, model_b], sk, blend=[1.0])
    with pytest.raises(ValueError, match="not all 0"):
        gplvm_ik.IKSolver([model_a, model_b], sk, blend=[0.0, 0.0])
    with pytest.raises(ValueError, match=">= 0"):
        gplvm_ik.IKSolver([model_a, model_b], sk, blend=[-0.5, 1.5])
    with pytest.raises(ValueError, match="sequence of models"):
        gplvm_ik.IKSolver(model_a, sk, blend=0.5)
    with pytest.raises(ValueError, match="not a fitted model"):
        gplvm_ik.IKSolver([model_a, "model.gplvm"], sk)
    narrow = gplvm_ik.ScaledGPLVM(2).fit(model_a.core.Y[:, :-4], max_iters=5, progress=False)
    with pytest.raises(ValueError, match="different widths"):
        gplvm_ik.IKSolver([model_a, narrow], sk)


def test_solve_blends_two_model_files(catch_files, catch_model_file, tmp_path):
    """gplvm-ik solve --blend-model B --blend S: S = 0 writes the first
    model's answer, S = 1 the second's, between them neither; a blend model
    of another rig or an S outside [0, 1] is refused (exit 2, nothing
    written)."""
    from gplvm_ik.cli import main
    other = tmp_path / "other.gplvm"
    assert main(["train", "--bvh", *map(str, catch_files[1:]), "--latent-dim", "3", "--out", str(other),
                 "--max-iters", "30", "--quiet"]) == 0
    bvh = str(catch_files[0])

    def solve(out, *extra):
        code = main(["solve", "--model", str(catch_model_file), "--bvh", bvh, "--out", str(tmp_path / out),
                     "--quiet", *extra])
        return code, tmp_path / f"{out}.csv"

    def poses(path, model):  # the pose columns, after the model's latent ones
        return solved_csv.poses(path)[:, model.latent_dim:]

    first = gplvm_ik.ScaledGPLVM.load(catch_model_file)
    second = gplvm_ik.ScaledGPLVM.load(other)
    assert solve("a")[0] == 0
    assert main(["solve", "--model", str(other), "--bvh", bvh, "--out", str(tmp_path / "b"), "--quiet"]) == 0
    code, s0 = solve("s0", "--blend-model", str(other), "--blend", "0")
    assert code == 0
    np.testing.assert_allclose(poses(s0, first), poses(tmp_path / "a.csv", first), atol=1e-8)
    code, s1 = solve("s1", "--blend-model", str(other), "--blend", "1")
    assert code == 0
    np.testing.assert_allclose(solved_csv.poses(s1)[:, second.latent_dim:], poses(tmp_path / "b.csv", second),
                               atol=1e-8)
    code, half = solve("half", "--blend-model", str(other))
    assert code == 0
    y = solved_csv.poses(half)[:, first.latent_dim + second.latent_dim:]
    assert np.max(np.abs(y - poses(tmp_path / "a.csv", first))) > 1e-4
    assert np.max(np.abs(y - poses(tmp_path / "b.csv", second))) > 1e-4
    assert solve("bad", "--blend-model", str(other), "--blend", "1.5")[0] == 2
    assert not (tmp_path / "bad.csv").exists()
    assert solve("alone", "--blend", "0.3")[0] == 2  # a weight without a second model is refused, not ignored
    assert not (tmp_path / "alone.csv").exists()
