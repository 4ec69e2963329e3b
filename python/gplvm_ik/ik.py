"""Inverse kinematics with the learned pose prior (method.md sections 3-4),
a thin layer over the C++ ``gplvm_ik::IkSolver`` (NLopt SLSQP)."""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import List, Optional, Sequence

import numpy as np

from gplvm_ik import _core
from gplvm_ik._arrays import as_float, as_matrix, as_vector
from gplvm_ik._goal_arrays import as_frame_goals, as_orientations, as_targets
from gplvm_ik._progress import ProgressBar
from gplvm_ik.model import ScaledGPLVM
from gplvm_ik.bounds import LIMIT_MARGIN, ROOT_MARGIN, ROOT_PAD_MM, check_limits, root_pad
from gplvm_ik.skeleton import Skeleton


@dataclass
class IKResult:
    """One solved pose: latent point ``x`` [q], pose ``y`` [D], ``error`` (the
    largest effector distance to its target, file units), ``status``
    ("converged", "roundoff", "max_iterations", "infeasible", "deadline":
    the budget cut the search short, the goals are met, or "reached": the
    goals lay beyond the model's pose bounds and damped least squares
    carried the learned answer to them, met), ``iterations``
    (objective evaluations), ``objective`` (L_IK, plus the dynamics prior on
    a path), ``seconds``,
    ``orientation_error`` (largest angle to an orientation goal, radians)."""
    x: np.ndarray
    y: np.ndarray
    error: float
    status: str
    iterations: int
    objective: float
    seconds: float
    orientation_error: float = 0.0


    @classmethod
    def _from_core(cls, r) -> "IKResult":
        """From a ``_core.IkResult`` (the C++ ``gplvm_ik::IkResult``), by its fields' names."""
        return cls(np.asarray(r.x), np.asarray(r.y), float(r.error), r.status, int(r.iterations),
                   float(r.objective), float(r.seconds), float(r.orientation_error))


@dataclass
class TrajectoryResult:
    """Solved frames: ``X`` [T, q], ``Y`` [T, D], ``errors`` [T] (largest
    effector distance per frame), ``statuses`` [T], ``iterations`` [T]
    (objective evaluations), ``objectives`` [T] (L_IK; NaN for methods
    without one), ``ms_per_frame`` [T].

    Where each frame's time went: ``model_ms`` [T] in the GP (k(x), K^-1 k,
    f, sigma^2 and L_IK's gradient; 0 without a learned model),
    ``kinematics_ms`` [T] in FK, Jacobians and the pose projection, the rest
    in SLSQP's own work; ``projection_iterations`` [T] Gauss-Newton
    iterations of the reduced formulation's pose projections."""
    X: np.ndarray
    Y: np.ndarray
    errors: np.ndarray
    statuses: List[str]
    iterations: np.ndarray
    objectives: np.ndarray
    ms_per_frame: np.ndarray
    orientation_errors: Optional[np.ndarray] = None
    model_ms: Optional[np.ndarray] = None
    kinematics_ms: Optional[np.ndarray] = None
    projection_iterations: Optional[np.ndarray] = None

    _FIELDS = ("X", "Y", "errors", "statuses", "iterations", "objectives", "ms_per_frame", "orientation_errors",
               "model_ms", "kinematics_ms", "projection_iterations")

    @classmethod
    def _from_core(cls, r) -> "TrajectoryResult":
        return cls(X=np.asarray(r.X), Y=np.asarray(r.Y), errors=np.asarray(r.errors),
                   statuses=list(r.statuses), iterations=np.asarray(r.iterations),
                   objectives=np.asarray(r.objectives), ms_per_frame=np.asarray(r.seconds) * 1e3,
                   orientation_errors=np.asarray(r.orientation_errors),
                   model_ms=np.asarray(r.model_seconds) * 1e3, kinematics_ms=np.asarray(r.kinematics_seconds) * 1e3,
                   projection_iterations=np.asarray(r.projection_iterations))

    @classmethod
    def concatenate(cls, parts: Sequence["TrajectoryResult"]) -> "TrajectoryResult":
        """The frames of several results, in order, as one result (a field any part lacks is None)."""
        def joined(f):
            if f == "statuses":
                return sum((p.statuses for p in parts), [])
            values = [getattr(p, f) for p in parts]
            return None if any(v is None for v in values) else np.concatenate(values)
        return cls(*(joined(f) for f in cls._FIELDS))

    @property
    def missed(self) -> np.ndarray:
        """True for each frame [T] that missed a hard goal (its status is
        ``"infeasible"``, a hard goal farther from its target than the
        solver's tolerance; ``gplvm_ik.frame_status`` says more)."""
        return np.array([s == "infeasible" for s in self.statuses], dtype=bool)

    @property
    def converged_fraction(self) -> float:
        """Share of the frames that met their hard goals (not ``missed``; 0 for no frames)."""
        return float(1.0 - np.mean(self.missed)) if self.statuses else 0.0


