"""The scaled GPLVM (method.md sections 2 and 3), a thin layer over the C++
``gplvm_ik::ScaledGplvm``."""

from __future__ import annotations

import os
import sys
from typing import Callable, List, Optional, Tuple

import numpy as np

from gplvm_ik import _core
from gplvm_ik._arrays import as_float, as_matrix, as_vector
from gplvm_ik._progress import ProgressBar
from gplvm_ik.model_rig import ModelRig


# The names each option allows, for callers' menus; the C++ core checks them
# (and says these in its messages).
APPROXIMATIONS = ("vfe", "dtc", "fitc")
INDUCING_INITS = ("kmeans", "farthest")


def sgplvm_objective(Y, X, alpha, beta, gamma, w, Z=None, approximation: str = "vfe"):
    """L_GP of method.md section 2 and its gradient.

    Y[N, D] poses, X[N, q] latent points, alpha, beta, gamma > 0 kernel
    parameters, w[D] > 0 scales. Returns ``(value, grads)`` where ``grads``
    holds the derivatives with respect to the raw parameters (not their
    logs): ``X`` [N, q], ``alpha``, ``beta``, ``gamma`` (floats), ``w`` [D].

    With inducing inputs ``Z`` [M, q], the sparse objective of
    ``approximation`` "vfe" (Titsias's bound: never below the exact value),
    "dtc" or "fitc", in O(N M^2 + N M D), and ``grads`` also holds ``"Z"``
    [M, q]. With Z = X every approximation equals the exact L_GP.
    """
    Ym = as_matrix("Y", Y, shape_hint="[N, D]")
    Xm = as_matrix("X", X, shape_hint="[N, q]")
    args = (as_float("alpha", alpha), as_float("beta", beta), as_float("gamma", gamma), as_vector("w", w))
    if Z is None:
        value, grads, _jitter = _core.sgplvm_objective(Ym, Xm, *args)
        return value, grads
    value, grads, _jitter = _core.sparse_objective(Ym, Xm, as_matrix("Z", Z, shape_hint="[M, q]"), *args,
                                                   approximation)
    return value, grads


def initial_inducing(X, num_inducing: int, method: str = "kmeans", seed: int = 0):
    """Inducing inputs [M, q] for latent points X [N, q]: ``"kmeans"`` (k-means++
    seeding from ``seed``, then Lloyd's iterations) or ``"farthest"`` (the
    point nearest the mean, then repeatedly the farthest from those chosen)."""
    return _core.initial_inducing(as_matrix("X", X, shape_hint="[N, q]"), int(num_inducing), method, int(seed))


BACK_CONSTRAINTS = (None, "rbf")
DYNAMICS = (None, "gpdm", "balanced")


def gpdm_objective(X, sequences, alpha=0.2, gamma=1.0, linear=1.0, beta=1000.0, weight=1.0, order=1):
    """The GPDM prior L_dyn (method.md section 5) and its gradient.

    X[N, q] latent points, ``sequences`` (start, stop) frame ranges, the
    dynamics kernel alpha exp(-gamma/2 |u - u'|^2) + linear u.u' + 1/beta,
    ``weight`` (1 for GPDM, D/q balanced), ``order`` 1 (x_t from x_{t-1}) or 2.
    L_dyn = weight (q/2 ln|K_X| + 1/2 tr(K_X^-1 X_out X_out^T)) +
    ln(alpha gamma linear beta). Returns ``(value, grads)``: ``X`` [N, q] and
    the four kernel parameters (raw, not logs)."""
    return _core.gpdm_objective(as_matrix("X", X, shape_hint="[N, q]"), _sequences(sequences),
                                _core.DynamicsKernel(as_float("alpha", alpha), as_float("gamma", gamma),
                                                     as_float("linear", linear), as_float("beta", beta)),
                                as_float("weight", weight), int(order))


