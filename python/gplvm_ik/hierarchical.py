"""The hierarchical GP-LVM (Lawrence and Moore 2007; docs: the mathematics,
"Hierarchical GP-LVM"), a thin layer over the C++
``gplvm_ik::HierarchicalGplvm``: one scaled GPLVM per body part (torso and
head, each arm, each leg), whose latent points are the outputs of a GP from
a root latent space.

``body_parts`` splits a rig's pose columns into those parts by the rigs'
naming conventions (``gplvm_ik.rigs``); ``load_model`` reads a model file
of either kind.
"""

from __future__ import annotations

import os
from typing import Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from gplvm_ik import _core, rigs
from gplvm_ik._arrays import as_float, as_matrix
from gplvm_ik.model import IterationCallback, ScaledGPLVM, _integer, _interrupted, _kind, _run_fit, _sequences
from gplvm_ik.model_rig import ModelRig

#: The parts ``body_parts`` makes, in order (a part with no columns is dropped).
PART_NAMES = ("torso", "right_arm", "left_arm", "right_leg", "left_leg")

Part = Tuple[str, List[int]]


def _joint_columns(rig: ModelRig) -> Dict[str, List[int]]:
    """Joint name -> the pose columns it owns (its translation, its
    quaternion, and their velocity columns)."""
    out: Dict[str, List[int]] = {}
    for k, name in enumerate(rig.translated_joints):
        out.setdefault(name, []).extend(range(3 * k, 3 * k + 3))
    for name, start in zip(rig.rotated_joints, rig.quaternion_columns):
        out.setdefault(name, []).extend(range(start, start + 4))
    if rig.velocity_fps > 0:
        for cols in out.values():
            cols.extend([c + rig.pose_dim for c in cols])
    return {name: sorted(cols) for name, cols in out.items()}


def _limb_of_joints(rig: ModelRig) -> Dict[str, str]:
    """Modelled joint -> its part by the naming conventions: the one limb
    whose path below the spine holds it, else the torso (the root, the
    spine, the neck and head, and a joint two limbs share, such as a pelvis
    both legs hang from)."""
    names, parents = list(rig.joint_names), list(rig.parents)
    paths = rigs.limb_joints(names, parents)
    if "head" in paths:
        spine = set(paths["head"])
    else:  # no head: the spine is what every limb's path shares
        shared = [set(p) for p in paths.values()]
        spine = set.intersection(*shared) if shared else set()
    limbs: Dict[int, List[str]] = {}
    for limb in PART_NAMES[1:]:
        for j in paths.get(limb, []):
            if j not in spine:
                limbs.setdefault(j, []).append(limb)
    return {names[j]: found[0] for j, found in limbs.items() if len(found) == 1}


def body_parts(rig: ModelRig, parts: Optional[Mapping[str, Sequence[str]]] = None) -> List[Part]:
    """The model's parts as (name, sorted pose columns) pairs, disjoint and
    covering the D pose columns of ``rig``.

    ``parts=None`` finds them by the rig's naming conventions
    (``rigs.limb_joints``): each modelled joint's columns go to the limb
    (``right_arm``, ``left_arm``, ``right_leg``, ``left_leg``) whose path
    below the spine holds it, the root's translation and rotation, the
    spine, neck and head (and a joint several limbs share, such as a
    pelvis both legs hang from) to ``torso``; velocity columns go with
    their joint. Parts are in ``PART_NAMES`` order; a part with no columns is
    dropped. ``parts={name: [joint names]}`` gives them by hand: every
    modelled joint must be in exactly one part (ValueError naming the
    problem otherwise)."""
    columns = _joint_columns(rig)
    modelled = list(columns)
    if parts is None:
        limb = _limb_of_joints(rig)
        grouped: Dict[str, List[int]] = {name: [] for name in PART_NAMES}
        for joint in modelled:
            grouped[limb.get(joint, "torso")].extend(columns[joint])
        return [(name, sorted(cols)) for name, cols in grouped.items() if cols]
    if not isinstance(parts, Mapping) or not parts:
        raise ValueError(f"parts must be a non-empty mapping of part name -> joint names; got {parts!r}")
    owner: Dict[str, str] = {}
    out: List[Part] = []
    for name, joints in parts.items():
        if not isinstance(name, str) or not name:
            raise ValueError(f"part names must be non-empty strings; got {name!r}")
        if isinstance(joints, str) or not isinstance(joints, Sequence) or not joints:
            raise ValueError(f"part '{name}' must list its joints by name; got {joints!r}")
        cols: List[int] = []
        for joint in joints:
            if joint not in columns:
                what = "a joint of this rig that the model does not model" if joint in rig.joint_names else \
                    "not a joint of this rig"
                raise ValueError(f"part '{name}' lists '{joint}', {what}; the modelled joints are: "
                                 + ", ".join(modelled))
            if joint in owner:
                raise ValueError(f"joint '{joint}' is in both part '{owner[joint]}' and part '{name}': every "
                                 "modelled joint must be in exactly one part")
            owner[joint] = name
            cols.extend(columns[joint])
        out.append((name, sorted(cols)))
    missing = [j for j in modelled if j not in owner]
    if missing:
        raise ValueError("every modelled joint must be in exactly one part; in none: " + ", ".join(missing))
    return out


