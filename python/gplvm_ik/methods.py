"""The methods a test path is solved with (``gplvm-ik evaluate --method``),
by name: what each needs (a ScaledGPLVM of some options, or no model) and
how it solves a path's goals. ``REGISTRY`` maps a name to its ``Method``;
``fit_model`` fits a method's model and ``solve_test`` solves a path with a
method. The command, the model selection and the examples read them here."""

from __future__ import annotations

import time
import types
from dataclasses import dataclass
from typing import Any, Callable, Dict, Mapping, Optional, Tuple

import numpy as np

from gplvm_ik.baselines import DLSSolver, NearestPoseSolver, OracleSolver
from gplvm_ik.goals import Goals
from gplvm_ik.hierarchical import HierarchicalGPLVM
from gplvm_ik.ik import IKSolver, TrajectoryResult
from gplvm_ik.mocap import PoseData, home_pose, mean_pose
from gplvm_ik.model import ScaledGPLVM


@dataclass(frozen=True)
class Problem:
    """A path for a method to solve: the goals' ``targets`` [T, E, 3] and
    ``orientations`` (name -> [T, 4]; None without orientation goals) along
    ``test`` (solved with its own skeleton) for ``effectors``; ``train`` the
    training poses, ``model`` the fitted model (None for a method without
    one); ``restarts`` the IK's (None: the method's default),
    ``velocity_from_previous`` the IK's rule for velocity columns (see
    IKSolver), ``progress`` a progress bar on stderr, ``bounds`` the bound
    keywords every solver takes (``root``, ``limits``, their margins,
    ``mm_per_unit``; see gplvm_ik.bounds; None: a free root, no limits);
    ``lookup_targets`` [T, E, 3] the positions the nearest-pose lookup
    compares (None: the targets; a missing-marker task looks up by the
    observed joints' positions, which are not position goals)."""
    model: Optional[ScaledGPLVM]
    train: PoseData
    test: PoseData
    effectors: Tuple[str, ...]
    targets: np.ndarray
    orientations: Optional[Dict[str, np.ndarray]]
    restarts: Optional[int] = None
    velocity_from_previous: bool = False
    progress: bool = False
    bounds: Optional[Mapping[str, Any]] = None
    lookup_targets: Optional[np.ndarray] = None

    @property
    def bound_options(self) -> Dict[str, Any]:
        """The bound keywords as a dict, empty for a free root and no limits."""
        return dict(self.bounds or {})


@dataclass(frozen=True)
class Method:
    """A method of solving test paths: its ``name``, ``solve`` (a Problem ->
    TrajectoryResult), ``model_options`` (the ScaledGPLVM keywords of the
    model it needs, e.g. ``{"back_constraints": "rbf"}``, or
    ``{"model": "hierarchical"}`` for a HierarchicalGPLVM; None: it needs no
    model), ``trainable`` (``gplvm-ik train --kind`` makes its model) and
    ``summary`` (the words the command's help gives it)."""
    name: str
    solve: Callable[[Problem], TrajectoryResult]
    model_options: Optional[Mapping[str, str]]
    trainable: bool
    summary: str = ""

    @property
    def needs_model(self) -> bool:
        """True when ``solve`` needs a fitted model (``model_options`` is not None)."""
        return self.model_options is not None


_METHODS: Dict[str, Method] = {}
REGISTRY: Mapping[str, Method] = types.MappingProxyType(_METHODS)  # name -> Method, in registration order


def _register(name: str, model_options: Optional[Mapping[str, str]] = None, *, trainable: Optional[bool] = None,
              summary: str = ""):
    """Registers the decorated ``solve(problem)`` as method ``name`` (trainable
    by default when it has a model)."""
    def register(solve: Callable[[Problem], TrajectoryResult]) -> Callable[[Problem], TrajectoryResult]:
        if name in _METHODS:
            raise ValueError(f"a method named {name} is registered already")
        options = None if model_options is None else types.MappingProxyType(dict(model_options))
        _METHODS[name] = Method(name, solve, options, model_options is not None if trainable is None else trainable,
                                summary)
        return solve
    return register


def _prior_ik(problem: Problem, default_restarts: int) -> TrajectoryResult:
    """IK with the learned pose prior (IKSolver) from the model's home."""
    if problem.model is None:
        raise ValueError("IK with the learned prior needs a fitted model")
    restarts = default_restarts if problem.restarts is None else problem.restarts
    solver = IKSolver(problem.model, problem.test.skeleton, list(problem.effectors), restarts=restarts,
                      velocity_from_previous=problem.velocity_from_previous, **problem.bound_options)
    return solver.solve_trajectory(problem.targets, progress=problem.progress, orientations=problem.orientations)


@_register("sgplvm", {}, summary="the default IK")
def _scaled_gplvm_ik(problem: Problem) -> TrajectoryResult:
    return _prior_ik(problem, default_restarts=2)


@_register("paper", {}, summary="restarts=0")  # the same model as sgplvm: the paper's method exactly
def _paper_ik(problem: Problem) -> TrajectoryResult:
    return _prior_ik(problem, default_restarts=0)


