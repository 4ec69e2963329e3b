"""Skeletons: a joint tree, a feature layout and forward kinematics, a thin
layer over the C++ ``gplvm_ik::Skeleton`` (method.md sections 1 and 4)."""

from __future__ import annotations

import os
from typing import List, Optional, Sequence, Union

import numpy as np

from gplvm_ik import _core, rigs
from gplvm_ik._arrays import as_matrix, as_vector


class Skeleton:
    """A joint tree with a pose-vector layout.

    A pose y (length ``feature_dim``) holds 3 numbers per translated joint
    (added to its bone offset; the first is the root position), then one
    quaternion (w, x, y, z) per rotated joint. Other joints keep their fixed
    local rotation. With ``velocity_fps`` > 0 the pose vector carries, after
    those ``pose_dim`` entries, as many more: the finite-difference rate
    fps (y_t - y_{t-1}) of each (the root's linear velocity and each
    quaternion's rate, from which the joint's angular velocity follows;
    style-based IK's velocity features), which forward kinematics ignores.
    Effectors are named points fixed in a joint's frame
    (``with_effectors`` adds more); the common ones detected on a rig are
    ``"right_hand"``, ``"left_hand"``, ``"head"``, ``"right_foot"``,
    ``"left_foot"`` and ``"pelvis"``.

    ``channels`` are the BVH channels of each joint (``Xposition``, ...,
    ``Zrotation``) of the file the skeleton was read from, for checking a
    model's rig (``ScaledGPLVM.rig``); None when not known (a skeleton
    made here or read from a skeleton file, which does not keep them).
    """

    def __init__(self, names: Sequence[str], parents: Union[Sequence[int], np.ndarray], offsets, fixed_rotations=None,
                 translated_joints: Sequence[int] = (0,), rotated_joints: Optional[Sequence[int]] = None,
                 effectors=(), velocity_fps: float = 0.0, channels: Optional[Sequence[Sequence[str]]] = None):
        names = [str(n) for n in names]
        if channels is not None and len(channels) != len(names):
            raise ValueError(f"channels must list each joint's channels ({len(names)} joints); got {len(channels)}")
        self.channels: Optional[List[List[str]]] = None if channels is None else [[str(c) for c in cs]
                                                                                   for cs in channels]
        offsets = as_matrix("offsets", offsets, shape_hint="[J, 3]")
        if fixed_rotations is None:
            fixed_rotations = np.tile([1.0, 0.0, 0.0, 0.0], (len(names), 1))
        if rotated_joints is None:
            rotated_joints = range(len(names))
        eff = [(str(n), int(j), as_vector("effector offset", o)) for n, j, o in effectors]
        self._core = _core.Skeleton(names, [int(p) for p in parents], offsets,
                                    as_matrix("fixed_rotations", fixed_rotations, shape_hint="[J, 4]"),
                                    [int(j) for j in translated_joints],
                                    [int(j) for j in rotated_joints], eff, float(velocity_fps))

    @classmethod
    def _wrap(cls, core: _core.Skeleton) -> "Skeleton":
        self = cls.__new__(cls)
        self._core = core
        self.channels = None
        return self

    # -- description --------------------------------------------------------
    @property
    def core(self) -> _core.Skeleton:
        """The C++ ``gplvm_ik::Skeleton`` this wraps (``gplvm_ik._core.Skeleton``)."""
        return self._core

    joint_names = property(lambda self: list(self._core.names), doc="Joint names [J].")
    parents = property(lambda self: np.asarray(self._core.parents), doc="Parent index per joint; -1 for a root.")
    offsets = property(lambda self: self._core.offsets, doc="Bone offsets [J, 3] in the parent's frame.")
    fixed_rotations = property(lambda self: self._core.fixed_rotations,
                               doc="Local rotations [J, 4] of joints not in the pose vector.")
    translated_joints = property(lambda self: list(self._core.translated_joints),
                                 doc="Joints with a translation in the pose vector, in its order.")
    rotated_joints = property(lambda self: list(self._core.rotated_joints),
                              doc="Joints with a quaternion in the pose vector, in its order.")
    feature_dim = property(lambda self: self._core.feature_dim, doc="Length D of a pose vector.")
    pose_dim = property(lambda self: self._core.pose_dim,
                        doc="The entries forward kinematics reads (D without the velocity columns).")
    velocity_fps = property(lambda self: self._core.velocity_fps,
                            doc="The rate of the velocity columns in Hz, 0 without them.")
    has_velocities = property(lambda self: self._core.velocity_fps > 0,
                              doc="Whether the pose vector carries velocity columns.")
    num_joints = property(lambda self: self._core.num_joints, doc="Number of joints J.")

    @property
    def effectors(self):
        """Effector names."""
        return [name for name, _, _ in self._core.effectors]

    def effector(self, name: str):
        """(joint name, offset [3]) of an effector."""
        _, joint, offset = self._core.effectors[self._core.effector_index(name)]
        return self.joint_names[joint], np.asarray(offset)

    def joint_index(self, name: str) -> int:
        """Index of the joint called ``name`` (ValueError naming the joints there are)."""
        return self._core.joint_index(name)

    def feature_names(self):
        """A name per pose-vector entry, e.g. ``Hips.tx`` or ``RightArm.qw``."""
        names = self.joint_names
        out = [f"{names[j]}.t{a}" for j in self.translated_joints for a in "xyz"]
        out += [f"{names[j]}.q{a}" for j in self.rotated_joints for a in "wxyz"]
        return out + [f"{n}.rate" for n in out] if self.has_velocities else out

    def rest_pose(self):
        """A pose vector with zero translations and the fixed rotations."""
        y = np.zeros(self.feature_dim)
        fixed = self.fixed_rotations
        for j in self.rotated_joints:
            s = self._core.rotation_slot(j)
            y[s:s + 4] = fixed[j]
        return y

    # -- kinematics ----------------------------------------------------------
    def _poses(self, Y):
        Y = np.asarray(Y)
        single = Y.ndim == 1
        return as_matrix("Y", Y[None, :] if single else Y, shape_hint="[T, D]"), single

    def joint_positions(self, Y):
        """World positions of every joint: [T, J, 3] for poses Y [T, D], [J, 3] for one pose."""
        Ym, single = self._poses(Y)
        P = self._core.joint_positions_batch(Ym).reshape(len(Ym), self.num_joints, 3)
        return P[0] if single else P

    def effector_positions(self, Y, name: str = "right_hand"):
        """Effector positions [T, 3] for poses Y [T, D] ([3] for one pose), file units."""
        Ym, single = self._poses(Y)
        P = self._core.effector_positions(Ym, self._core.effector_index(name))
        return P[0] if single else P

    def effector_orientations(self, Y, name: str = "right_hand"):
        """World orientations [T, 4] (w, x, y, z with w >= 0) of the effector's
        frame, its joint's frame, for poses Y [T, D] ([4] for one pose): what
        an orientation goal on that effector asks for (a headset's rotation
        for ``head``, a joint's observed rotation for an effector at it)."""
        Ym, single = self._poses(Y)
        Q = self._core.effector_orientations(Ym, self._core.effector_index(name))
        return Q[0] if single else Q

    def local_transforms(self, Y):
        """Each joint's transform in its parent's frame, per pose of Y [T, D]:
        rotations [T, J, 4] (unit w, x, y, z: the pose's quaternion, or the
        joint's fixed rotation) and translations [T, J, 3] (the bone offset
        plus the pose's translation, if the joint has one). FK composes them:
        R_j = R_parent R(q_j), P_j = P_parent + R_parent (o_j + t_j)."""
        Ym, _ = self._poses(Y)
        c, T, J = self._core, len(Ym), self.num_joints
        quats = np.tile(self.fixed_rotations, (T, 1, 1))
        trans = np.tile(self.offsets, (T, 1, 1))
        for j in range(J):
            s = c.rotation_slot(j)
            if s >= 0:
                q = Ym[:, s:s + 4]
                quats[:, j] = q / np.linalg.norm(q, axis=1, keepdims=True)
            s = c.translation_slot(j)
            if s >= 0:
                trans[:, j] += Ym[:, s:s + 3]
        return quats, trans

    def effector_jacobian(self, y, name: str = "right_hand"):
        """d(effector position)/dy [3, D] at one pose y [D] (analytic)."""
        return self._core.effector_jacobian(as_vector("y", y), self._core.effector_index(name))

    # -- variants and files --------------------------------------------------
    def with_offsets(self, offsets) -> "Skeleton":
        """The same skeleton with other bone offsets (another person's bone lengths)."""
        c = self._core
        return Skeleton(c.names, c.parents, offsets, c.fixed_rotations, c.translated_joints,
                        c.rotated_joints, c.effectors, c.velocity_fps, self.channels)

    def with_effectors(self, effectors) -> "Skeleton":
        """The same skeleton with more effectors (or others in place of those
        of the same name). ``effectors`` is a sequence of names or a mapping
        name -> joint name | (joint name, offset [3] in that joint's frame) |
        None. A name alone is a common effector (``right_hand``,
        ``left_hand``, ``head``, ``right_foot``, ``left_foot``, ``pelvis``),
        placed by the rig's naming conventions as ``Motion.to_features``
        places it (hand tips through the fixed rotations of the joints
        between wrist and tip; a skeleton keeps no End Sites, so a hand
        without a tip joint sits at its wrist), or a joint's name: an
        effector at that joint (orientation goals on observed joints).
        Common effectors must hang on a rotated (modelled) joint or on a
        child of one.

        >>> sk = data.skeleton.with_effectors(["left_hand", "head"])
        >>> sk = sk.with_effectors({"headset": ("CC_Base_Head", [0.0, 8.0, 10.0])})
        """
        c = self._core
        sites = rigs.resolve_effectors(effectors, self.joint_names, self.parents, self.offsets, self.fixed_rotations)
        rigs.require_modelled(sites, self.joint_names, self.parents, self.rotated_joints, "this skeleton")
        new = {site.name: (site.name, site.joint, site.offset) for site in sites}
        kept = [new.pop(name, (name, j, o)) for name, j, o in c.effectors]
        return Skeleton(c.names, c.parents, c.offsets, c.fixed_rotations, c.translated_joints, c.rotated_joints,
                        kept + list(new.values()), c.velocity_fps, self.channels)

    def save(self, path) -> None:
        """Write the versioned binary skeleton file (atomically)."""
        self._core.save(os.fspath(path))

    @classmethod
    def load(cls, path) -> "Skeleton":
        """Read a skeleton file written by ``save`` (or by C++ ``Skeleton::save``);
        it keeps no BVH channels (``channels`` is None)."""
        return cls._wrap(_core.Skeleton.load(os.fspath(path)))

    def __repr__(self) -> str:
        return (f"Skeleton({self.num_joints} joints, D = {self.feature_dim}"
                + (f" with velocity columns at {self.velocity_fps:g} Hz" if self.has_velocities else "") + ", "
                f"effectors {self.effectors})")
