"""The experiment the ``gplvm-ik`` command runs, as functions: BVH file
specs (``path.bvh:START-END``), length units, training subsets, fitting a
model of a kind, solving a test path with a method, and its metrics. The
command (cli.py) and the examples build on these."""

from __future__ import annotations

import os
import re
import time
from dataclasses import dataclass
from typing import Dict, List, Optional, Tuple

import numpy as np

from gplvm_ik import evaluation, rigs
from gplvm_ik.baselines import DLSSolver, NearestPoseSolver, OracleSolver
from gplvm_ik.ik import IKSolver, TrajectoryResult
from gplvm_ik.mocap import PoseData, load_bvh
from gplvm_ik.model import ScaledGPLVM
from gplvm_ik.skeleton import Skeleton

# What each --method trains (keyword arguments of ScaledGPLVM; None: no model).
MODEL_KINDS = {
    "sgplvm": {},                                   # today's default IK
    "paper": {},                                    # the same model, restarts=0: the paper's method exactly
    "dls": None,                                    # classical IK from the home pose
    "nn": None,                                     # the nearest training pose, then DLS from it
    "bc": {"back_constraints": "rbf"},
    "gpdm": {"dynamics": "gpdm"},
    "bgpdm": {"dynamics": "balanced"},
    "bc+gpdm": {"back_constraints": "rbf", "dynamics": "gpdm"},
    "lle": {"topology": "lle"},                     # the LLE topology prior (method.md section 8)
    "bc+lle": {"back_constraints": "rbf", "topology": "lle"},
    "oracle": {},                                   # diagnostic: needs the true poses
}
METHODS = tuple(MODEL_KINDS)
# What `gplvm-ik train --kind` makes: every method with a model of its own
# (the oracle is a diagnostic of a model, not a kind of one).
TRAIN_KINDS = tuple(m for m, kind in MODEL_KINDS.items() if kind is not None and m != "oracle")
ADULT_HEIGHT_MM = 1550.0  # head to toe along the skeleton, an adult of about 1.7 m
KNOWN_UNITS = {"millimetres": 1.0, "centimetres": 10.0, "inches": 25.4, "CMU ASF units": 1000 * 2.54 / 45.0,
               "metres": 1000.0}


class CommandError(Exception):
    """A problem with the command line or its inputs: one line, exit 2."""


# -- inputs ---------------------------------------------------------------------

@dataclass
class FileSpec:
    """A BVH file and optionally a frame range of it: ``path``, ``start``,
    ``stop`` (frames at 25 Hz, stop exclusive; None for the whole file)."""
    path: str
    start: Optional[int] = None
    stop: Optional[int] = None

    @property
    def label(self) -> str:
        """The file's name, with ``:START-END`` for a range."""
        name = os.path.basename(self.path)
        return name if self.start is None else f"{name}:{self.start}-{self.stop}"


def parse_spec(text: str) -> FileSpec:
    """``path.bvh`` or ``path.bvh:START-END`` (frames at 25 Hz, END exclusive)."""
    m = re.match(r"^(.*\.bvh):(\d+)-(\d+)$", text, re.IGNORECASE)
    if m:
        start, stop = int(m.group(2)), int(m.group(3))
        if stop <= start:
            raise CommandError(f"bad frame range in '{text}': END must be greater than START")
        spec = FileSpec(m.group(1), start, stop)
    elif re.search(r":[^/\\]*$", text) and not os.path.exists(text):
        raise CommandError(f"bad frame range in '{text}': use path.bvh:START-END with whole numbers")
    else:
        spec = FileSpec(text)
    if not os.path.isfile(spec.path):
        raise CommandError(f"no such file: {spec.path}")
    return spec


def load_spec(spec: FileSpec, fps: float = 25.0, joints=None, effectors=None, velocities: bool = False) -> PoseData:
    """A file spec's poses (``Motion.to_features``: ``joints`` a preset or
    names, ``effectors`` the skeleton's effectors, default the common ones,
    ``velocities`` the velocity columns), cut to its range (CommandError for a
    range outside the file)."""
    data = load_bvh(spec.path).to_features(fps=fps, joints=joints, effectors=effectors, velocities=velocities)
    if spec.start is not None and spec.stop is not None:
        n = len(data.Y)
        if spec.start >= n or spec.stop > n:
            raise CommandError(f"frame range {spec.start}-{spec.stop} is outside {spec.path} "
                               f"({n} frames at {fps:g} Hz)")
        data.Y = data.Y[spec.start:spec.stop]
        data.trials = [(0, spec.stop - spec.start)]
    data.sources = [spec.label]
    return data