class IKSolver:
    """Solves for the most likely pose under the model that puts the
    effectors on their targets.

    ``model`` a fitted ScaledGPLVM or HierarchicalGPLVM (whose answers' x
    is then its whole latent vector [x_0, x_1, ..., x_P]), ``skeleton`` the Skeleton whose pose
    layout the model was trained on (its bone lengths may differ: a test
    subject's own skeleton; a skeleton of another rig or pose layout than
    the model's ``rig`` is a ValueError naming the first difference),
    ``effectors`` the goals' effector names.

    Style blending (Grochow et al. 2004, section 5): ``model`` a sequence of
    models of the same rig and joints and ``blend`` their weights (one per
    model, >= 0, normalised; for two models also a number s in [0, 1]
    meaning (1 - s, s); default equal) solve under the weighted sum of
    their likelihoods, one pose for all, each model with its own latent
    point: the answers' x holds them side by side (``latent_parts`` splits
    it). A model of weight 0 is left out, so s = 0 gives the first model's
    answer and s = 1 the second's, exactly; between them the answer moves
    continuously with s from a warm start, except where the minimum it
    follows vanishes into another (the blend is not convex).
    ``max_ms`` is a per-frame time budget: when it runs out the frame
    returns the best answer found that meets the hard goals (at least the
    warm start's latent point with f(x) projected onto them), with status
    ``"deadline"``; None (default) means no budget. ``restart_evaluations``
    caps the objective evaluations of every start after the warm start;
    with ``shared_restart_budget=True`` also all of them together in a frame
    (or the warm start's own count, if more), so a frame costs at most about
    twice its warm start: a tighter tail for interactive hosts, at some cost
    in poses (bc on the unseen shot: 10.60 -> 12.19 degrees).
    ``screen_evaluations=k`` gives every restart a trial of k evaluations
    first, and searches on only from trials that already beat the answer so
    far: 1.3-2.2x faster frames, but on the unseen rig trials the pose error
    rose by up to 13% with k = 5 (docs/benchmarks), so off by default.
    ``weights`` (one per effector, default 0): 0 makes a goal a hard
    equality constraint, w > 0 a soft penalty w |p - target|^2 (for targets
    that may be out of reach); ``orientation_weights`` do the same for
    orientation goals. Each frame starts from the previous answer
    (method.md section 4) and, unless ``restarts=0`` (the paper's method
    with ``reach_margin=0``), also from the ``restarts`` training poses whose effectors lie
    nearest the targets; the best answer is kept (goals met first, then the
    lowest L_IK). ``formulation="reduced"`` (default) runs SLSQP over the
    latent point, the pose for each x being the exact minimiser of L_IK over y
    under the goals; ``"joint"`` runs SLSQP over (x, y) with the goals as
    equality constraints (method.md section 4 as written). Both seek the same
    optimum; the reduced problem is far smaller.

    The searches keep every pose entry within its training range widened by
    itself. A frame that ends missing a hard goal there (a goal beyond what
    the model has seen: an unseen jump lifts the hips above every training
    frame) is carried to the goals by damped least squares from its best
    answer, the least change from it that meets them, with status
    ``"reached"``, as long as the root stays within ``reach_margin`` times
    ``scale`` of those bounds (default 0.5; 0: no such step, which with
    ``restarts=0`` is the paper's method exactly). A goal only a flying
    body would meet stays ``"infeasible"``.

    ``root`` ("free", "bounded" or "fixed"; see ``gplvm_ik.bounds``) says
    where the root may go: free as any other entry (the default), within its
    training range widened by ``root_margin`` of it and ``root_pad_mm``
    (converted with ``mm_per_unit``, inferred from the skeleton's size when
    None) on the translation, or fixed at each frame's start pose.
    ``limits="data"`` keeps each modelled joint's quaternion within its
    training range widened by ``limit_margin`` of it (``"off"``, the
    default: within the range widened by itself). A goal that needs more is
    then reported ``"infeasible"``, with the pose reaching toward it.

    With velocity columns in the poses (``to_features(velocities=True)``)
    IK solves for them with the pose, free (the GP's estimate; default), or
    with ``velocity_from_previous=True`` fixed at each frame of a path
    after the first to fps (y_t - y_{t-1}) from the previous answer
    (equality constraints, eliminated in the C++ IK), so that a stream's
    velocities are its poses' own. The free rule gave the lower pose errors
    on unseen paths (docs/guides/training.md): fixed, a frame's error carries into the next.

    With a model that has dynamics (``ScaledGPLVM(dynamics="gpdm")``),
    ``solve_trajectory`` adds to each frame's L_IK the dynamics' negative log
    predictive density of x_t given the solved x_{t-1} (and x_{t-2} for
    order 2), and also starts from its mean; with back constraints, also from
    g(y) of the previous frame's pose. The hand goal stays hard.
    """

    def __init__(self, model, skeleton: Skeleton, effectors=("right_hand",), *, blend=None,
                 weights=None, max_evaluations: int = 300, max_ms: Optional[float] = None,
                 restarts: int = 2, restart_evaluations: int = 15, shared_restart_budget: bool = False,
                 formulation: str = "reduced", orientation_weights=None, home: Optional[np.ndarray] = None,
                 dynamics_weight: float = 1.0, velocity_from_previous: bool = False, reach_margin: float = 0.5,
                 screen_evaluations: int = 0, root: str = "free", limits: str = "off",
                 root_margin: float = ROOT_MARGIN, root_pad_mm: float = ROOT_PAD_MM,
                 limit_margin: float = LIMIT_MARGIN, mm_per_unit: Optional[float] = None):
        models, self.blend = _blend_of(model, blend)
        for m in models:
            if m.rig is not None:  # (None: a model fitted on bare poses, or an old file)
                m.rig.check(skeleton)
        self.model = model
        self.models = models
        self.skeleton = skeleton
        self.effectors = [str(e) for e in effectors]
        opts = _core.IkOptions()
        opts.max_evaluations = int(max_evaluations)
        if max_ms is not None and not (isinstance(max_ms, (int, float, np.integer, np.floating))
                                       and not isinstance(max_ms, bool) and max_ms >= 0 and np.isfinite(max_ms)):
            raise ValueError(f"max_ms must be None (no budget) or a finite number of milliseconds >= 0; got {max_ms!r}")
        opts.max_seconds = float("inf") if max_ms is None else float(max_ms) / 1e3
        opts.restarts = int(restarts)
        opts.restart_evaluations = int(restart_evaluations)
        opts.shared_restart_budget = bool(shared_restart_budget)
        opts.screen_evaluations = int(screen_evaluations)
        # The C++ options check the mode and the margins (the solver's
        # constructor); the limits' words and the pad's unit are Python's.
        opts.root = str(root)
        opts.root_margin = as_float("root_margin", root_margin)
        opts.joint_limits = check_limits(limits) == "data"
        opts.limit_margin = as_float("limit_margin", limit_margin)
        if opts.root == "bounded":
            opts.root_pad = root_pad(skeleton, as_float("root_pad_mm", root_pad_mm), mm_per_unit)
        opts.formulation = str(formulation)
        opts.dynamics_weight = float(dynamics_weight)
        opts.velocity_from_previous = bool(velocity_from_previous)
        opts.reach_margin = as_float("reach_margin", reach_margin)
        # The options live in the C++ solver only; the properties below read them back.
        if len(models) == 1 and isinstance(model, ScaledGPLVM):
            self._core = _core.IkSolver(model.core, skeleton.core, self.effectors, opts)
        else:
            priors = [m._pose_prior() for m in models]
            self._prior = priors[0] if len(priors) == 1 else _core.BlendPrior(priors, list(self.blend))
            self._core = _core.IkSolver(self._prior, skeleton.core, self.effectors, opts)
        E = len(self.effectors)
        self.weights = np.zeros(E) if weights is None else as_vector("weights", weights)
        if self.weights.shape != (E,):
            raise ValueError(f"weights must have one entry per effector ({E}); got {self.weights.shape}")
        self.orientation_weights = (np.zeros(E) if orientation_weights is None
                                    else as_vector("orientation_weights", orientation_weights))
        if self.orientation_weights.shape != (E,):
            raise ValueError(f"orientation_weights must have one entry per effector ({E})")
        self.home = self._core.home_latent() if home is None else as_vector("home", home)

    @property
    def latent_dim(self) -> int:
        """Entries of the latent vector x of this solver's answers (with a
        blend, the weighted models' latent vectors one after another; see
        ``latent_parts``)."""
        return self._core.latent_dim

    def latent_parts(self, x) -> List[Optional[np.ndarray]]:
        """x [latent_dim] split per model (one model: [x]); a blend's model of
        weight 0 has no part of x (None)."""
        x = as_vector("x", x)
        if x.shape != (self.latent_dim,):
            raise ValueError(f"x must have {self.latent_dim} entries; got {x.shape}")
        if len(self.models) == 1:
            return [x]
        parts: List[Optional[np.ndarray]] = [None] * len(self.models)
        offsets = list(self._prior.offsets) + [self.latent_dim]
        for i, j in enumerate(self._prior.kept):
            parts[j] = x[offsets[i]:offsets[i + 1]]
        return parts

    @property
    def restarts(self) -> int:
        """How many training poses each frame also starts from besides the warm start (0 for none)."""
        return self._core.options.restarts

    @property
    def formulation(self) -> str:
        """``"reduced"`` (SLSQP over the latent point) or ``"joint"`` (over the latent point and the pose)."""
        return self._core.options.formulation

    @property
    def max_ms(self) -> Optional[float]:
        """The per-frame time budget in milliseconds, or None for no budget."""
        seconds = self._core.options.max_seconds
        return None if np.isinf(seconds) else seconds * 1e3

    @property
    def root(self) -> str:
        """Where the root may go, ``"free"``, ``"bounded"`` or ``"fixed"`` (see ``gplvm_ik.bounds``)."""
        return self._core.options.root

    @property
    def limits(self) -> str:
        """``"data"`` (each modelled joint within its training range, widened) or ``"off"``."""
        return "data" if self._core.options.joint_limits else "off"

    @property
    def velocity_from_previous(self) -> bool:
        """Whether a path's frames after the first fix the velocity columns from the previous answer."""
        return self._core.options.velocity_from_previous

    @property
    def scale(self) -> float:
        """The length the tolerances are relative to (the effector chain's size)."""
        return self._core.scale

    def start(self, x0=None, y0=None):
        """The starting point: by default the home latent point and its predicted pose."""
        x0 = self.home if x0 is None else as_vector("x0", x0)
        y0 = self._core.predicted_pose(x0) if y0 is None else as_vector("y0", y0)
        return x0, y0

    def solve(self, target, x0=None, y0=None, orientation=None, previous=None) -> IKResult:
        """One pose for target [3] (one effector) or [E, 3]; ``orientation`` an
        optional world orientation [4] or [E, 4] (w, x, y, z) of each
        effector's frame (a row of NaN: none for that effector), or a mapping
        effector name -> [4] for some of them, met exactly unless
        ``orientation_weights`` soften it. A single frame knows no path: no
        dynamics prior (see ``stream``). ``previous`` [D]: the previous
        frame's pose, which fixes the velocity columns of a model with them
        (``Skeleton.velocity_fps``) to fps (y - previous); without it they
        are free."""
        t, o = as_frame_goals(target, orientation, self.effectors)
        x0, y0 = self.start(x0, y0)
        prev = None if previous is None else as_vector("previous", previous)
        return IKResult._from_core(self._core.solve(t, self.weights, x0, y0, o, self.orientation_weights, prev))

    def with_velocities(self, y, previous) -> np.ndarray:
        """The pose y [D] with its (varying) velocity columns set to fps (y - previous):
        what IK gives a path's frame after the first."""
        return self._core.with_velocities(as_vector("y", y), as_vector("previous", previous))

    def stream(self, x0=None, y0=None) -> "IKStream":
        """A frame-by-frame solver for hosts that get one target per frame:
        ``stream.step(target, orientation=None) -> IKResult``; it keeps the
        warm start (and, with a dynamics model, the recent frames) inside, so
        stepping through a path gives exactly what ``solve_trajectory`` gives.
        ``stream.reset()`` forgets the path. Starts at (x0, y0), default home."""
        return IKStream(self, *self.start(x0, y0))

    def streams(self, K: int, threads: Optional[int] = None, x0=None, y0=None) -> "IKStreams":
        """K avatars stepped together, each a stream of its own (its warm
        start and recent frames): ``streams.step(targets [K, E, 3] (or [K, 3]
        for one effector), orientations=None) -> list of K IKResult`` solves
        every avatar's next frame in one call, which releases the GIL and
        spreads the avatars over ``threads`` threads (default: every core;
        they persist between calls). Each avatar's answers equal its own
        stream's, exactly, whatever the thread count. ``streams.reset()``
        forgets every path. All start at (x0, y0), default home."""
        return IKStreams(self, K, threads, *self.start(x0, y0))

    def solve_trajectory(self, targets, x0=None, y0=None, progress: bool = False,
                         chunk: int = 50, orientations=None) -> TrajectoryResult:
        """Frames of targets [T, 3] (or [T, E, 3]): frame 0 from (x0, y0)
        (default: home), each next frame warm-started from the previous answer.
        ``orientations`` [T, 4] (or [T, E, 4], or a mapping effector name ->
        [T, 4] for some of the effectors) optionally adds orientation goals:
        a headset's rotation on ``head``, or observed joint rotations on
        effectors at those joints (the missing-data reconstruction)."""
        t = as_targets(targets, len(self.effectors))
        o = as_orientations(orientations, len(t), self.effectors)
        x, y = self.start(x0, y0)
        if not progress:
            return TrajectoryResult._from_core(self._core.solve_trajectory(t, self.weights, x, y, o,
                                                                           self.orientation_weights))
        bar = ProgressBar(len(t), label="solving IK")
        parts = []
        stream = _core.IkStream(self._core, x, y)
        for a in range(0, len(t), chunk):  # same answers: the stream carries the path across chunks
            r = TrajectoryResult._from_core(stream.steps(
                t[a:a + chunk], self.weights, o[a:a + chunk] if o.size else o, self.orientation_weights))
            parts.append(r)
            bar.update(min(a + chunk, len(t)), f"max error {np.max(r.errors):.3g}")
        bar.close()
        return TrajectoryResult.concatenate(parts)

    def project(self, targets, X, orientations=None) -> TrajectoryResult:
        """The pose the model gives at each fixed latent point X [T, q] that
        puts the effectors on targets [T, 3] (or [T, E, 3]) and, optionally,
        their frames at ``orientations`` (as ``solve_trajectory`` takes
        them): f(x) projected onto the goals exactly as the reduced
        formulation does, with no search over x."""
        t = as_targets(targets, len(self.effectors))
        o = as_orientations(orientations, len(t), self.effectors)
        Xf = as_matrix("X", X, shape_hint="[T, q]")
        t0 = time.perf_counter()
        r = self._core.project(t, self.weights, Xf, o, self.orientation_weights)
        ms = (time.perf_counter() - t0) * 1e3 / max(len(t), 1)
        T = len(t)
        # Copies of the core's arrays (read-only views of it): the caller's to change.
        return TrajectoryResult(X=np.asarray(Xf), Y=np.array(r.Y), errors=np.array(r.errors),
                                statuses=list(r.statuses), iterations=np.ones(T, int), objectives=np.full(T, np.nan),
                                ms_per_frame=np.full(T, ms), orientation_errors=np.array(r.orientation_errors))

    def solve_trajectories(self, targets_list, threads: Optional[int] = None,
                           orientations_list=None) -> List[TrajectoryResult]:
        """Several trajectories at once on ``threads`` threads (default: all
        cores), each from home; the same answers as one by one.
        ``orientations_list``: None, or one orientations argument (as
        ``solve_trajectory`` takes it, None allowed) per trajectory."""
        ts = [as_targets(t, len(self.effectors)) for t in targets_list]
        os_: List[np.ndarray] = []
        if orientations_list is not None:
            orientations_list = list(orientations_list)
            if len(orientations_list) != len(ts):
                raise ValueError(f"orientations_list must have one entry per trajectory ({len(ts)}); "
                                 f"got {len(orientations_list)}")
            os_ = [as_orientations(o, len(t), self.effectors) for o, t in zip(orientations_list, ts)]
        x, y = self.start()
        return [TrajectoryResult._from_core(r)
                for r in self._core.solve_trajectories(ts, self.weights, x, y, int(threads or 0), os_,
                                                       self.orientation_weights)]


