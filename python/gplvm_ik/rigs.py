"""Finding the upper-body joints and the right hand tip of common rigs by
their naming conventions: CMU as converted to BVH (Hips, Spine1, RightArm,
RightForeArm, RightHand, ...), CMU ASF names (rhumerus, rradius, rwrist,
...), Mixamo (mixamorig:RightArm, ...) and Character Creator
(CC_Base_R_Upperarm, ...)."""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Dict, List, Optional, Sequence, Union

import numpy as np

# A parent index per joint (-1: a root), as a list or an integer array.
Parents = Union[Sequence[int], np.ndarray]

# Normalised names (see _norm) for each role, in order of preference.
ROLES = {
    "head": ["head"],
    "right_wrist": ["rightwrist", "rwrist", "righthand", "rhand"],
    "right_clavicle": ["rightshoulder", "rclavicle", "rightclavicle", "rcollar", "rightcollar"],
    "right_upper_arm": ["rightarm", "rhumerus", "rupperarm", "rightupperarm"],
    "right_forearm": ["rightforearm", "rradius", "rforearm", "rightlowerarm", "rlowerarm"],
}
# The hand tip ("finger base" point): the first of these below the wrist.
TIP_NAMES = ["righthandmiddle1", "rmid1", "rightmiddle1", "righthandindex1", "rindex1", "rfingers",
             "righthandfingerbase", "rightfingerbase"]

_PREFIXES = re.compile(r"^(cc_base_|bip0*1_?|character\d*_)", re.IGNORECASE)


def _norm(name: str) -> str:
    name = name.split(":")[-1]  # mixamorig:RightArm
    name = _PREFIXES.sub("", name.replace(" ", "_"))
    return re.sub(r"[^a-z0-9]", "", name.lower())


@dataclass
class RigJoints:
    """What detection found: the modelled joints (tree order), the wrist
    the hand effector hangs on and the joint marking the hand tip."""
    rig: str
    modelled: List[int]
    wrist: Optional[int]
    tip: Optional[int]


def _path_to_root(parents: Parents, j: int) -> List[int]:
    path = []
    while j >= 0:
        path.append(j)
        j = parents[j]
    return path[::-1]


def _rig_name(names: Sequence[str]) -> str:
    if any(n.startswith("CC_Base_") for n in names):
        return "character_creator"
    if any(n.lower().startswith("mixamorig") for n in names):
        return "mixamo"
    if any(_norm(n) in ("rhumerus", "rradius", "lowerback") and n == n.lower() for n in names):
        return "cmu_asf"
    if any(_norm(n) == "rightforearm" for n in names):
        return "cmu_bvh"
    return "generic"


def _find_tip(names, parents, wrist: int) -> Optional[int]:
    children: Dict[int, List[int]] = {}
    for j, p in enumerate(parents):
        children.setdefault(p, []).append(j)
    below, stack = [], list(children.get(wrist, []))
    while stack:
        j = stack.pop(0)
        below.append(j)
        stack[:0] = children.get(j, [])
    normed = {j: _norm(names[j]) for j in below}
    for candidate in TIP_NAMES:
        for j in below:
            if normed[j] == candidate:
                return j
    return None


def detect(names: Sequence[str], parents: Parents) -> RigJoints:
    """The paper's joint set: the torso chain from the root, neck and head,
    right clavicle, shoulder, elbow and wrist (legs and left arm left out),
    as the union of the paths root -> head and root -> right wrist."""
    normed = [_norm(n) for n in names]
    found = {}
    for role, candidates in ROLES.items():
        for candidate in candidates:
            hits = [j for j, n in enumerate(normed) if n == candidate]
            if hits:
                found[role] = hits[0]
                break
    missing = [role for role in ROLES if role not in found]
    if missing:
        raise ValueError(
            "cannot recognise this rig (no joint for: " + ", ".join(missing) + "); pass joints=[...] "
            "and hand=... explicitly. The joints are: " + ", ".join(names))
    wrist_path = _path_to_root(parents, found["right_wrist"])
    for role in ("right_clavicle", "right_upper_arm", "right_forearm"):
        if found[role] not in wrist_path:
            raise ValueError(f"joint '{names[found[role]]}' ({role}) is not on the path from the root to "
                             f"the right wrist '{names[found['right_wrist']]}'; pass joints=[...] explicitly")
    modelled = sorted(set(_path_to_root(parents, found["head"])) | set(wrist_path))
    return RigJoints(_rig_name(names), modelled, found["right_wrist"],
                     _find_tip(names, parents, found["right_wrist"]))


def select(names: Sequence[str], parents: Parents, joints=None, hand=None, tip=None) -> RigJoints:
    """Detection, overridden by explicit joint names where given."""
    def index(name, what):
        try:
            return list(names).index(name)
        except ValueError:
            raise ValueError(f"unknown {what} joint '{name}'; the joints are: " + ", ".join(names)) from None

    if joints is None:
        found = detect(names, parents)
    else:
        modelled = sorted(index(n, "modelled") for n in joints)
        if not modelled:
            raise ValueError("joints must name at least one joint")
        try:
            auto = detect(names, parents)
            wrist, auto_tip, rig = auto.wrist, auto.tip, auto.rig
        except ValueError:
            wrist, auto_tip, rig = None, None, "custom"
        found = RigJoints(rig, modelled, wrist, auto_tip)
    if hand is not None:
        found.wrist = index(hand, "hand")
        found.tip = _find_tip(names, parents, found.wrist) if tip is None else None
    if tip is not None:
        found.tip = index(tip, "hand tip")
        if found.wrist is None or found.wrist not in _path_to_root(parents, found.tip):
            raise ValueError(f"the hand tip '{tip}' must lie below the hand joint")
    return found