def infer_mm_per_unit(skeleton: Skeleton):
    """Millimetres per file unit from the skeleton's size: the longest bone
    path from the head (head to toe) is taken as an adult's 1.55 m, then
    snapped to a common unit when one is within 25%."""
    names = [n.lower() for n in skeleton.joint_names]
    parents = skeleton.parents
    lengths = np.linalg.norm(skeleton.offsets, axis=1)
    head = next((j for j, n in enumerate(names) if n.split(":")[-1].endswith("head")), None)
    adj: Dict[int, List[Tuple[int, float]]] = {j: [] for j in range(len(names))}
    for j, p in enumerate(parents):
        if p >= 0:
            adj[j].append((p, lengths[j]))
            adj[p].append((j, lengths[j]))
    start = head if head is not None else 0
    dist = {start: 0.0}
    stack = [start]
    while stack:
        j = stack.pop()
        for k, w in adj[j]:
            if k not in dist:
                dist[k] = dist[j] + w
                stack.append(k)
    span = max(dist.values())
    if span <= 0:
        raise CommandError("cannot infer the length unit from a skeleton of zero size; pass --mm-per-unit")
    raw = ADULT_HEIGHT_MM / span
    for name, mm in KNOWN_UNITS.items():
        if abs(np.log(raw / mm)) < np.log(1.25):
            return mm, name
    return raw, "a scale inferred from the skeleton's size"


def check_same_layout(train: PoseData, test: PoseData, label: str):
    """CommandError unless ``test`` models the joints ``train`` does, in the same layout."""
    if test.modelled_joints != train.modelled_joints:
        raise CommandError(f"{label} does not share the modelled joints of the training data "
                           f"({test.modelled_joints} vs {train.modelled_joints})")
    if test.skeleton.feature_dim != train.skeleton.feature_dim:
        raise CommandError(f"{label} has a different pose layout from the training data")


def subsample(data: PoseData, max_frames: Optional[int]) -> PoseData:
    """At most ``max_frames`` evenly spaced frames of ``data`` (all of it for None)."""
    if not max_frames or len(data.Y) <= max_frames:
        return data
    idx = np.linspace(0, len(data.Y) - 1, max_frames).round().astype(int)
    starts = sorted({int(np.searchsorted(idx, a)) for a, _ in data.trials if np.searchsorted(idx, a) < len(idx)})
    starts = starts if starts and starts[0] == 0 else [0] + starts
    trials = [(s, e) for s, e in zip(starts, starts[1:] + [len(idx)]) if e > s]
    return PoseData(Y=data.Y[idx], skeleton=data.skeleton, fps=data.fps, trials=trials, rig=data.rig,
                    sources=data.sources)


def home_pose(data: PoseData) -> np.ndarray:
    """The mean of the trials' first poses, quaternions renormalised."""
    y = np.mean([data.Y[a] for a, _ in data.trials], axis=0)
    s, P = 3 * len(data.skeleton.translated_joints), data.skeleton.pose_dim  # velocity columns (if any) after P
    q = y[s:P].reshape(-1, 4)
    y[s:P] = (q / np.linalg.norm(q, axis=1, keepdims=True)).ravel()
    return y


def parse_joints(text: Optional[str]):
    """``--joints``: a preset (upper, arms, full) or a comma list of joint names."""
    if text is None:
        return None
    if "," not in text and text in rigs.PRESETS:
        return text
    names = [n.strip() for n in text.split(",") if n.strip()]
    if len(names) == 1 and names[0] not in rigs.PRESETS and not names[0]:
        raise CommandError("--joints needs a preset (" + ", ".join(rigs.PRESETS) + ") or joint names")
    if len(names) == 1:
        raise CommandError(f"unknown joint preset '{text}'; choose one of: {', '.join(rigs.PRESETS)}, or a comma "
                           "list of two or more joint names")
    return names


@dataclass(frozen=True)
class Goals:
    """The goals of a path: the effectors whose positions are targets, and
    those of them whose world orientation is a goal too (a headset's
    rotation, an observed joint's rotation)."""
    effectors: Tuple[str, ...] = ("right_hand",)
    oriented: Tuple[str, ...] = ()

    def __post_init__(self):
        if not self.effectors:
            raise CommandError("at least one effector is needed")
        if len(set(self.effectors)) != len(self.effectors):
            raise CommandError(f"an effector is named twice in {', '.join(self.effectors)}")
        stray = [n for n in self.oriented if n not in self.effectors]
        if stray:
            raise CommandError("orientation goals need their effector among the effectors "
                               f"({', '.join(self.effectors)}); not among them: {', '.join(stray)}")

    @classmethod
    def parse(cls, effectors: Optional[str], orientation: Optional[str] = None) -> "Goals":
        """From ``--effectors a,b,c`` (default right_hand) and ``--orientation a``."""
        def names(text):
            out = tuple(n.strip() for n in text.split(",")) if text else ()
            if any(not n for n in out):
                raise CommandError(f"empty effector name in '{text}'")
            return out
        return cls(names(effectors) or ("right_hand",), names(orientation))

    @property
    def label(self) -> str:
        """A short name of the goals, e.g. ``right_hand+head +head orientation``."""
        return "+".join(self.effectors) + "".join(f" +{n} orientation" for n in self.oriented)

    def targets(self, data: PoseData) -> np.ndarray:
        """The effectors' positions along ``data``'s poses [T, E, 3] (file units)."""
        return np.stack([data.skeleton.effector_positions(data.Y, e) for e in self.effectors], axis=1)

    def orientations(self, data: PoseData) -> Optional[Dict[str, np.ndarray]]:
        """The oriented effectors' world orientations along ``data``'s poses, name -> [T, 4]; None without any."""
        if not self.oriented:
            return None
        return {e: data.skeleton.effector_orientations(data.Y, e) for e in self.oriented}


