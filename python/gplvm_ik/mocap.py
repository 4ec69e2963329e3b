"""Motion capture as training data: motions, their features and poses.

``load_bvh(path)`` returns a ``Motion`` (the skeleton as the file defines it,
per-frame channels; the format itself is ``gplvm_ik.bvh``);
``Motion.to_features()`` turns it into the pose features of method.md
section 1 (``PoseData``), at the file's frame rate or resampled to another,
with velocity columns
(``finite_difference_rates``) where asked; ``write_bvh`` (``PoseData.to_bvh``)
writes poses back so any BVH viewer can show them.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field, replace
from typing import List, Optional, Sequence, Tuple, Union

import numpy as np

from gplvm_ik import rigs, rotations
from gplvm_ik.bvh import BvhError, read_bvh, write_bvh
from gplvm_ik.gltf import write_gltf
from gplvm_ik.model_rig import ModelRig
from gplvm_ik.skeleton import Skeleton

_UP = {"x": np.array([1.0, 0, 0]), "y": np.array([0, 1.0, 0]), "z": np.array([0, 0, 1.0])}


class Motion:
    """A motion as a BVH file defines it: skeleton, frame time and channels.

    ``joint_names``, ``parents`` and ``offsets`` describe the joints (End Sites
    are in ``end_sites``); ``values`` [T, C] holds the raw channels.
    """

    def __init__(self, joint_names, parents, offsets, channels, end_sites, frame_time, values,
                 source: str = ""):
        self.joint_names = list(joint_names)
        self.parents = np.asarray(parents, dtype=int)
        self.offsets = np.asarray(offsets, float)
        self.channels = [list(c) for c in channels]
        self.end_sites = list(end_sites)
        self.frame_time = float(frame_time)
        self.values = np.asarray(values, float)
        self.source = source
        self._columns = []
        start = 0
        for c in self.channels:
            self._columns.append(list(range(start, start + len(c))))
            start += len(c)
        self._skeleton: Optional[Skeleton] = None

    # -- basic facts ----------------------------------------------------------
    @property
    def num_frames(self) -> int:
        """Number of frames T."""
        return len(self.values)

    @property
    def fps(self) -> float:
        """Frames per second (1 / ``frame_time``)."""
        return 1.0 / self.frame_time

    @property
    def duration(self) -> float:
        """Seconds from the first frame to the last."""
        return (self.num_frames - 1) * self.frame_time

    @property
    def has_reference_frame(self) -> bool:
        """True when frame 0 is a reference pose (a T-pose whose angles are
        whole degrees, as in CMU's BVH conversions) and the motion starts at
        frame 1: frame 1 is not whole degrees, and the jump from frame 0 to
        frame 1 is over 5 times the median frame-to-frame jump."""
        cols = [c for names, cs in zip(self.channels, self._columns)
                for n, c in zip(names, cs) if n.endswith("rotation")]
        v = self.values[:, cols]
        if len(v) < 3 or not cols:
            return False
        whole = lambda row: bool(np.all(np.abs(row - np.round(row)) < 1e-9))  # noqa: E731
        if not whole(v[0]) or whole(v[1]):
            return False
        jumps = np.max(np.abs(np.diff(v, axis=0)), axis=1)
        return bool(jumps[0] > 5 * np.median(jumps[1:]) + 1e-9)

    def cut(self, start: int, stop: int) -> "Motion":
        """The file's frames ``start`` to ``stop - 1`` (0-based, counted at
        the file's own rate) as a Motion of their own: the same skeleton and
        frame time. ValueError for a range outside the motion."""
        start, stop = int(start), int(stop)
        if not 0 <= start < stop <= self.num_frames:
            raise ValueError(f"frames {start}-{stop} are outside {os.path.basename(self.source) or 'the motion'} "
                             f"(frames 0-{self.num_frames}, END exclusive, at {format_rate(self.fps)})")
        return Motion(self.joint_names, self.parents, self.offsets, self.channels, self.end_sites, self.frame_time,
                      self.values[start:stop], self.source)

    # -- channels as rotations and translations --------------------------------
    def local_rotations(self) -> np.ndarray:
        """Local joint rotations [T, J, 4] (w, x, y, z) from the Euler channels in
        the order the file lists them (intrinsic: R = R_c1 R_c2 R_c3)."""
        T, J = self.num_frames, len(self.joint_names)
        q = np.zeros((T, J, 4))
        q[..., 0] = 1.0
        for j, (names, cols) in enumerate(zip(self.channels, self._columns)):
            for name, col in zip(names, cols):
                if name.endswith("rotation"):
                    turn = rotations.axis_angle(name[0], np.radians(self.values[:, col]))
                    q[:, j] = rotations.multiply(q[:, j], turn)
        return q

    def local_translations(self) -> np.ndarray:
        """Per-joint position channel values [T, J, 3] (0 where a joint has none);
        a joint's translation is its OFFSET plus these."""
        T, J = self.num_frames, len(self.joint_names)
        t = np.zeros((T, J, 3))
        for j, (names, cols) in enumerate(zip(self.channels, self._columns)):
            for name, col in zip(names, cols):
                if name.endswith("position"):
                    t[:, j, "XYZ".index(name[0])] = self.values[:, col]
        return t

    def _translated(self):
        return [j for j, c in enumerate(self.channels) if any(n.endswith("position") for n in c)]

    def _rotated(self):
        return [j for j, c in enumerate(self.channels) if any(n.endswith("rotation") for n in c)]

    @property
    def skeleton(self) -> Skeleton:
        """The file's skeleton (all joints) with a layout for ``features()``:
        the translations of joints with position channels, then a quaternion
        per joint with rotation channels. Has a ``right_hand`` effector when
        the rig is recognised."""
        if self._skeleton is None:
            roles = rigs.find_roles(self.joint_names)
            sites = self._sites(None, roles, rigs.default_effector_names(roles, range(len(self.joint_names))),
                                rotations.mean(self.local_rotations()))
            self._skeleton = Skeleton(self.joint_names, self.parents, self.offsets, None,
                                      self._translated(), self._rotated(), sites, channels=self.channels)
        return self._skeleton

    def features(self) -> np.ndarray:
        """The channels as pose vectors [T, D] for ``skeleton``."""
        t, q = self.local_translations(), self.local_rotations()
        parts = [t[:, self._translated()].reshape(self.num_frames, -1),
                 q[:, self._rotated()].reshape(self.num_frames, -1)]
        return np.hstack(parts)

    def joint_positions(self) -> np.ndarray:
        """World joint positions [T, J, 3] in the file's units and axes."""
        return self.skeleton.joint_positions(self.features())

    def _sites(self, tip: Optional[int], roles, spec, fixed) -> List[Tuple[str, int, np.ndarray]]:
        """Effectors (name, joint, offset) from ``spec`` (see
        ``rigs.resolve_effectors``), hand tips through the joints between
        wrist and tip held at their ``fixed`` local rotations [J, 4], or at
        the wrist's End Site where the rig has no tip joint."""
        sites = rigs.resolve_effectors(spec, self.joint_names, self.parents, self.offsets, fixed, roles, tip,
                                       self.end_sites)
        return [(site.name, site.joint, site.offset) for site in sites]

    # -- training features ----------------------------------------------------
    def to_features(self, fps: Optional[float] = None, joints: Union[str, Sequence[str], None] = None,
                    hand: Optional[str] = None, tip: Optional[str] = None, up: str = "y",
                    skip_reference: Optional[bool] = None, effectors=None, velocities: Optional[bool] = None,
                    rig: Optional[ModelRig] = None) -> "PoseData":
        """Pose features (method.md section 1) at the file's own frame rate,
        or resampled to ``fps`` Hz.

        ``rig``, a model's ``ScaledGPLVM.rig``, makes the features that
        model's: the motion must be of the rig it was trained on (joint
        names, parents and channels; other bone lengths are another person,
        and pass), else a ValueError names the first difference; ``joints``
        and ``velocities`` default to the model's, and ``joints`` that model
        other joints are refused. The rate stays the motion's own (or
        ``fps``): the model's poses do not depend on it.

        Modelled joints, found by the rig's naming conventions: ``joints=
        "upper"`` (the default: the paper's set, the torso chain, neck and
        head, right clavicle, shoulder, elbow, wrist), ``"arms"`` (also the
        left arm), ``"full"`` (also both legs to the feet), or a list of
        joint names. ``effectors``: the skeleton's named points, a sequence
        of names or a mapping name -> joint name | (joint name, offset [3])
        (see ``Skeleton.with_effectors``); the common names ``right_hand``,
        ``left_hand`` (at the hand tip, the finger base, where the rig has
        one), ``head``, ``right_foot``, ``left_foot`` (at the joint) and
        ``pelvis`` (the root) resolve by the rig's conventions and must hang
        on modelled joints (or their children). Default: the common ones whose joint is modelled
        (``right_hand``, ``head``; ``left_hand`` with ``"arms"``; the feet
        with ``"full"``). ``hand`` and ``tip`` name the right hand's wrist
        and tip joints where detection should not. Poses are in a body frame: each
        frame's heading (the twist of the root rotation about the vertical
        ``up`` axis) and horizontal root position are removed, so the same
        motion done anywhere, facing anywhere, gives the same features; the
        root height is kept. Resampling interpolates the root linearly and
        quaternions by slerp; signs are continuous in time (w >= 0 at the
        first frame). Other joints keep their mean rotation over the motion.
        ``skip_reference`` drops a reference T-pose frame 0 (default: when
        detected). ``velocities`` appends each pose entry's finite-difference
        rate at ``fps``, fps (y_t - y_{t-1}) (the root's linear velocity,
        each modelled joint's quaternion rate, from which its angular
        velocity follows; frame 0 takes frame 1's): the skeleton's velocity
        columns (``Skeleton.velocity_fps``), which IK leaves to the model
        (the default) or, with ``velocity_from_previous``, fixes from the
        previous solved frame along a path. Returns ``PoseData`` with one
        trial.
        """
        if rig is not None:
            rig.check_motion(self, os.path.basename(self.source) or "the motion")
            if joints is not None:
                rig.check_joints(joints)
            joints = rig.joints if joints is None else joints
            velocities = rig.velocity_fps > 0 if velocities is None else velocities
        velocities = bool(velocities)
        if fps is None:
            fps = self.fps
        elif not fps > 0:
            raise ValueError(f"fps must be > 0; got {fps}")
        if up not in _UP:
            raise ValueError(f"up must be 'x', 'y' or 'z'; got {up!r}")
        found = rigs.select(self.joint_names, self.parents, joints, hand, tip)
        root = 0
        if self.parents[root] != -1:
            raise ValueError("the first joint must be the root")
        start = 1 if (self.has_reference_frame if skip_reference is None else skip_reference) else 0
        q = self.local_rotations()[start:]
        t = self.local_translations()[start:]
        if len(q) < 1:
            raise ValueError("the motion has no frames")
        fixed = rotations.mean(q)
        up_axis = _UP[up]

        # Body frame: remove heading and horizontal position of the root.
        heading = rotations.twist_angle(q[:, root], up_axis)
        unturn = np.zeros((len(q), 4))
        unturn[:, 0] = np.cos(-heading / 2)
        unturn[:, 1:] = np.sin(-heading / 2)[:, None] * up_axis
        q[:, root] = rotations.multiply(unturn, q[:, root])
        root_pos = self.offsets[root] + t[:, root]
        root_body = np.outer(root_pos @ up_axis, up_axis)
        root_t = root_body - self.offsets[root]

        modelled = list(found.modelled)
        if root not in modelled:
            modelled = [root] + modelled
        qm = rotations.make_continuous(q[:, modelled])
        times = np.arange(len(q)) * self.frame_time
        if not same_rate(fps, self.fps):
            qm, root_t = _resample(times, qm, root_t, fps)
        Y = np.hstack([root_t, qm.reshape(len(qm), -1)])
        if velocities:
            Y = np.hstack([Y, finite_difference_rates(Y, fps)])

        label = f"joints={joints!r}" if isinstance(joints, str) or joints is None else "the joints given"
        if effectors is None:
            sites = self._sites(found.tip, found.roles, rigs.default_effector_names(found.roles, modelled), fixed)
        else:
            sites = self._sites(found.tip, found.roles, effectors, fixed)
            rigs.require_modelled([rigs.Site(*s) for s in sites], self.joint_names, self.parents, modelled,
                                  "joints='upper'" if joints is None else label)
        skeleton = Skeleton(self.joint_names, self.parents, self.offsets, fixed, [root], modelled, sites,
                            float(fps) if velocities else 0.0, self.channels)
        return PoseData(Y=Y, skeleton=skeleton, fps=float(fps), trials=[(0, len(Y))],
                        rig=found.rig, sources=[self.source])


def same_rate(a: float, b: float) -> bool:
    """Whether two frame rates are one: equal to 1e-6 (a Frame Time written
    to 9 digits is its rate; 0.016667 s, 59.9988 Hz, is not 60 Hz)."""
    return abs(a - b) <= 1e-6 * max(a, b)


def format_rate(fps: float) -> str:
    """A frame rate for a message: ``60 Hz`` (a BVH's Frame Time 0.016667
    is 60 Hz to 5 digits), else 4 significant digits, ``29.97 Hz``."""
    whole = round(fps)
    return f"{whole:d} Hz" if whole > 0 and abs(fps - whole) < 1e-4 * fps else f"{fps:.4g} Hz"


def _resample(times, q, root_t, fps):
    """Slerp quaternions [T, M, 4] and lerp root translations [T, 3] onto a
    1/fps grid spanning the same duration (up to one frame)."""
    duration = times[-1]
    if abs(1.0 / fps - (times[1] - times[0] if len(times) > 1 else 0)) < 1e-9 or len(times) == 1:
        return q, root_t
    if duration * fps > 1e7:
        raise ValueError(f"resampling {duration:g} s of motion to {fps:g} Hz would give {duration * fps:.3g} frames "
                         "(more than 10 million); check the file's Frame Time or pass a lower fps")
    new_t = np.arange(0.0, duration + 1e-9, 1.0 / fps)
    pos = new_t / (times[1] - times[0])
    i0 = np.minimum(np.floor(pos).astype(int), len(times) - 2)
    s = pos - i0
    q_new = rotations.slerp(q[i0], q[i0 + 1], s[:, None])
    q_new = rotations.make_continuous(q_new, reference=q[0])
    t_new = root_t[i0] * (1 - s)[:, None] + root_t[i0 + 1] * s[:, None]
    return q_new, t_new


@dataclass
class PoseData:
    """Training poses: ``Y`` [T, D] (all trials stacked), the ``skeleton``
    that maps a row through FK (body frame, file units), ``fps``, ``trials``
    (also ``sequences``) as (start, stop) frame ranges, one per source trial,
    the detected ``rig`` and ``sources``."""
    Y: np.ndarray
    skeleton: Skeleton
    fps: float
    trials: List[Tuple[int, int]]
    rig: str = "custom"
    sources: List[str] = field(default_factory=list)

    @property
    def sequences(self) -> List[Tuple[int, int]]:
        """The frame ranges of the source trials (the same list as ``trials``)."""
        return self.trials

    @sequences.setter
    def sequences(self, value) -> None:
        self.trials = [(int(a), int(b)) for a, b in value]

    @property
    def feature_names(self):
        """A name per pose-vector entry (``Skeleton.feature_names``)."""
        return self.skeleton.feature_names()

    @property
    def modelled_joints(self):
        """Names of the joints with a quaternion in the pose vector."""
        names = self.skeleton.joint_names
        return [names[j] for j in self.skeleton.rotated_joints]

    def trial(self, i: int) -> "PoseData":
        """One trial as its own PoseData."""
        a, b = self.trials[i]
        return replace(self, Y=self.Y[a:b].copy(), trials=[(0, b - a)],
                       sources=self.sources[i:i + 1] if len(self.sources) > i else [])

    def effector_positions(self, name: str = "right_hand") -> np.ndarray:
        """Positions [T, 3] of effector ``name`` in every pose of ``Y`` (file units)."""
        return self.skeleton.effector_positions(self.Y, name)

    @staticmethod
    def concatenate(parts: Sequence["PoseData"]) -> "PoseData":
        """Stack trials that share the modelled joints. Each trial's
        quaternion tracks are put in the hemisphere of the first trial's first
        frame, so similar poses get similar vectors (method.md section 1).
        The first part's skeleton is kept."""
        if not parts:
            raise ValueError("nothing to concatenate")
        first = parts[0]
        ref = first.Y[0]
        Ys, trials, sources, offset = [], [], [], 0
        for p in parts:
            if p.modelled_joints != first.modelled_joints:
                raise ValueError("poses do not share the modelled joints: "
                                 f"{p.modelled_joints} vs {first.modelled_joints}")
            if not same_rate(p.fps, first.fps):
                raise ValueError(f"poses have different frame rates: {format_rate(p.fps)} ({_named(p)}) vs "
                                 f"{format_rate(first.fps)} ({_named(first)}); resample them to one "
                                 "(to_features(fps=...), --fps)")
            Y = p.Y.copy()
            for a, b in p.trials:
                _align_hemispheres(Y[a:b], ref, p.skeleton)
                trials.append((a + offset, b + offset))
            Ys.append(Y)
            sources += p.sources
            offset += len(Y)
        return PoseData(Y=np.vstack(Ys), skeleton=first.skeleton, fps=first.fps, trials=trials,
                        rig=first.rig, sources=sources)

    def to_bvh(self, path, Y=None) -> None:
        """Write poses (default: ``Y``) as a BVH file at ``fps``."""
        write_bvh(path, self.skeleton, self.Y if Y is None else Y, 1.0 / self.fps)

    def to_gltf(self, path, Y=None, metres_per_unit: float = 1.0) -> None:
        """Write poses (default: ``Y``) as glTF 2.0 at ``fps`` (``gltf.write_gltf``;
        the ``gltf`` extra)."""
        write_gltf(path, self.skeleton, self.Y if Y is None else Y, 1.0 / self.fps, metres_per_unit)


def _named(data: PoseData) -> str:
    """A PoseData's first source's file name, for a message."""
    return os.path.basename(data.sources[0]) if data.sources else "no file"


def _align_hemispheres(Y, reference, skeleton: Skeleton):
    """Flips each quaternion track (and its rate, with velocity columns) of
    one trial into the hemisphere of ``reference``'s."""
    rates = skeleton.pose_dim if skeleton.has_velocities else None
    for j in skeleton.rotated_joints:
        s = skeleton.core.rotation_slot(j)
        if np.dot(Y[0, s:s + 4], reference[s:s + 4]) < 0:
            Y[:, s:s + 4] *= -1
            if rates is not None:
                Y[:, rates + s:rates + s + 4] *= -1


def finite_difference_rates(Y, fps: float) -> np.ndarray:
    """fps (y_t - y_{t-1}) for one trial's poses Y [T, P] (frame 0 takes
    frame 1's rate; a single frame: zero): the velocity columns."""
    Y = np.asarray(Y, float)
    V = np.zeros_like(Y)
    if len(Y) > 1:
        V[1:] = fps * np.diff(Y, axis=0)
        V[0] = V[1]
    return V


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
    """The mean of the trials' first poses [D], quaternions renormalised."""
    y = np.mean([data.Y[a] for a, _ in data.trials], axis=0)
    s, P = 3 * len(data.skeleton.translated_joints), data.skeleton.pose_dim  # velocity columns (if any) after P
    q = y[s:P].reshape(-1, 4)
    y[s:P] = (q / np.linalg.norm(q, axis=1, keepdims=True)).ravel()
    return y


def mean_pose(data: PoseData) -> np.ndarray:
    """The mean of every training pose [D], quaternions renormalised (the
    tracks share a hemisphere: see ``PoseData.concatenate``)."""
    y = np.mean(data.Y, axis=0)
    s, P = 3 * len(data.skeleton.translated_joints), data.skeleton.pose_dim
    q = y[s:P].reshape(-1, 4)
    y[s:P] = (q / np.linalg.norm(q, axis=1, keepdims=True)).ravel()
    return y


def check_same_layout(train: PoseData, test: PoseData, label: str) -> None:
    """ValueError unless ``test`` (named ``label`` in the message) is of the
    rig ``train`` is (joint names, parents, channels: ``ModelRig``) and
    models the same joints in the same pose layout; one line naming the
    first difference. Other bone lengths pass."""
    ModelRig.of(train.skeleton, train.fps).check(test.skeleton, label, trained="the training files have")


def load_bvh(path) -> Motion:
    """Read a BVH file: any channel order and Euler order the format allows.
    A malformed file raises ``BvhError`` (a ValueError) naming the line."""
    path = os.fspath(path)
    return Motion(*read_bvh(path), source=path)


__all__ = ["BvhError", "Motion", "PoseData", "check_same_layout", "finite_difference_rates", "home_pose",
           "load_bvh", "mean_pose", "subsample", "write_bvh"]