@_register("dls", summary="classical IK")
def _dls(problem: Problem) -> TrajectoryResult:  # from the home pose
    return DLSSolver(problem.test.skeleton, home_pose(problem.train), list(problem.effectors),
                     train_poses=problem.train.Y, **problem.bound_options).solve_trajectory(
        problem.targets, problem.orientations)


@_register("nn", summary="nearest training pose then DLS")
def _nearest_pose(problem: Problem) -> TrajectoryResult:
    return NearestPoseSolver(problem.train, problem.test.skeleton, list(problem.effectors),
                             **problem.bound_options).solve_trajectory(problem.targets, problem.orientations,
                                                                        lookup=problem.lookup_targets)


@_register("mean", summary="the mean training pose then DLS")
def _mean_pose(problem: Problem) -> TrajectoryResult:
    return DLSSolver(problem.test.skeleton, mean_pose(problem.train), list(problem.effectors),
                     train_poses=problem.train.Y, **problem.bound_options).solve_trajectory(
        problem.targets, problem.orientations)


# The other kinds of model, solved as sgplvm is.
for _name, _options, _summary in (("bc", {"back_constraints": "rbf"}, "back constraints"),
                                  ("gpdm", {"dynamics": "gpdm"}, ""),
                                  ("bgpdm", {"dynamics": "balanced"}, "balanced GPDM"),
                                  ("bc+gpdm", {"back_constraints": "rbf", "dynamics": "gpdm"}, ""),
                                  ("lle", {"topology": "lle"}, "the LLE topology prior"),  # method.md section 8
                                  ("bc+lle", {"back_constraints": "rbf", "topology": "lle"}, "")):
    _register(_name, _options, summary=_summary)(_scaled_gplvm_ik)


# The hierarchical GP-LVM (a latent space per body part under a root one),
# solved by the same IK over its latent vector z = [x_0, x_1, ..., x_P].
_register("hier", {"model": "hierarchical"}, summary="hierarchical GP-LVM: a latent space per body part")(
    _scaled_gplvm_ik)


@_register("oracle", {}, trainable=False,  # a diagnostic of a model, not a kind of one
           summary="diagnostic: the model's best pose, found knowing the truth")
def _oracle(problem: Problem) -> TrajectoryResult:
    return OracleSolver(problem.model, problem.test.skeleton, list(problem.effectors)).solve_trajectory(
        problem.targets, problem.test.Y, problem.orientations)


METHODS = tuple(_METHODS)
# What each method trains (keyword arguments of ScaledGPLVM; None: no model).
MODEL_KINDS = {name: None if m.model_options is None else dict(m.model_options) for name, m in _METHODS.items()}
# What `gplvm-ik train --kind` makes: every method with a model of its own.
TRAIN_KINDS = tuple(name for name, m in _METHODS.items() if m.trainable)


def lookup(name: str) -> Method:
    """The method registered as ``name``; ValueError naming the methods for an unknown one."""
    try:
        return _METHODS[name]
    except KeyError:
        raise ValueError(f"unknown method '{name}'; choose one of: {', '.join(_METHODS)}") from None


def fit_model(data: PoseData, latent_dim: int, max_iters: int, seed: int, progress: bool = True, **kind):
    """(a ScaledGPLVM of ``kind``, e.g. ``back_constraints="rbf"``, fitted to
    ``data``; seconds it took). ``model="hierarchical"`` makes a
    HierarchicalGPLVM instead (``latent_dim`` its root's q_0; its keywords,
    e.g. ``part_latent_dim``, in ``kind``)."""
    t0 = time.perf_counter()
    model: Any
    if kind.pop("model", "scaled") == "hierarchical":
        model = HierarchicalGPLVM(latent_dim=latent_dim, **kind)
    else:
        model = ScaledGPLVM(latent_dim=latent_dim, **kind)
    model.fit(data, max_iters=max_iters, seed=seed, progress=progress)
    return model, time.perf_counter() - t0


def solve_test(method: str, model, train: PoseData, test: PoseData, progress: bool = False,
               goals: Goals = Goals(), restarts: Optional[int] = None,
               velocity_from_previous: bool = False,
               bounds: Optional[Mapping[str, Any]] = None) -> Tuple[TrajectoryResult, np.ndarray]:
    """Solves the goals' path along ``test`` (its effectors' true positions,
    and orientations where asked; planted effectors held at their plant,
    ``Goals.targets``) with ``test``'s own skeleton and the registered
    ``method``; returns (result, targets [T, E + P, 3], in
    ``goals.solved_effectors``' order). ``restarts``:
    the IK's, for a learned method (default: 0 for paper, else 2);
    ``velocity_from_previous``: the IK's rule for velocity columns (see
    IKSolver); ``bounds`` the bound keywords of every solver (see
    Problem). ValueError for an unknown method, or no ``model`` for a
    method that needs one."""
    m = lookup(method)
    if m.needs_model and model is None:
        raise ValueError(f"method {method} needs a fitted model")
    targets = goals.targets(test)
    problem = Problem(model, train, test, tuple(goals.solved_effectors), targets, goals.orientations(test),
                      restarts, velocity_from_previous, progress, bounds)
    return m.solve(problem), targets