def _column_parts(parts, D: int) -> List[Part]:
    """Parts given as (name, columns) pairs or {name: columns} with integer
    columns (for bare poses), checked by the C++ core."""
    items = parts.items() if isinstance(parts, Mapping) else parts
    try:
        out = [(str(name), sorted(int(c) for c in cols)) for name, cols in items]
    except (TypeError, ValueError):
        raise ValueError("for bare poses, parts must map a part name to its pose columns (integers); got "
                         f"{parts!r}") from None
    _core.validate_hierarchical_parts(out, D)
    return out


class HierarchicalGPLVM:
    """A hierarchical GP-LVM of poses: a scaled GPLVM per body part, and a
    root GP from the root latent space to the parts' latent points.

    >>> model = HierarchicalGPLVM(latent_dim=2).fit(data, max_iters=300, seed=0)
    >>> poses = model.predict(model.root_latent[:5])

    ``latent_dim`` is q_0 (the root); ``part_latent_dim`` each part's q_i (an
    int, or {part name: q} with 2 for the parts it leaves out).
    ``parts=None`` finds the parts from the rig of the PoseData ``fit`` is
    given (``body_parts``); ``{name: [joint names]}`` gives them by hand, and
    for bare poses ``{name: [columns]}``. ``root_beta`` is the root GP's
    fixed inverse noise variance beta_0 (its amplitude alpha_0 is 1): the
    leaf latents' prior std about 1, with noise std 1/sqrt(beta_0) per part.
    The objective (docs: the mathematics) is the parts' L_GP without their
    unit prior, plus the root's L_GP on the leaf latents. ``inducing=M``
    makes every part and the root sparse (as ``ScaledGPLVM``'s: M inducing
    inputs each, ``approximation`` "vfe", "dtc" or "fitc", starting by
    ``inducing_init``).
    """

    def __init__(self, latent_dim: int = 2, part_latent_dim: Union[int, Mapping[str, int]] = 2,
                 parts: Optional[Mapping[str, Sequence]] = None, root_beta: float = 100.0, *,
                 inducing: Optional[int] = None, approximation: str = "vfe", inducing_init: str = "kmeans"):
        self.latent_dim = _integer("latent_dim", latent_dim)
        if isinstance(part_latent_dim, Mapping):
            self.part_latent_dim: Union[int, Dict[str, int]] = {
                str(k): _integer(f"part_latent_dim['{k}']", v) for k, v in part_latent_dim.items()}
        else:
            self.part_latent_dim = _integer("part_latent_dim", part_latent_dim)
        self.parts_spec = None if parts is None else dict(parts)
        self.root_beta = as_float("root_beta", root_beta)
        if inducing is not None and (isinstance(inducing, bool) or not isinstance(inducing, (int, np.integer))
                                     or inducing < 1):
            raise ValueError(f"inducing must be a positive integer (or None: the exact model); got {inducing!r}")
        self.inducing = None if inducing is None else int(inducing)
        self.approximation = approximation
        self.inducing_init = inducing_init
        o = _core.HierarchicalFitOptions()
        o.approximation = _kind("approximation", approximation)
        o.inducing_init = _kind("inducing_init", inducing_init)
        o.root_latent_dim = self.latent_dim
        o.root_beta = self.root_beta
        o.parts = [("all", [0])]
        if isinstance(self.part_latent_dim, int):
            o.part_latent_dims = [self.part_latent_dim]
        o.validate()  # latent_dim, root_beta and an int part_latent_dim, with the core's words
        self._model: Optional[_core.HierarchicalGplvm] = None
        self._rig: Optional[Tuple[str, ModelRig]] = None
        self.fit_status: Optional[str] = None
        self.fit_iterations = 0
        self.fit_evaluations = 0
        self.history = np.empty(0)

    # -- learning ---------------------------------------------------------
    def _part_dims(self, parts: Sequence[Part]) -> List[int]:
        if isinstance(self.part_latent_dim, int):
            return [self.part_latent_dim] * len(parts)
        names = [name for name, _ in parts]
        unknown = [k for k in self.part_latent_dim if k not in names]
        if unknown:
            raise ValueError(f"part_latent_dim names {', '.join(unknown)}, not a part of this model; its parts are: "
                             + ", ".join(names))
        return [self.part_latent_dim.get(name, 2) for name in names]

    def fit_options(self, Y, rig: Optional[ModelRig] = None) -> _core.HierarchicalFitOptions:
        """The C++ options of a fit to poses Y [N, D] (of ``rig``, if known):
        the parts, their q_i, the root's q_0 and beta_0."""
        D = np.shape(Y)[1]
        if rig is not None:
            parts = body_parts(rig, self.parts_spec)
        elif self.parts_spec is None:
            raise ValueError("fitting bare poses needs parts={name: [columns]}: parts are found from a rig (fit a "
                             "PoseData, e.g. Motion.to_features)")
        else:
            parts = _column_parts(self.parts_spec, D)
        o = _core.HierarchicalFitOptions()
        o.root_latent_dim = self.latent_dim
        o.parts = parts
        o.part_latent_dims = self._part_dims(parts)
        o.root_beta = self.root_beta
        o.inducing = int(self.inducing or 0)
        o.approximation = self.approximation
        o.inducing_init = self.inducing_init
        o.validate()
        return o

    def fit(self, Y, optimizer: str = "scg", max_iters: int = 1000, seed: int = 0, *, sequences=None, trials=None,
            gtol: float = 1e-6, xtol: float = 1e-10, ftol: float = 1e-10, init_kernel=(1.0, 100.0, 1.0),
            progress: Optional[bool] = None,
            callback: Optional[IterationCallback] = None) -> "HierarchicalGPLVM":
        """Learn every part's latent points and kernel, the root's latent
        points X_0 and gamma_0 from a PoseData (its Y, sequences and rig) or
        from poses Y [N, D] (then ``parts`` must give columns).

        The keywords are ``ScaledGPLVM.fit``'s: ``optimizer`` "scg" or
        "lbfgs", ``seed`` (deterministic for a seed), ``sequences`` /
        ``trials``, the stopping rules, ``init_kernel`` (every part's start),
        ``progress`` (a bar on stderr), ``callback(info)`` (False stops). A
        KeyboardInterrupt stops at the current iterate (``fit_status``
        "interrupted") and is raised again."""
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
        options = self.fit_options(Yf, rig)
        options.sequences = [] if sequences is None else _sequences(sequences)
        options.optimizer = _kind("optimizer", optimizer)
        options.minimize.max_iters = _integer("max_iters", max_iters)
        options.minimize.gtol = as_float("gtol", gtol)
        options.minimize.xtol = as_float("xtol", xtol)
        options.minimize.ftol = as_float("ftol", ftol)
        alpha0, beta0, gamma0 = (as_float("init_kernel", v) for v in init_kernel)
        options.initial_kernel = _core.KernelParams(alpha0, beta0, gamma0)
        options.seed = _integer("seed", seed)
        options.validate()
        model, status, iters, evals, history, interrupted = _run_fit(
            lambda on_iteration: _core.fit_hierarchical_gplvm(Yf, options, on_iteration), max_iters,
            f"training hier ({optimizer})", "L", progress, callback)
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

    # -- the learned model ----------------------------------------------
    def _pose_prior(self) -> _core.PosePrior:
        """The model's joint density of a pose and its latent vector as the C++ IK's pose prior (IKSolver's)."""
        return _core.HierarchicalPrior(self.core)

    @property
    def core(self) -> _core.HierarchicalGplvm:
        """The C++ model (for other parts of gplvm_ik)."""
        if self._model is None:
            raise ValueError("the model is not fitted: call fit(data) or HierarchicalGPLVM.load(path) first")
        return self._model

    @property
    def is_fitted(self) -> bool:
        """True once ``fit`` (or ``load``) has made the model."""
        return self._model is not None

    @property
    def parts(self) -> List[Part]:
        """The parts as (name, pose columns) pairs, in order."""
        return [(p.name, list(p.columns)) for p in self.core.parts]

    @property
    def part_models(self) -> Dict[str, ScaledGPLVM]:
        """Each part's scaled GPLVM (name -> model; its Y the part's columns, its X the part's latent points)."""
        out = {}
        for p in self.core.parts:
            m = ScaledGPLVM(latent_dim=p.model.latent_dim)
            m._model = p.model
            out[p.name] = m
        return out

    ik_latent = property(lambda self: self.core.latent,
                         doc="The training frames' latent vectors as IK answers hold them (here ``latent``).")
    latent = property(lambda self: self.core.latent,
                      doc="The IK's latent vector per frame, [X_0, X_1, ..., X_P] side by side [N, q_0 + sum q_i].")
    root_latent = property(lambda self: self.core.root.X, doc="The root's latent points X_0 [N, q_0].")
    leaf_latent = property(lambda self: self.core.root.Y, doc="The parts' latent points [X_1 ... X_P] [N, sum q_i].")
    Y = property(lambda self: self.core.Y, doc="Training poses [N, D].")
    sequences = property(lambda self: [tuple(s) for s in self.core.sequences],
                         doc="The training sequences, (start, stop) frame ranges.")
    # What code written for ScaledGPLVM asks of any model.
    dynamics = None
    has_back_constraints = False
    is_sparse = property(lambda self: self.core.root.is_sparse, doc="True for a model with inducing points.")

    @property
    def rig(self) -> Optional[ModelRig]:
        """What the model was trained on (a ``ModelRig``, as ``ScaledGPLVM.rig``), or None."""
        text = self.core.rig_json
        if not text:
            return None
        if self._rig is None or self._rig[0] != text:
            self._rig = (text, ModelRig.from_json(text))
        return self._rig[1]

    def objective(self) -> float:
        """L at the learned parameters: the parts' L_GP without their unit prior, plus the root's L_GP."""
        m = self.core
        parts = sum(p.model.objective() - 0.5 * float(np.sum(p.model.X ** 2)) for p in m.parts)
        return parts + m.root.objective()

    def predict(self, X0):
        """The mean pose [M, D] at root latent points X0 [M, q_0] (or one point [q_0]: a pose [D])."""
        X0 = np.asarray(X0, float)
        one = X0.ndim == 1
        out = self.core.predict(as_matrix("X0", np.atleast_2d(X0), shape_hint="[M, q_0]"))
        return out[0] if one else out

    # -- files ------------------------------------------------------------
    def save(self, path) -> None:
        """Write the versioned binary model file (atomically)."""
        self.core.save(os.fspath(path))

    @classmethod
    def load(cls, path) -> "HierarchicalGPLVM":
        """Read a hierarchical model file written by ``save`` (Python or C++);
        a scaled GPLVM's file raises FileFormatError saying to use
        ``ScaledGPLVM.load`` or ``load_model``."""
        core = _core.HierarchicalGplvm.load(os.fspath(path))
        dims = {p.name: p.model.latent_dim for p in core.parts}
        same = len(set(dims.values())) == 1
        root = core.root
        self = cls(latent_dim=core.root_latent_dim, part_latent_dim=next(iter(dims.values())) if same else dims,
                   root_beta=root.beta, inducing=root.num_inducing if root.is_sparse else None,
                   approximation=root.approximation if root.is_sparse else "vfe")
        self._model = core
        try:
            self.rig
        except ValueError as exc:
            raise _core.FileFormatError(f"model file '{os.fspath(path)}': {exc}") from None
        return self

    def __repr__(self) -> str:
        if self._model is None:
            return f"HierarchicalGPLVM(latent_dim={self.latent_dim}, part_latent_dim={self.part_latent_dim!r}, " \
                   "not fitted)"
        m = self._model
        parts = ", ".join(f"{p.name}: q={p.model.latent_dim}, {len(p.columns)} columns" for p in m.parts)
        sparse = f", inducing={m.root.num_inducing}, approximation='{m.root.approximation}'" if m.root.is_sparse else ""
        return (f"HierarchicalGPLVM(latent_dim={m.root_latent_dim}{sparse}, N={m.num_points}, D={m.output_dim}, "
                f"parts=[{parts}], L={self.objective():.6g})")


def load_model(path) -> Union[ScaledGPLVM, HierarchicalGPLVM]:
    """The model in the file at ``path``, of the kind its header names: a
    ``ScaledGPLVM`` or a ``HierarchicalGPLVM``."""
    if _core.model_file_kind(os.fspath(path)) == "hierarchical":
        return HierarchicalGPLVM.load(path)
    return ScaledGPLVM.load(path)
