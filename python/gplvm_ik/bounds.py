"""Bounds from the data: where the root may go (``root=``) and how far each
modelled joint may turn (``limits=``), as every solver takes them.

Root modes. ``"free"`` (the default): the root (the skeleton's root joint:
its translation and its rotation in the body frame, the heading removed)
moves as any other entry. ``"bounded"``: each root entry within its range in
the training poses, widened on each side by ``root_margin`` of that range,
and the translation by ``root_pad_mm`` more (default 10% and 2 cm), so the
hips do not fly to reach a target. ``"fixed"``: the root stays at the start
pose's (the learned IK: each frame's warm start, so a path's start;
classical IK: its home pose).

Joint limits. ``"off"`` (the default): the learned search keeps each entry
within its training range widened by the range itself, classical IK has no
limit. ``"data"``: each modelled joint's quaternion entries (w, x, y, z)
within their training range widened by ``limit_margin`` of it (default 10%):
a box on the joint's features, the representation the model itself uses.

The learned IK (``IKSolver``) applies both in C++ from its model's poses;
the classical solvers (``DLSSolver``, ``NearestPoseSolver``) take the box
``pose_box`` makes from their training poses.
"""

from __future__ import annotations

from typing import Optional, Tuple

import numpy as np

from gplvm_ik.skeleton import Skeleton
from gplvm_ik.units import infer_mm_per_unit

ROOT_MODES = ("free", "bounded", "fixed")
LIMITS = ("off", "data")
ROOT_MARGIN = 0.1
ROOT_PAD_MM = 20.0
LIMIT_MARGIN = 0.1


def check_root_mode(root: str) -> str:
    """``root`` if it is one of ROOT_MODES; ValueError naming them otherwise."""
    if root not in ROOT_MODES:
        raise ValueError(f"root must be one of {', '.join(repr(m) for m in ROOT_MODES)}; got {root!r}")
    return root


def check_limits(limits: str) -> str:
    """``limits`` if it is one of LIMITS; ValueError naming them otherwise."""
    if limits not in LIMITS:
        raise ValueError(f"limits must be one of {', '.join(repr(m) for m in LIMITS)}; got {limits!r}")
    return limits


def check_margin(name: str, value: float) -> float:
    """``value`` as a float if finite and >= 0; ValueError naming ``name`` otherwise."""
    value = float(value)
    if not (np.isfinite(value) and value >= 0):
        raise ValueError(f"{name} must be finite and >= 0; got {value!r}")
    return value


def root_columns(skeleton: Skeleton) -> Tuple[np.ndarray, np.ndarray]:
    """(translation columns, rotation columns) of the skeleton's root joints in a pose."""
    roots = [j for j, p in enumerate(skeleton.parents) if p < 0]
    translated, rotated = skeleton.translated_joints, skeleton.rotated_joints
    t = [3 * translated.index(j) + c for j in roots if j in translated for c in range(3)]
    start = 3 * len(translated)
    r = [start + 4 * rotated.index(j) + c for j in roots if j in rotated for c in range(4)]
    return np.array(t, dtype=int), np.array(r, dtype=int)


def joint_columns(skeleton: Skeleton) -> np.ndarray:
    """The quaternion columns of every modelled joint but the roots, in a pose."""
    roots = {j for j, p in enumerate(skeleton.parents) if p < 0}
    start = 3 * len(skeleton.translated_joints)
    return np.array([start + 4 * k + c for k, j in enumerate(skeleton.rotated_joints) if j not in roots
                     for c in range(4)], dtype=int)


def root_pad(skeleton: Skeleton, pad_mm: float, mm_per_unit: Optional[float] = None) -> float:
    """``pad_mm`` in the skeleton's file units (its unit inferred from its size unless given)."""
    pad_mm = check_margin("the root's pad (root_pad_mm)", pad_mm)
    if mm_per_unit is None:
        mm_per_unit = infer_mm_per_unit(skeleton)[0]
    if not (np.isfinite(mm_per_unit) and mm_per_unit > 0):
        raise ValueError(f"mm_per_unit must be finite and > 0; got {mm_per_unit!r}")
    return pad_mm / float(mm_per_unit)


def pose_box(skeleton: Skeleton, Y_train, start_pose, root: str = "free", limits: str = "off",
             root_margin: float = ROOT_MARGIN, root_pad_mm: float = ROOT_PAD_MM, limit_margin: float = LIMIT_MARGIN,
             mm_per_unit: Optional[float] = None) -> Tuple[np.ndarray, np.ndarray]:
    """The box (lower [D], upper [D]) a classical solver keeps the pose in:
    +-infinity but on the root's entries (``root``) and the modelled joints'
    (``limits``); empty arrays when neither bounds anything. ``Y_train``
    [N, D] gives the ranges (needed for "bounded" and "data"), ``start_pose``
    [D] the root of "fixed"."""
    check_root_mode(root)
    check_limits(limits)
    root_margin = check_margin("root_margin", root_margin)
    limit_margin = check_margin("limit_margin", limit_margin)
    D = skeleton.feature_dim
    if root == "free" and limits == "off":
        return np.zeros(0), np.zeros(0)
    lower, upper = np.full(D, -np.inf), np.full(D, np.inf)
    Y = None if Y_train is None else np.asarray(Y_train, float)

    def widen(cols, margin, extra=0.0):
        lo, hi = Y[:, cols].min(axis=0), Y[:, cols].max(axis=0)
        pad = margin * (hi - lo) + extra
        lower[cols], upper[cols] = lo - pad, hi + pad

    if limits == "data":
        widen(joint_columns(skeleton), limit_margin)
    t, r = root_columns(skeleton)
    if root == "fixed":
        start = np.asarray(start_pose, float)
        cols = np.concatenate([t, r])
        lower[cols] = upper[cols] = start[cols]
    elif root == "bounded":
        widen(t, root_margin, root_pad(skeleton, root_pad_mm, mm_per_unit))
        widen(r, root_margin)
    return lower, upper