# -- the experiment -------------------------------------------------------------

def fit_model(data: PoseData, latent_dim: int, max_iters: int, seed: int, progress: bool = True, **kind):
    """(a ScaledGPLVM of ``kind``, e.g. ``back_constraints="rbf"``, fitted to ``data``; seconds it took)."""
    t0 = time.perf_counter()
    model = ScaledGPLVM(latent_dim=latent_dim, **kind).fit(data, max_iters=max_iters, seed=seed, progress=progress)
    return model, time.perf_counter() - t0


def solve_test(method: str, model, train: PoseData, test: PoseData, progress: bool = False,
               goals: Goals = Goals(), restarts: Optional[int] = None,
               velocity_from_previous: bool = False) -> Tuple[TrajectoryResult, np.ndarray]:
    """Solves the goals' path along ``test`` (its effectors' true positions,
    and orientations where asked) with ``test``'s own skeleton; returns
    (result, targets [T, E, 3]). ``restarts``: the IK's, for a learned
    method (default: 0 for paper, else 2); ``velocity_from_previous``: the
    IK's rule for velocity columns (see IKSolver)."""
    targets = goals.targets(test)
    orient = goals.orientations(test)
    effectors = list(goals.effectors)
    if method == "dls":
        return DLSSolver(test.skeleton, home_pose(train), effectors).solve_trajectory(targets, orient), targets
    if method == "nn":
        return NearestPoseSolver(train, test.skeleton, effectors).solve_trajectory(targets, orient), targets
    if method == "oracle":
        return OracleSolver(model, test.skeleton, effectors).solve_trajectory(targets, test.Y, orient), targets
    if restarts is None:
        restarts = 0 if method == "paper" else 2
    solver = IKSolver(model, test.skeleton, effectors, restarts=restarts,
                      velocity_from_previous=velocity_from_previous)
    return solver.solve_trajectory(targets, progress=progress, orientations=orient), targets


def _stats(values) -> dict:
    return {"mean": float(np.mean(values)), "max": float(np.max(values))} if len(values) else {"mean": 0.0, "max": 0.0}


def test_metrics(method, result: TrajectoryResult, test: PoseData, label: str, mm_per_unit: float,
                 model=None, train: Optional[PoseData] = None, goals: Optional[Goals] = None) -> dict:
    """method.md section 6's metrics of one solved path; with ``goals``, also
    each goal's error by FK of the solved poses against the true path
    (``effectors``: name -> err_mm, and orientation_err_deg where oriented)."""
    pose_err = evaluation.pose_errors_deg(test.skeleton, result.Y, test.Y)
    step_err = evaluation.pose_step_errors_deg(test.skeleton, result.Y, test.Y)
    jump = None
    if model is not None and train is not None and result.X.shape[1] > 0:
        jump = evaluation.latent_jump_ratio(result.X, model.X, train.trials)
    hand = result.errors * mm_per_unit
    ms = result.ms_per_frame
    per_effector = {}
    if goals is not None:
        for name in goals.effectors:
            err = evaluation.hand_errors(test.skeleton, result.Y, test.skeleton.effector_positions(test.Y, name), name)
            entry = {"err_mm": _stats(err * mm_per_unit)}
            if name in goals.oriented:
                entry["orientation_err_deg"] = _stats(evaluation.orientation_errors_deg(
                    test.skeleton, result.Y, test.skeleton.effector_orientations(test.Y, name), name))
            per_effector[name] = entry
    return {
        "file": label,
        "frames": int(len(test.Y)),
        "goals": None if goals is None else goals.label,
        "effectors": per_effector,
        "hand_err_mm": _stats(hand),
        "pose_err_deg": _stats(pose_err),
        "pose_step_err_deg": _stats(step_err),
        "latent_jump_ratio": jump,
        "ms_per_frame": {"median": float(np.median(ms)), "p95": float(np.percentile(ms, 95)),
                         "p99": float(np.percentile(ms, 99)), "max": float(np.max(ms))},
        "converged_fraction": result.converged_fraction,
    }
