"""IK under a hierarchical GP-LVM: its pose density (each part's L_IK on
its columns without the part's unit prior, plus the root's L_IK of the
leaf latent points) with its exact gradient, and every solver over it:
both formulations, paths, streams, the reach stage, bounds, blends, the
oracle; the answers meet their goals."""

import numpy as np
import pytest

import gplvm_ik
from gplvm_ik import _core, datasets
from gplvm_ik.baselines import OracleSolver
from gplvm_ik.ik import pose_objective

from finite_diff import central_gradient, relative_error


@pytest.fixture(scope="module")
def catches():
    """A hierarchical model of generated catches (its parts from the
    catcher's rig: torso and right arm), a flat one, held-out targets."""
    data = datasets.synthetic_catches(n_trials=5, seed=1)
    sk = data.skeleton.with_effectors(["head"])
    poses = gplvm_ik.PoseData(Y=data.poses.Y, skeleton=sk, fps=data.poses.fps, trials=data.trials)
    hier = gplvm_ik.HierarchicalGPLVM(2).fit(poses, max_iters=120, progress=False)
    flat = gplvm_ik.ScaledGPLVM(2).fit(poses, max_iters=120, progress=False)
    test = datasets.synthetic_catches(n_trials=2, seed=9).poses.trial(1).Y[::3][:12]
    effectors = ["right_hand", "head"]
    targets = np.stack([sk.effector_positions(test, e) for e in effectors], axis=1)
    return hier, flat, sk, effectors, targets, test


def _wrapped(core):
    m = gplvm_ik.ScaledGPLVM(latent_dim=core.latent_dim)
    m._model = core
    return m


def smooth(core):
    """The hierarchical model (a core one) with a moderate noise (beta = 50
    for every GP, as test_ik's gradient check): a fitted one's is tiny, L
    stiff and sigma^2 = kxx - k^T K^-1 k cancels to ~1e-7 relative, more than
    central differences can resolve."""
    def moderate(m):
        return _core.ScaledGplvm(m.Y, m.X, _core.KernelParams(m.alpha, 50.0, m.gamma), m.w)
    parts = [_core.HierarchicalPart(p.name, list(p.columns), moderate(p.model)) for p in core.parts]
    return _core.HierarchicalGplvm(parts, moderate(core.root))


def reference_objective(core, z, y):
    """The density from the flat L_IK of each GP (pose_objective): each
    part's on its columns less 1/2 |x_i|^2, and the root's on the leaf
    latents."""
    q0 = core.root.latent_dim
    value, at = 0.0, q0
    for part in core.parts:
        q = part.model.latent_dim
        x = z[at:at + q]
        v, _, _ = pose_objective(_wrapped(part.model), x, y[np.asarray(part.columns)])
        value += v - 0.5 * x @ x
        at += q
    v, _, _ = pose_objective(_wrapped(core.root), z[:q0], z[q0:])
    return value + v


def test_the_hierarchical_density_and_its_gradient(catches, rng):
    hier, _, sk, _, _, _ = catches
    core = smooth(hier.core)
    prior = _core.HierarchicalPrior(core)
    assert prior.latent_dim == core.latent_dim == core.root.latent_dim + sum(p.model.latent_dim for p in core.parts)
    latent, Y = np.asarray(core.latent), np.asarray(core.Y)
    for _ in range(4):
        i = rng.integers(len(Y))
        z = latent[i] + 0.05 * rng.normal(size=prior.latent_dim)
        y = Y[i].copy()
        m, c = prior.centre(z)
        y[prior.active] = m + 0.3 * rng.normal(size=len(prior.active)) / np.sqrt(c * 50.0)  # whitened noise
        value, gz, gy = prior.objective(z, y)
        np.testing.assert_allclose(value, reference_objective(core, z, y), rtol=1e-10, atol=1e-9)
        assert relative_error(gz, central_gradient(lambda v: prior.objective(v, y)[0], z, 1e-5)) < 1e-6
        assert relative_error(gy, central_gradient(lambda v: prior.objective(z, v)[0], y, 1e-5)) < 1e-6


@pytest.mark.parametrize("formulation", ["reduced", "joint"])
def test_ik_under_the_hierarchical_model_meets_its_goals(catches, formulation):
    hier, flat, sk, effectors, targets, truth = catches
    solver = gplvm_ik.IKSolver(hier, sk, effectors, formulation=formulation)
    assert solver.latent_dim == hier.core.latent_dim
    r = solver.solve_trajectory(targets)
    assert not r.missed.any() and np.max(r.errors) < 1e-4 * solver.scale
    assert r.X.shape == (len(targets), hier.core.latent_dim)
    assert np.all(np.isfinite(r.objectives))
    # A stream over the path gives the path's answers, exactly.
    stream = solver.stream()
    for t in range(3):
        np.testing.assert_array_equal(stream.step(targets[t]).y, r.Y[t])
    # The pose is a plausible one: as near the truth as the flat prior's, within reason.
    flat_r = gplvm_ik.IKSolver(flat, sk, effectors, formulation=formulation).solve_trajectory(targets)
    err = np.mean(np.abs(r.Y - truth)), np.mean(np.abs(flat_r.Y - truth))
    assert err[0] < 3 * err[1] + 1e-3, err


def test_the_oracle_and_blends_take_a_hierarchical_model(catches):
    hier, flat, sk, effectors, targets, truth = catches
    oracle = OracleSolver(hier, sk, effectors).solve_trajectory(targets, truth)
    ik = gplvm_ik.IKSolver(hier, sk, effectors).solve_trajectory(targets)
    # The oracle knows the truth: its poses are at least about as near it.
    assert np.mean(np.abs(oracle.Y - truth)) <= 1.5 * np.mean(np.abs(ik.Y - truth)) + 1e-6
    alone = gplvm_ik.IKSolver(hier, sk, effectors).solve_trajectory(targets)
    blended = gplvm_ik.IKSolver([hier, flat], sk, effectors, blend=0.0).solve_trajectory(targets)
    np.testing.assert_allclose(blended.Y, alone.Y, atol=1e-8)
    half = gplvm_ik.IKSolver([hier, flat], sk, effectors, blend=0.5).solve_trajectory(targets)
    assert not half.missed.any()


def test_bounds_and_a_fixed_root_hold_under_the_hierarchical_model(catches):
    hier, _, sk, effectors, targets, _ = catches
    solver = gplvm_ik.IKSolver(hier, sk, effectors, root="fixed")
    x0, y0 = solver.start()
    r = solver.solve(targets[0], x0, y0)
    root = [c for c in range(sk.feature_dim) if sk.feature_names()[c].startswith(sk.joint_names[0] + ".")]
    np.testing.assert_allclose(r.y[root], y0[root], atol=1e-12)


def test_ik_under_a_sparse_hierarchical_model_meets_its_goals(catches):
    _, _, sk, effectors, targets, _ = catches
    data = datasets.synthetic_catches(n_trials=5, seed=1)
    poses = gplvm_ik.PoseData(Y=data.poses.Y, skeleton=sk, fps=data.poses.fps, trials=data.trials)
    sparse = gplvm_ik.HierarchicalGPLVM(2, inducing=20).fit(poses, max_iters=60, progress=False)
    assert all(p.model.is_sparse for p in sparse.core.parts) and sparse.core.root.is_sparse
    solver = gplvm_ik.IKSolver(sparse, sk, effectors)
    r = solver.solve_trajectory(targets)
    assert not r.missed.any() and np.max(r.errors) < 1e-4 * solver.scale