def _blend_of(model, blend):
    """(the models, their normalised blend weights) of IKSolver's ``model``
    and ``blend`` arguments: one model (weight 1; ``blend`` must be None), or
    a sequence of models with ``blend`` one weight >= 0 per model (default:
    equal) or, for two models, a number s in [0, 1] meaning (1 - s, s)."""
    if isinstance(model, (list, tuple)):
        models = list(model)
        if not models:
            raise ValueError("IKSolver needs a model, or a non-empty sequence of models to blend")
        for i, m in enumerate(models):
            if not hasattr(m, "_pose_prior"):
                raise ValueError(f"model {i} of the blend is a {type(m).__name__}, not a fitted model")
        if blend is None:
            w = np.full(len(models), 1.0 / len(models))
        elif np.ndim(blend) == 0:
            if len(models) != 2:
                raise ValueError(f"a blend weight s in [0, 1] blends two models; got {len(models)} models (pass one "
                                 "weight per model)")
            s = as_float("blend", blend)
            if not 0.0 <= s <= 1.0:
                raise ValueError(f"blend s must be in [0, 1]; got {s}")
            w = np.array([1.0 - s, s])
        else:
            w = as_vector("blend", blend)
            if w.shape != (len(models),):
                raise ValueError(f"blend must have one weight per model ({len(models)}); got {w.shape}")
            if np.any(w < 0) or not np.all(np.isfinite(w)) or w.sum() <= 0:
                raise ValueError(f"blend weights must be finite, >= 0 and not all 0; got {w.tolist()}")
            w = w / w.sum()
        widths = {m.core.output_dim for m in models}
        if len(widths) > 1:
            raise ValueError(f"the blended models describe poses of different widths {sorted(widths)}: blend models "
                             "of the same rig and joints")
        rigs = [(i, m.rig) for i, m in enumerate(models) if m.rig is not None]
        for i, r in rigs[1:]:
            first = rigs[0][1]
            if (r.joint_names, r.translated_joints, r.rotated_joints) != (first.joint_names, first.translated_joints,
                                                                          first.rotated_joints):
                raise ValueError(f"the blended models {rigs[0][0]} and {i} were trained on different rigs or joints: "
                                 "blend models of the same rig and joints")
        return models, tuple(float(v) for v in w)
    if blend is not None:
        raise ValueError("blend weights need a sequence of models to blend: IKSolver([model_a, model_b], ..., blend=s)")
    if not hasattr(model, "_pose_prior"):
        raise ValueError(f"IKSolver needs a fitted model; got a {type(model).__name__}")
    return [model], (1.0,)


