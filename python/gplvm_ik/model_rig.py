"""What a model was trained on (``ScaledGPLVM.rig``): the rig (the
skeleton's joint names, parents and BVH channels), the modelled joints, the
pose layout (its quaternion and velocity columns), the frame rate and the
length unit.

A model fitted on a ``PoseData`` records it, and its file keeps it (a JSON
document, docs/guides/formats.md). ``ModelRig.check`` refuses a skeleton of
another rig or pose layout with one line naming the first difference;
``check_motion`` does the same for a motion before its features are made.
The same rig with other bone lengths (another person) passes: offsets are
not compared.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any, Dict, List, Optional, Sequence, Tuple

from gplvm_ik import rigs
from gplvm_ik.units import infer_mm_per_unit

#: The version of the description's own layout (its ``"rig_format"``).
RIG_FORMAT = 1
#: What the words of a refusal call the model's side.
TRAINED = "the model was trained on"


@dataclass(frozen=True)
class ModelRig:
    """What a model was trained on.

    ``joint_names`` [J] and ``parents`` [J] (-1: the root) the skeleton's
    tree; ``channels`` the BVH channels of each joint as the training file
    listed them (None when not known: a skeleton not read from a BVH);
    ``translated_joints`` and ``rotated_joints`` (the modelled joints) by
    name, in the pose vector's order; ``velocity_fps`` the rate of the
    velocity columns (0: none); ``fps`` the training poses' frame rate (None:
    not known); ``mm_per_unit`` and ``length_unit`` the file unit in
    millimetres and its name with how it was found (None: not known);
    ``preset`` the joint preset (``rigs.PRESETS``) the modelled joints are on
    this rig, if they are one.
    """
    joint_names: Tuple[str, ...]
    parents: Tuple[int, ...]
    channels: Optional[Tuple[Tuple[str, ...], ...]]
    translated_joints: Tuple[str, ...]
    rotated_joints: Tuple[str, ...]
    velocity_fps: float = 0.0
    fps: Optional[float] = None
    mm_per_unit: Optional[float] = None
    length_unit: Optional[str] = None
    preset: Optional[str] = None

    # -- making one -------------------------------------------------------------
    @classmethod
    def of(cls, skeleton, fps: Optional[float] = None, mm_per_unit: Optional[float] = None) -> "ModelRig":
        """The description of poses of ``skeleton`` (a ``Skeleton``; its
        ``channels`` when it was read from a BVH) at ``fps`` Hz, in a unit of
        ``mm_per_unit`` millimetres (default: inferred from the skeleton's
        size, and said to be inferred)."""
        names = tuple(skeleton.joint_names)
        parents = tuple(int(p) for p in skeleton.parents)
        channels = getattr(skeleton, "channels", None)
        unit: Optional[str] = "given"
        if mm_per_unit is None:
            try:
                mm_per_unit, name = infer_mm_per_unit(skeleton)
                unit = f"{name} (inferred from the skeleton's size)"
            except ValueError:
                mm_per_unit, unit = None, None
        rotated = tuple(names[j] for j in skeleton.rotated_joints)
        return cls(names, parents, None if channels is None else tuple(tuple(c) for c in channels),
                   tuple(names[j] for j in skeleton.translated_joints), rotated,
                   float(skeleton.velocity_fps), None if fps is None else float(fps),
                   None if mm_per_unit is None else float(mm_per_unit), unit, _preset(names, parents, rotated))

    # -- the pose layout ----------------------------------------------------------
    @property
    def pose_dim(self) -> int:
        """How many pose entries forward kinematics reads (3 per translated joint, 4 per rotated one)."""
        return 3 * len(self.translated_joints) + 4 * len(self.rotated_joints)

    @property
    def feature_dim(self) -> int:
        """The pose vector's length D (the pose entries, and as many velocity columns with ``velocity_fps`` > 0)."""
        return 2 * self.pose_dim if self.velocity_fps > 0 else self.pose_dim

    @property
    def quaternion_columns(self) -> List[int]:
        """The first column of each rotated joint's quaternion (w, x, y, z), in ``rotated_joints`` order."""
        start = 3 * len(self.translated_joints)
        return [start + 4 * k for k in range(len(self.rotated_joints))]

    @property
    def velocity_columns(self) -> Tuple[int, int]:
        """(start, stop) of the velocity columns; (D, D) without them."""
        return (self.pose_dim, self.feature_dim)

    @property
    def joints(self) -> Any:
        """The modelled joints as ``Motion.to_features(joints=...)`` takes
        them (the preset's name, else the joint names)."""
        return self.preset if self.preset is not None else list(self.rotated_joints)

    def describe_joints(self) -> str:
        """The modelled joints in a few words: ``'arms' (14 joints)``."""
        n = len(self.rotated_joints)
        return (f"'{self.preset}' ({n} joints)" if self.preset else
                f"{n} joints ({', '.join(self.rotated_joints[:3])}{', ...' if n > 3 else ''})")

    # -- checks ---------------------------------------------------------------------
    def rig_difference(self, names: Sequence[str], parents: Sequence[int], channels, what: str,
                       trained: str = TRAINED) -> Optional[str]:
        """The first way a rig (``names``, ``parents``, ``channels`` per
        joint or None) differs from this one, as one line naming ``what``
        (e.g. the file) and, first, ``trained``; None when it is the same rig."""
        for j in range(min(len(names), len(self.joint_names))):
            mine, theirs = self.joint_names[j], str(names[j])
            if mine != theirs:
                return f"{trained} a rig whose joint {j} is '{mine}'; {what}'s joint {j} is '{theirs}'"
            p, q = self.parents[j], int(parents[j])
            if p != q:
                return (f"{trained} a rig whose joint {j} '{mine}' hangs on {_joint(self.joint_names, p)}; "
                        f"in {what} it hangs on {_joint(names, q)}")
            if self.channels is not None and channels is not None and tuple(channels[j]) != self.channels[j]:
                return (f"{trained} a rig whose joint {j} '{mine}' has channels {_channels(self.channels[j])}; "
                        f"in {what} it has {_channels(channels[j])}")
        if len(names) != len(self.joint_names):
            return f"{trained} a rig of {len(self.joint_names)} joints; {what} has {len(names)}"
        return None

    def difference(self, skeleton, what: str = "the skeleton", trained: str = TRAINED) -> Optional[str]:
        """The first way ``skeleton`` differs from what the model was trained
        on (its rig, then its pose layout: translated and modelled joints,
        velocity columns), as one line; None when they agree. Bone lengths,
        effectors and frame rates are not compared."""
        rig = self.rig_difference(skeleton.joint_names, skeleton.parents, getattr(skeleton, "channels", None), what,
                                  trained)
        if rig is not None:
            return rig
        names = skeleton.joint_names
        for kind, mine, joints in (("translated", self.translated_joints, skeleton.translated_joints),
                                   ("modelled", self.rotated_joints, skeleton.rotated_joints)):
            theirs = tuple(names[j] for j in joints)
            if theirs != mine:
                return (f"{trained} poses of {len(mine)} {kind} joints ({_first_change(mine, theirs)}); {what}'s "
                        f"have {len(theirs)}")
        # Velocity columns are rates per second, so another clip rate is the
        # same layout: only their presence is compared.
        if (float(skeleton.velocity_fps) > 0) != (self.velocity_fps > 0):
            return (f"{trained} poses {_velocities(self.velocity_fps)}; {what}'s poses "
                    f"{_velocities(float(skeleton.velocity_fps))}")
        return None

    def check(self, skeleton, what: str = "the skeleton", trained: str = TRAINED) -> None:
        """ValueError (one line naming the first difference) unless ``skeleton``
        is of this rig and pose layout; other bone lengths pass."""
        problem = self.difference(skeleton, what, trained)
        if problem is not None:
            raise ValueError(problem)

    def check_motion(self, motion, what: str) -> None:
        """ValueError (one line naming the first difference) unless ``motion``
        (a ``Motion``) is of this rig: joint names, parents and channels."""
        problem = self.rig_difference(motion.joint_names, motion.parents, motion.channels, what)
        if problem is not None:
            raise ValueError(problem)

    def check_joints(self, asked) -> None:
        """ValueError unless the modelled joints ``asked`` (a preset or joint
        names, as ``Motion.to_features`` takes them) are, on this rig, the
        ones the model was trained on."""
        rotated = _modelled(self.joint_names, self.parents, rigs.select(self.joint_names, self.parents, asked))
        if rotated != self.rotated_joints:
            label = f"'{asked}'" if isinstance(asked, str) else "the joints given"
            raise ValueError(f"the modelled joints asked for ({label}, {len(rotated)} joints) are not the model's "
                             f"({self.describe_joints()}: {_first_change(self.rotated_joints, rotated)}); give "
                             "none to use the model's")

    # -- the file's text --------------------------------------------------------------
    def to_dict(self) -> Dict[str, Any]:
        """The description as JSON-ready values (the model file's text, with the layout's columns spelled out)."""
        return {"rig_format": RIG_FORMAT, "joint_names": list(self.joint_names), "parents": list(self.parents),
                "channels": None if self.channels is None else [list(c) for c in self.channels],
                "translated_joints": list(self.translated_joints), "rotated_joints": list(self.rotated_joints),
                "preset": self.preset, "velocity_fps": self.velocity_fps, "fps": self.fps,
                "mm_per_unit": self.mm_per_unit, "length_unit": self.length_unit,
                "feature_dim": self.feature_dim, "quaternion_columns": self.quaternion_columns,
                "velocity_columns": list(self.velocity_columns)}

    def to_json(self) -> str:
        """The description as the model file stores it (JSON text)."""
        return json.dumps(self.to_dict(), separators=(",", ":"))

    @classmethod
    def from_json(cls, text: str, what: str = "the model") -> "ModelRig":
        """The description stored as ``text``; ValueError naming ``what`` for text that is not one."""
        try:
            d = json.loads(text)
            if not isinstance(d, dict):
                raise ValueError("not a JSON object")
            if d.get("rig_format") != RIG_FORMAT:
                raise ValueError(f"rig_format {d.get('rig_format')!r}; this build reads {RIG_FORMAT}")
            names = tuple(_strings(d["joint_names"], "joint_names"))
            parents = tuple(int(p) for p in d["parents"])
            channels = d["channels"]
            rig = cls(names, parents,
                      None if channels is None else tuple(tuple(_strings(c, "channels")) for c in channels),
                      tuple(_strings(d["translated_joints"], "translated_joints")),
                      tuple(_strings(d["rotated_joints"], "rotated_joints")), float(d["velocity_fps"]),
                      None if d["fps"] is None else float(d["fps"]),
                      None if d["mm_per_unit"] is None else float(d["mm_per_unit"]),
                      None if d["length_unit"] is None else str(d["length_unit"]),
                      None if d["preset"] is None else str(d["preset"]))
            _validate(rig)
            if d.get("feature_dim") != rig.feature_dim:
                raise ValueError(f"feature_dim {d.get('feature_dim')!r} does not fit its joints ({rig.feature_dim})")
        except (KeyError, TypeError, ValueError) as exc:
            detail = f"no {exc}" if isinstance(exc, KeyError) else str(exc)
            raise ValueError(f"{what} holds a rig description that cannot be read ({detail})") from None
        return rig