TOPOLOGIES = (None, "lle")
TOPOLOGY_NEIGHBORS = 8      # k of a fit's LLE weights (C++ kDefaultTopologyNeighbors)
LLE_REGULARIZATION = 1e-3   # the local Gram's regularisation, a multiple of its trace (scikit-learn's)


def lle_weights(Y, k: int = TOPOLOGY_NEIGHBORS, w=None, regularization: float = LLE_REGULARIZATION):
    """Locally linear reconstruction weights of each pose (method.md section 8).

    Y[N, D] poses, ``k`` neighbours (1 <= k < N), ``w`` [D] the scales of
    the pose metric |diag(w) (y - y')| (>= 0; default: ones). Each row y_i
    is reconstructed from its k nearest other rows (ties: lower index
    first; duplicates count): with Z[k, D] the scaled differences of its
    neighbours from it, C = Z Z^T + r I, r = ``regularization`` * trace(C)
    (or ``regularization`` when the trace is 0), w solves C w = 1 and is
    normalised to sum 1. Returns ``(neighbors, weights)``, both [N, k]:
    the sparse rows of W (W[i, neighbors[i, m]] = weights[i, m]).
    """
    Ym = as_matrix("Y", Y, shape_hint="[N, D]")
    scales = np.ones(Ym.shape[1]) if w is None else as_vector("w", w)
    return _core.lle_weights(Ym, _count("k", k), scales, as_float("regularization", regularization))


def topology_prior_weights(Y, k: int = TOPOLOGY_NEIGHBORS):
    """The LLE weights ``(neighbors, weights)`` [N, k] a fit with
    ``topology="lle"`` uses for poses Y[N, D]: ``lle_weights`` in the
    metric of the fit's starting scales w = 1/std of each varying column
    (0 for constant ones), with neighbours from every sequence."""
    return _core.topology_prior_weights(as_matrix("Y", Y, shape_hint="[N, D]"), _count("k", k))


def topology_objective(X, neighbors, weights, weight: float = 1.0):
    """The topology prior L_topo (method.md section 8) and its gradient.

    X[N, q] latent points, ``neighbors`` and ``weights`` [N, k] the sparse
    LLE weights W (from ``lle_weights``), ``weight`` lambda >= 0.
    L_topo = lambda/2 sum_i |x_i - sum_m weights[i, m] x_{neighbors[i, m]}|^2
    = lambda/2 |(I - W) X|_F^2. Returns ``(value, grads)``: ``grads["X"]``
    [N, q] = lambda (I - W)^T (I - W) X. O(N k q): no N x N matrix."""
    nb = np.asarray(neighbors)
    if nb.dtype.kind not in "iu":
        raise ValueError(f"neighbors must be integer indices [N, k]; got dtype {nb.dtype}")
    return _core.topology_objective(as_matrix("X", X, shape_hint="[N, q]"), np.ascontiguousarray(nb, np.int64),
                                    as_matrix("weights", weights, shape_hint="[N, k]"), as_float("weight", weight))


def _count(name, value) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ValueError(f"{name} must be an integer; got {value!r}")
    return int(value)


def _integer(name, value) -> int:
    """An int from an integral number (1, 1.0, np.int64(1)), or a one-line error."""
    try:
        out = int(value)
    except (TypeError, ValueError, OverflowError):
        raise ValueError(f"{name} must be an integer; got {value!r}") from None
    if out != value:
        raise ValueError(f"{name} must be an integer; got {value!r}")
    return out


def _kind(name, value) -> str:
    """The C++ name of an option's kind: None is "none"; strings pass as
    they are, for C++ to check."""
    if value is None:
        return "none"
    if not isinstance(value, str):
        raise ValueError(f"{name} must be a string (or None); got {value!r}")
    return value


def _sequences(sequences):
    """A list of (start, stop) integer pairs, or a one-line error."""
    try:
        out = [(int(a), int(b)) for a, b in sequences]
    except (TypeError, ValueError):
        raise ValueError(f"sequences must be (start, stop) frame ranges; got {sequences!r}") from None
    return out