def pose_objective(model: ScaledGPLVM, x, y):
    """L_IK(x, y) of method.md section 3 and its gradients (dL/dx [q], dL/dy [D]).

    A reference entry point: each call builds the likelihood's tables from
    the model (O(N^2)); IKSolver builds them once and evaluates without
    allocating."""
    return _core.pose_objective(model.core, as_vector("x", x), as_vector("y", y))


class IKStream:
    """Frame-by-frame IK (see ``IKSolver.stream``), a thin layer over the C++
    ``gplvm_ik::IkStream``; one per thread."""

    def __init__(self, solver: IKSolver, x0, y0):
        self.solver = solver
        self._core = _core.IkStream(solver._core, as_vector("x0", x0), as_vector("y0", y0))

    def step(self, target, orientation=None) -> IKResult:
        """The next frame: target [3] (or [E, 3]), optional orientation [4] (or [E, 4])."""
        t, o = as_frame_goals(target, orientation, self.solver.effectors)
        return IKResult._from_core(self._core.step(t, self.solver.weights, o, self.solver.orientation_weights))

    def reset(self, x0=None, y0=None) -> None:
        """Forget the path: back to the start it was made with, or to (x0, y0)."""
        if x0 is None and y0 is None:
            self._core.reset()
        else:
            self._core.reset(*self.solver.start(x0, y0))

    @property
    def frames(self) -> int:
        """Frames stepped since the last reset."""
        return self._core.frames