def _validate(rig: ModelRig) -> None:
    J = len(rig.joint_names)
    if len(rig.parents) != J:
        raise ValueError(f"{J} joint names but {len(rig.parents)} parents")
    if rig.channels is not None and len(rig.channels) != J:
        raise ValueError(f"{J} joint names but channels for {len(rig.channels)}")
    if any(not -1 <= p < J for p in rig.parents):
        raise ValueError("a parent index outside the joints")
    known = set(rig.joint_names)
    if not set(rig.translated_joints) <= known or not set(rig.rotated_joints) <= known:
        raise ValueError("a modelled joint that is not among the joints")


def _strings(values, field: str) -> List[str]:
    if not isinstance(values, list) or not all(isinstance(v, str) for v in values):
        raise ValueError(f"{field} must be a list of strings")
    return list(values)


def _preset(names: Sequence[str], parents: Sequence[int], rotated: Tuple[str, ...]) -> Optional[str]:
    """The preset whose joints on this rig are ``rotated`` (with the root), if one is."""
    for preset in rigs.PRESETS:
        try:
            found = rigs.detect(names, parents, preset)
        except ValueError:
            continue
        if _modelled(names, parents, found) == rotated:
            return preset
    return None


def _modelled(names: Sequence[str], parents: Sequence[int], found: rigs.RigJoints) -> Tuple[str, ...]:
    """The names of the joints ``Motion.to_features`` models for ``found``: its joints, and the root."""
    root = next(j for j, p in enumerate(parents) if p < 0)
    modelled = found.modelled if root in found.modelled else [root] + found.modelled
    return tuple(names[j] for j in modelled)


def _joint(names: Sequence[str], j: int) -> str:
    return "nothing (a root)" if j < 0 else f"joint {j} '{names[j]}'"


def _channels(channels: Sequence[str]) -> str:
    return " ".join(channels) if channels else "none"


def _velocities(fps: float) -> str:
    return "with velocity columns" if fps > 0 else "without velocity columns"


def _first_change(mine: Sequence[str], theirs: Sequence[str]) -> str:
    """Where two joint lists first part: ``joint 4 is 'A' there, 'B' here``."""
    for k, (a, b) in enumerate(zip(mine, theirs)):
        if a != b:
            return f"the {_ordinal(k)} is '{a}', not '{b}'"
    if len(mine) > len(theirs):
        return f"then '{mine[len(theirs)]}'"
    return f"without '{theirs[len(mine)]}'"


def _ordinal(k: int) -> str:
    n = k + 1
    suffix = "th" if 10 <= n % 100 <= 20 else {1: "st", 2: "nd", 3: "rd"}.get(n % 10, "th")
    return f"{n}{suffix}"