IterationCallback = Callable[[_core.IterationInfo], Optional[bool]]


def _run_fit(fit, max_iters: int, label: str, value: str, progress: Optional[bool],
             callback: Optional[IterationCallback]):
    """Runs ``fit(on_iteration)`` (a C++ fit returning (model, status,
    iterations, evaluations, history)) with a progress bar (``progress``
    None: when stderr is a terminal) and the user's ``callback``; returns
    those five and the iteration Ctrl-C stopped it at (status
    ``"interrupted"``), or None."""
    if progress is None:
        progress = hasattr(sys.stderr, "isatty") and sys.stderr.isatty()
    bar = ProgressBar(max_iters, label=label) if progress else None
    interrupted: List[int] = []

    # Called after every iteration, with the GIL: Ctrl-C (a
    # KeyboardInterrupt raised here, by the callback or by Python's
    # signal handler) stops the optimiser at the iterate it has.
    def on_iteration(info):
        try:
            if bar is not None:
                bar.update(info.iteration, f"{value} {info.objective:.6g}")
            if callback is not None:
                return callback(info)
            return True
        except KeyboardInterrupt:
            interrupted.append(info.iteration)
            return False

    try:
        model, status, iters, evals, history = fit(on_iteration)
    finally:
        if bar is not None:
            bar.close()
    if interrupted:
        status = "interrupted"
    return model, status, iters, evals, history, (interrupted[0] if interrupted else None)


def _interrupted(iteration: int) -> KeyboardInterrupt:
    """The KeyboardInterrupt a fit stopped by Ctrl-C raises, once its model holds the iterate."""
    return KeyboardInterrupt(f"fit interrupted at iteration {iteration}: the model holds that iterate "
                             "(fit_status 'interrupted'); call fit again to train further")