def _thread_count(threads) -> int:
    if threads is None:
        return 0
    if isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) or threads < 1:
        raise ValueError(f"threads must be a positive integer (or None: every core); got {threads!r}")
    return int(threads)


class IKStreams:
    """K avatars' frame-by-frame IK in one call (see ``IKSolver.streams``), a
    thin layer over the C++ ``gplvm_ik::IkStreams``."""

    def __init__(self, solver: IKSolver, K: int, threads: Optional[int], x0, y0):
        if isinstance(K, bool) or not isinstance(K, (int, np.integer)) or K < 1:
            raise ValueError(f"K (the avatars) must be a positive integer; got {K!r}")
        self.solver = solver
        self._core = _core.IkStreams(solver._core, int(K), as_vector("x0", x0), as_vector("y0", y0),
                                     _thread_count(threads))

    def step(self, targets, orientations=None) -> List[IKResult]:
        """Every avatar's next frame: row k of targets [K, E, 3] (or [K, 3]
        for one effector) is avatar k's; orientations as ``solve_trajectory``
        takes them, a row per avatar."""
        t = as_targets(targets, len(self.solver.effectors))
        if len(t) != len(self):
            raise ValueError(f"targets must have one row per avatar ({len(self)}); got {len(t)}")
        o = as_orientations(orientations, len(t), self.solver.effectors)
        return [IKResult._from_core(r) for r in self._core.step(t, self.solver.weights, o,
                                                                 self.solver.orientation_weights)]

    def reset(self) -> None:
        """Every avatar back to the start, forgetting its path."""
        self._core.reset()

    @property
    def threads(self) -> int:
        """How many threads a step spreads the avatars over; settable, None meaning every core."""
        return self._core.threads

    @threads.setter
    def threads(self, threads: Optional[int]) -> None:
        self._core.threads = _thread_count(threads)

    def __len__(self) -> int:
        return len(self._core)

    def frames(self, k: int) -> int:
        """Frames avatar k stepped since the last reset."""
        return self._core.frames(int(k))