class ScaledGPLVM:
    """A scaled Gaussian Process Latent Variable Model of poses.

    >>> model = ScaledGPLVM(latent_dim=2).fit(Y, max_iters=200, seed=0)
    >>> mean, var = model.predict(model.X[:5])

    After ``fit`` (or ``load``): ``X`` [N, q], ``alpha``, ``beta``,
    ``gamma``, ``w`` [D], ``mean`` [D], ``Y`` [N, D] and ``objective()``.

    ``inducing=M`` makes a sparse model for large data (tens of thousands of
    frames): M inducing inputs ``Z`` [M, q], learned with X and the kernel,
    and the likelihood of ``approximation`` "vfe" (default; Titsias's
    variational bound), "dtc" or "fitc". Training costs O(N M^2 + N M D) per
    iteration instead of O(N^3), and prediction (so IK) O(M D + M^2) per
    point instead of O(N D + N^2). Z starts at k-means centres of the PCA
    latent points (``inducing_init="kmeans"``) or at a farthest-point
    subset of them (``"farthest"``). Sparse models have no back constraints
    or dynamics.

    ``topology="lle"`` adds the topology prior of method.md section 8 to
    L_GP: lambda/2 sum_i |x_i - sum_j W_ij x_j|^2, W the locally linear
    reconstruction weights of each training pose from its
    ``topology_neighbors`` (k, default 8) nearest training poses, over all
    sequences, in the metric of the fit's starting scales w = 1/std of each
    varying column. ``topology_weight`` is lambda (default D_a / q, D_a the
    varying pose columns: the prior counts q latent dimensions per frame
    against the likelihood's D_a). It combines with back constraints,
    dynamics and sparse models.
    """

    def __init__(self, latent_dim: int = 2, *, back_constraints: Optional[str] = None,
                 dynamics: Optional[str] = None, dynamics_order: int = 1,
                 back_constraint_gamma: Optional[float] = None, inducing: Optional[int] = None,
                 approximation: str = "vfe", inducing_init: str = "kmeans", topology: Optional[str] = None,
                 topology_neighbors: int = TOPOLOGY_NEIGHBORS, topology_weight: Optional[float] = None):
        # Python converts (types, and None to C++'s codes for it); C++ checks
        # every value (FitOptions' setters and validate), so a bad option
        # fails here, before any fit, with the core's message.
        if isinstance(latent_dim, bool) or not isinstance(latent_dim, (int, np.integer)):
            raise ValueError(f"latent_dim must be an integer; got {latent_dim!r}")
        # C++ reads inducing = 0 and back_constraint_gamma = 0 as "unset";
        # here None says that, so an explicit 0 is refused rather than read as None.
        if inducing is not None and (isinstance(inducing, bool) or not isinstance(inducing, (int, np.integer))
                                     or inducing < 1):
            raise ValueError(f"inducing must be a positive integer (or None: the exact model); got {inducing!r}")
        if back_constraint_gamma is not None and not (np.isfinite(back_constraint_gamma) and back_constraint_gamma > 0):
            raise ValueError(f"back_constraint_gamma must be finite and > 0; got {back_constraint_gamma!r}")
        self.latent_dim = int(latent_dim)
        self.back_constraints = back_constraints
        self.dynamics = dynamics
        self.dynamics_order = _integer("dynamics_order", dynamics_order)
        self.back_constraint_gamma = None if back_constraint_gamma is None else float(back_constraint_gamma)
        self.inducing = None if inducing is None else int(inducing)
        self.approximation = approximation
        self.inducing_init = inducing_init
        self.topology = topology
        self.topology_neighbors = _count("topology_neighbors", topology_neighbors)
        self.topology_weight = None if topology_weight is None else as_float("topology_weight", topology_weight)
        options = self._fit_options()
        # The kinds as C++ names them back ("none" is None here).
        self.back_constraints = None if options.back_constraints == "none" else options.back_constraints
        self.dynamics = None if options.dynamics == "none" else options.dynamics
        self.topology = None if options.topology == "none" else options.topology
        self._model: Optional[_core.ScaledGplvm] = None
        self._rig: Optional[Tuple[str, ModelRig]] = None  # the parsed rig_json, with its text
        self.fit_status: Optional[str] = None
        self.fit_iterations = 0
        self.fit_evaluations = 0
        self.history = np.empty(0)

    # -- learning ---------------------------------------------------------
    def _fit_options(self) -> _core.FitOptions:
        """This model's structure as the C++ FitOptions, checked there (a
        ValueError names the option and what it allows)."""
        o = _core.FitOptions()
        o.latent_dim = self.latent_dim
        o.back_constraints = _kind("back_constraints", self.back_constraints)
        o.back_constraint_gamma = float(self.back_constraint_gamma or 0.0)
        o.dynamics = _kind("dynamics", self.dynamics)
        o.dynamics_order = self.dynamics_order
        o.inducing = int(self.inducing or 0)
        o.approximation = _kind("approximation", self.approximation)
        o.inducing_init = _kind("inducing_init", self.inducing_init)
        o.topology = _kind("topology", self.topology)
        o.topology_neighbors = self.topology_neighbors
        o.topology_weight = self.topology_weight
        o.validate()
        return o

    def fit(self, Y, optimizer: str = "scg", max_iters: int = 1000, seed: int = 0, *, sequences=None, trials=None,
            gtol: float = 1e-6, xtol: float = 1e-10, ftol: float = 1e-10,
            init_kernel=(1.0, 100.0, 1.0), progress: Optional[bool] = None,
            callback: Optional[IterationCallback] = None) -> "ScaledGPLVM":
        """Learn X, alpha, beta, gamma and w from poses Y[N, D] (N > latent_dim),
        or from a PoseData (its Y and sequences).

        ``optimizer`` is ``"scg"`` (Moller's scaled conjugate gradients) or
        ``"lbfgs"``. ``seed`` fixes the fill of latent dimensions PCA cannot
        provide; with it the result is deterministic. ``progress`` draws a
        progress bar on stderr (default: when stderr is a terminal).
        ``callback(info)`` is called after every iteration; returning False
        stops early. A KeyboardInterrupt (Ctrl-C, or raised by the callback)
        stops at the current iterate: the model holds it, ``fit_status`` is
        ``"interrupted"``, and the KeyboardInterrupt is raised again saying
        so. ``sequences`` ((start, stop) frame ranges, one per source trial;
        ``trials`` is the same) mark the trials: IK starts at their
        mean first latent point, and GPDM dynamics run along each. With
        ``back_constraints="rbf"`` the latent points are X = K_bc(Y, Y) A,
        an RBF map of the poses weighted by 1/std, of width
        ``back_constraint_gamma`` (default: 1 / the median squared distance
        between weighted poses). With ``topology="lle"`` the topology prior
        is added, and the model records its k and lambda (``topology_spec``).
        Fitted on a PoseData, the model records what it was trained on
        (``rig``: the skeleton's rig, the modelled joints, the pose layout,
        the frame rate, the length unit), and its file keeps it.
        If fitting raises anything else (bad input, a
        callback error), this object is left as
        it was.
        """
        if sequences is None:
            sequences = trials
        rig = None
        if hasattr(Y, "Y") and hasattr(Y, "trials"):
            sequences = Y.trials if sequences is None else sequences
            rig = ModelRig.of(Y.skeleton, Y.fps)
            Y = Y.Y
        Yf = as_matrix("Y", Y, shape_hint="[N, D]")
        if rig is not None and rig.feature_dim != Yf.shape[1]:
            raise ValueError(f"the PoseData's skeleton has D = {rig.feature_dim} pose entries; its Y has "
                             f"{Yf.shape[1]} columns")
        options = self._fit_options()
        options.sequences = [] if sequences is None else _sequences(sequences)
        options.optimizer = _kind("optimizer", optimizer)
        options.minimize.max_iters = _integer("max_iters", max_iters)
        options.minimize.gtol = as_float("gtol", gtol)
        options.minimize.xtol = as_float("xtol", xtol)
        options.minimize.ftol = as_float("ftol", ftol)
        alpha0, beta0, gamma0 = (as_float("init_kernel", v) for v in init_kernel)
        options.initial_kernel = _core.KernelParams(alpha0, beta0, gamma0)
        options.seed = _integer("seed", seed)
        options.validate()  # before the progress bar is drawn
        model, status, iters, evals, history, interrupted = _run_fit(
            lambda on_iteration: _core.fit_scaled_gplvm(Yf, options, on_iteration), max_iters,
            f"training ({optimizer})", "L_GP", progress, callback)
        if rig is not None:
            model.set_rig_json(rig.to_json())
        self._model = model
        self.fit_status = status
        self.fit_iterations = iters
        self.fit_evaluations = evals
        self.history = np.asarray(history)
        if interrupted is not None:
            raise _interrupted(interrupted)
        return self

    @classmethod
    def from_parameters(cls, Y, X, alpha, beta, gamma, w, jitter: float = 0.0, Z=None,
                        approximation: str = "vfe") -> "ScaledGPLVM":
        """A model with the given parameters (no training); with inducing
        inputs ``Z`` [M, q], a sparse model of ``approximation``."""
        Xf = as_matrix("X", X, shape_hint="[N, q]")
        self = cls(latent_dim=max(Xf.shape[1], 1))
        kernel = _core.KernelParams(as_float("alpha", alpha), as_float("beta", beta), as_float("gamma", gamma))
        Yf, wf = as_matrix("Y", Y, shape_hint="[N, D]"), as_vector("w", w)
        if Z is None:
            self._model = _core.ScaledGplvm(Yf, Xf, kernel, wf, as_float("jitter", jitter))
        else:
            Zf = as_matrix("Z", Z, shape_hint="[M, q]")
            self._model = _core.ScaledGplvm(Yf, Xf, kernel, wf, as_float("jitter", jitter), Zf, approximation)
            self.inducing, self.approximation = len(Zf), approximation
        return self

    # -- the learned model ----------------------------------------------
    def _pose_prior(self) -> _core.PosePrior:
        """The model's L_IK as the C++ IK's pose prior (for IKSolver's blends)."""
        return _core.FlatPrior(self.core)

    @property
    def core(self) -> _core.ScaledGplvm:
        """The C++ model (for other parts of gplvm_ik)."""
        if self._model is None:
            raise ValueError("the model is not fitted: call fit(Y) or ScaledGPLVM.load(path) first")
        return self._model

    @property
    def is_fitted(self) -> bool:
        """True once ``fit`` (or ``load``) has made the model."""
        return self._model is not None

    X = property(lambda self: self.core.X, doc="Latent points [N, q].")
    ik_latent = property(lambda self: self.core.X,
                         doc="The training frames' latent vectors as IK answers hold them [N, q] (here X).")
    Y = property(lambda self: self.core.Y, doc="Training poses [N, D].")
    w = property(lambda self: self.core.w, doc="Per-dimension scales [D].")
    mean = property(lambda self: self.core.mean, doc="Column mean of Y [D].")
    alpha = property(lambda self: self.core.alpha, doc="Kernel signal variance.")
    beta = property(lambda self: self.core.beta, doc="Kernel inverse noise variance.")
    gamma = property(lambda self: self.core.gamma, doc="Kernel inverse squared length scale.")
    jitter = property(lambda self: self.core.jitter, doc="Diagonal jitter K needed (normally 0).")

    Z = property(lambda self: self.core.inducing, doc="Inducing inputs [M, q] of a sparse model ([0, 0] if dense).")
    is_sparse = property(lambda self: self.core.is_sparse, doc="True for a model with inducing points.")
    sequences = property(lambda self: [tuple(s) for s in self.core.sequences],
                         doc="The training sequences, (start, stop) frame ranges.")

    @property
    def has_dynamics(self) -> bool:
        """True for a model with a GPDM dynamics prior (method.md section 5)."""
        return self.core.dynamics != "none"

    @property
    def has_back_constraints(self) -> bool:
        """True for a model whose latent points are a function of the poses (back constraints)."""
        return self.core.has_back_constraints

    @property
    def dynamics_kernel(self) -> dict:
        """The learned dynamics kernel (alpha, gamma, linear, beta), its weight and order."""
        k = self.core.dynamics_kernel
        return {"kind": self.core.dynamics, "order": self.core.dynamics_order, "weight": self.core.dynamics_weight,
                "alpha": k.alpha, "gamma": k.gamma, "linear": k.linear, "beta": k.beta}

    @property
    def has_topology(self) -> bool:
        """True for a model fitted with a topology prior (``topology="lle"``)."""
        return self.core.topology != "none"

    @property
    def topology_spec(self) -> dict:
        """The topology prior the model was trained with, as a dict of kind
        ("none" or "lle"), neighbors (k) and weight (lambda)."""
        m = self.core
        return {"kind": m.topology, "neighbors": m.topology_neighbors, "weight": m.topology_weight}

    @property
    def rig(self) -> Optional[ModelRig]:
        """What the model was trained on (a ``ModelRig``: the rig's joint
        names, parents and channels, the modelled joints, the pose layout,
        the frame rate, the length unit), or None when not known: fitted on
        bare poses, or read from a file written before models kept it.
        ``IKSolver`` checks a skeleton against it; ``Motion.to_features(
        rig=model.rig)`` makes a motion's features the model's. Set it to
        record the rig of a model fitted on bare poses
        (``ModelRig.of(skeleton, fps)``)."""
        text = self.core.rig_json
        if not text:
            return None
        if self._rig is None or self._rig[0] != text:
            self._rig = (text, ModelRig.from_json(text))
        return self._rig[1]

    @rig.setter
    def rig(self, rig: Optional[ModelRig]) -> None:
        if rig is not None and not isinstance(rig, ModelRig):
            raise ValueError(f"rig must be a ModelRig (or None); got {type(rig).__name__}")
        if rig is not None and rig.feature_dim != self.core.output_dim:
            raise ValueError(f"the rig's poses have D = {rig.feature_dim} entries; the model's have "
                             f"{self.core.output_dim}")
        self.core.set_rig_json("" if rig is None else rig.to_json())
        self._rig = None

    def back_project(self, Y):
        """The learned pose-to-latent map: X [M, q] = K_bc(Y, Y_train) A for
        poses Y [M, D] (or one pose [D]); needs ``back_constraints="rbf"``."""
        Y = np.asarray(Y, float)
        one = Y.ndim == 1
        out = self.core.back_project(as_matrix("Y", np.atleast_2d(Y), shape_hint="[M, D]"))
        return out[0] if one else out

    def objective(self) -> float:
        """L_GP at the learned parameters."""
        return self.core.objective()

    def predict(self, Xnew):
        """Predictive mean [M, D] and variance [M] at Xnew[M, q] (method.md section 3)."""
        Xf = as_matrix("Xnew", np.atleast_2d(np.asarray(Xnew)) if np.ndim(Xnew) == 1 else Xnew,
                       shape_hint="[M, q]")
        pred = self.core.predict(Xf)
        return pred.mean, pred.variance

    # -- files ------------------------------------------------------------
    def save(self, path) -> None:
        """Write the versioned binary model file (atomically)."""
        self.core.save(os.fspath(path))

    @classmethod
    def load(cls, path) -> "ScaledGPLVM":
        """Read a model file written by ``save`` (Python or C++).

        A file written before models kept their rig loads and works as
        before, with ``rig`` None (as for a model fitted on bare poses):
        skeletons and motions are then not checked against it, and its
        joint set must be given again (the command line says so when it
        reads one). A rig description that cannot be read raises
        ``FileFormatError``."""
        core = _core.ScaledGplvm.load(os.fspath(path))
        self = cls(latent_dim=core.latent_dim)
        self._model = core
        try:
            self.rig
        except ValueError as exc:
            raise _core.FileFormatError(f"model file '{os.fspath(path)}': {exc}") from None
        self.back_constraints = "rbf" if core.has_back_constraints else None
        self.dynamics = None if core.dynamics == "none" else core.dynamics
        self.dynamics_order = core.dynamics_order
        if core.is_sparse:
            self.inducing, self.approximation = core.num_inducing, core.approximation
        if core.topology != "none":
            self.topology, self.topology_neighbors = core.topology, core.topology_neighbors
            self.topology_weight = core.topology_weight
        return self

    def __repr__(self) -> str:
        if self._model is None:
            return f"ScaledGPLVM(latent_dim={self.latent_dim}, not fitted)"
        m = self._model
        extra = "".join([", back_constraints='rbf'" if m.has_back_constraints else "",
                         f", dynamics='{m.dynamics}'" if m.dynamics != "none" else "",
                         (f", topology='{m.topology}', topology_neighbors={m.topology_neighbors}, "
                          f"topology_weight={m.topology_weight:.4g}") if m.topology != "none" else "",
                         f", inducing={m.num_inducing}, approximation='{m.approximation}'" if m.is_sparse else ""])
        return (f"ScaledGPLVM(latent_dim={m.latent_dim}{extra}, N={m.num_points}, D={m.output_dim}, "
                f"alpha={m.alpha:.4g}, beta={m.beta:.4g}, gamma={m.gamma:.4g}, "
                f"L_GP={m.objective():.6g})")
