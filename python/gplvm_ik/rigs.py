"""Finding the joints of common rigs by their naming conventions: CMU as
converted to BVH (Hips, Spine1, RightArm, RightForeArm, RightHand,
LeftUpLeg, ...), CMU ASF names (rhumerus, rradius, rwrist, lfemur, ...),
Mixamo (mixamorig:RightArm, ...) and Character Creator (CC_Base_R_Upperarm,
CC_Base_L_Thigh, ...).

Two things are found this way: the modelled joints of a preset
(``"upper"``: the paper's torso, head and right arm; ``"arms"``: both arms;
``"full"``: both arms and both legs) and the common effectors
(``right_hand``, ``left_hand``, ``head``, ``right_foot``, ``left_foot``,
``pelvis``): where on the skeleton each sits.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from gplvm_ik import rotations
from gplvm_ik._names import did_you_mean

# A parent index per joint (-1: a root), as a list or an integer array.
Parents = Union[Sequence[int], np.ndarray]

# Normalised names (see _norm) for each role, in order of preference.
ROLES = {
    "head": ["head"],
    "right_wrist": ["rightwrist", "rwrist", "righthand", "rhand"],
    "right_clavicle": ["rightshoulder", "rclavicle", "rightclavicle", "rcollar", "rightcollar"],
    "right_upper_arm": ["rightarm", "rhumerus", "rupperarm", "rightupperarm"],
    "right_forearm": ["rightforearm", "rradius", "rforearm", "rightlowerarm", "rlowerarm"],
    "left_wrist": ["leftwrist", "lwrist", "lefthand", "lhand"],
    "left_clavicle": ["leftshoulder", "lclavicle", "leftclavicle", "lcollar", "leftcollar"],
    "left_upper_arm": ["leftarm", "lhumerus", "lupperarm", "leftupperarm"],
    "left_forearm": ["leftforearm", "lradius", "lforearm", "leftlowerarm", "llowerarm"],
    "right_thigh": ["rightupleg", "rfemur", "rthigh", "rightthigh", "rightupperleg", "rupleg", "rupperleg"],
    "right_shin": ["rightleg", "rtibia", "rcalf", "rightcalf", "rightlowerleg", "rightshin", "rshin", "rlowerleg"],
    "right_foot": ["rightfoot", "rfoot", "rightankle", "rankle"],
    "left_thigh": ["leftupleg", "lfemur", "lthigh", "leftthigh", "leftupperleg", "lupleg", "lupperleg"],
    "left_shin": ["leftleg", "ltibia", "lcalf", "leftcalf", "leftlowerleg", "leftshin", "lshin", "llowerleg"],
    "left_foot": ["leftfoot", "lfoot", "leftankle", "lankle"],
}
# A limb: its end joint, and the roles that must lie on the path from the root to it.
LIMBS = {
    "head": ("head", ()),
    "right_arm": ("right_wrist", ("right_clavicle", "right_upper_arm", "right_forearm")),
    "left_arm": ("left_wrist", ("left_clavicle", "left_upper_arm", "left_forearm")),
    "right_leg": ("right_foot", ("right_thigh", "right_shin")),
    "left_leg": ("left_foot", ("left_thigh", "left_shin")),
}
# The modelled-joint presets: the paths from the root to these limbs' ends.
PRESETS = {
    "upper": ("head", "right_arm"),                                       # the paper's set
    "arms": ("head", "right_arm", "left_arm"),
    "full": ("head", "right_arm", "left_arm", "right_leg", "left_leg"),
}
# A hand tip ("finger base" point): the first of these below the wrist.
TIP_NAMES = {
    "right_hand": ["righthandmiddle1", "rmid1", "rightmiddle1", "righthandindex1", "rindex1", "rfingers",
                   "righthandfingerbase", "rightfingerbase"],
    "left_hand": ["lefthandmiddle1", "lmid1", "leftmiddle1", "lefthandindex1", "lindex1", "lfingers",
                  "lefthandfingerbase", "leftfingerbase"],
}
# The common effectors: the role of the joint each sits on (None: the root).
# The hands sit at their tip where the rig has one (else at the wrist's End
# Site, else at the wrist), the head and feet at their joint (a headset's or
# an ankle tracker's place up to a fixed offset), the pelvis at the root.
EFFECTOR_ROLES: Dict[str, Optional[str]] = {
    "right_hand": "right_wrist",
    "left_hand": "left_wrist",
    "head": "head",
    "right_foot": "right_foot",
    "left_foot": "left_foot",
    "pelvis": None,
}
COMMON_EFFECTORS = tuple(EFFECTOR_ROLES)
# The effectors a skeleton gets when none are named: those on modelled joints.
DEFAULT_EFFECTORS = ("right_hand", "left_hand", "head", "right_foot", "left_foot")

_PREFIXES = re.compile(r"^(cc_base_|bip0*1_?|character\d*_)", re.IGNORECASE)


def _norm(name: str) -> str:
    name = name.split(":")[-1]  # mixamorig:RightArm
    name = _PREFIXES.sub("", name.replace(" ", "_"))
    return re.sub(r"[^a-z0-9]", "", name.lower())


@dataclass
class RigJoints:
    """What detection found: the modelled joints (tree order), the right
    wrist the ``right_hand`` effector hangs on and the joint marking its tip,
    and every role found (role name -> joint index)."""
    rig: str
    modelled: List[int]
    wrist: Optional[int]
    tip: Optional[int]
    roles: Dict[str, int] = field(default_factory=dict)
    preset: str = "custom"


def _path_to_root(parents: Parents, j: int) -> List[int]:
    path = []
    while j >= 0:
        path.append(j)
        j = parents[j]
    return path[::-1]


def _root(parents: Parents) -> int:
    return next(j for j, p in enumerate(parents) if p < 0)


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


def _below(parents: Parents, joint: int) -> List[int]:
    """The joints below ``joint``, depth first in file order."""
    children: Dict[int, List[int]] = {}
    for j, p in enumerate(parents):
        children.setdefault(int(p), []).append(j)
    below, stack = [], list(children.get(joint, []))
    while stack:
        j = stack.pop(0)
        below.append(j)
        stack[:0] = children.get(j, [])
    return below


def _find_tip(names, parents, wrist: int, hand: str = "right_hand") -> Optional[int]:
    below = _below(parents, wrist)
    normed = {j: _norm(names[j]) for j in below}
    for candidate in TIP_NAMES[hand]:
        for j in below:
            if normed[j] == candidate:
                return j
    return None


def find_roles(names: Sequence[str]) -> Dict[str, int]:
    """Every role of ``ROLES`` this rig has a joint for (role -> joint index)."""
    normed = [_norm(n) for n in names]
    found = {}
    for role, candidates in ROLES.items():
        for candidate in candidates:
            hits = [j for j, n in enumerate(normed) if n == candidate]
            if hits:
                found[role] = hits[0]
                break
    return found


def _limb_path(names, parents, roles: Dict[str, int], limb: str) -> List[int]:
    end, on_path = LIMBS[limb]
    path = _path_to_root(parents, roles[end])
    for role in on_path:
        if roles[role] not in path:
            raise ValueError(f"joint '{names[roles[role]]}' ({role}) is not on the path from the root to "
                             f"'{names[roles[end]]}' ({end}); pass joints=[...] explicitly")
    return path


def limb_joints(names: Sequence[str], parents: Parents) -> Dict[str, List[int]]:
    """The joints of each limb of ``LIMBS`` this rig has (limb -> the path
    from the root to its end, root first), found by the naming conventions;
    a limb whose roles are missing or off its path is left out."""
    roles = find_roles(names)
    out = {}
    for limb, (end, on_path) in LIMBS.items():
        if end in roles and all(r in roles for r in on_path):
            try:
                out[limb] = _limb_path(names, parents, roles, limb)
            except ValueError:
                continue
    return out


def detect(names: Sequence[str], parents: Parents, preset: str = "upper") -> RigJoints:
    """The modelled joints of a preset, as the union of the paths from the
    root to its limbs' ends: ``"upper"`` (the paper's set: the torso chain,
    neck and head, right clavicle, shoulder, elbow and wrist), ``"arms"``
    (also the left arm) or ``"full"`` (also both legs down to the feet)."""
    if preset not in PRESETS:
        raise ValueError(f"unknown joint preset {preset!r}; choose one of: {', '.join(PRESETS)}, or a list of joint "
                         "names")
    roles = find_roles(names)
    needed = [r for limb in PRESETS[preset] for r in LIMBS[limb][1] + (LIMBS[limb][0],)]
    missing = [r for r in needed if r not in roles]
    if missing:
        raise ValueError(
            f"cannot recognise this rig for joints={preset!r} (no joint for: " + ", ".join(missing) + "); pass "
            "joints=[...] and hand=... explicitly. The joints are: " + ", ".join(names))
    modelled = sorted({j for limb in PRESETS[preset] for j in _limb_path(names, parents, roles, limb)})
    wrist = roles["right_wrist"]
    return RigJoints(_rig_name(names), modelled, wrist, _find_tip(names, parents, wrist), roles, preset)


def select(names: Sequence[str], parents: Parents, joints=None, hand=None, tip=None) -> RigJoints:
    """Detection (``joints`` a preset name, default ``"upper"``), or the
    joints named in ``joints``, with the right hand overridden by ``hand``
    (its wrist) and ``tip`` where given."""
    def index(name, what):
        try:
            return list(names).index(name)
        except ValueError:
            raise ValueError(f"unknown {what} joint '{name}': {did_you_mean(name, names, 'joints')}") from None

    if joints is None or isinstance(joints, str):
        found = detect(names, parents, "upper" if joints is None else joints)
    else:
        modelled = sorted({index(n, "modelled") for n in joints})
        if not modelled:
            raise ValueError("joints must name at least one joint")
        roles = find_roles(names)
        wrist = roles.get("right_wrist")
        found = RigJoints(_rig_name(names) if roles else "custom", modelled, wrist,
                          None if wrist is None else _find_tip(names, parents, wrist), roles, "custom")
    if hand is not None:
        found.wrist = index(hand, "hand")
        found.roles["right_wrist"] = found.wrist
        found.tip = _find_tip(names, parents, found.wrist) if tip is None else None
    if tip is not None:
        found.tip = index(tip, "hand tip")
        if found.wrist is None or found.wrist not in _path_to_root(parents, found.tip):
            raise ValueError(f"the hand tip '{tip}' must lie below the hand joint")
    return found


# -- effectors -------------------------------------------------------------------

EffectorSpec = Union[None, str, Tuple[str, Sequence[float]]]


@dataclass
class Site:
    """Where an effector sits: a joint and an offset in that joint's frame."""
    name: str
    joint: int
    offset: np.ndarray


def _offset_through(parents, offsets, fixed, joint: int, below: int) -> np.ndarray:
    """The position of joint ``below`` in the frame of its ancestor ``joint``,
    the joints between them at their ``fixed`` local rotations [J, 4]."""
    path, j = [], below
    while j != joint:
        path.append(j)
        j = int(parents[j])
    v, R = np.zeros(3), np.eye(3)
    for j in reversed(path):
        v = v + R @ np.asarray(offsets[j], float)
        R = R @ rotations.to_matrix(fixed[j])
    return v


def common_site(name: str, names: Sequence[str], parents: Parents, offsets, fixed, roles: Dict[str, int],
                tip: Optional[int] = None, end_sites=()) -> Site:
    """A common effector (``COMMON_EFFECTORS``) on this rig. ``tip`` overrides
    the right hand's tip joint; ``end_sites`` [(joint, offset)] are the
    file's End Sites, where a hand with no tip joint takes its place."""
    role = EFFECTOR_ROLES[name]
    if role is None:
        return Site(name, _root(parents), np.zeros(3))
    if role not in roles:
        raise ValueError(f"effector '{name}' needs the rig's {role.replace('_', ' ')}, which this rig has no joint "
                         "for (known names: " + ", ".join(ROLES[role]) + "); name its joint explicitly: "
                         f"effectors={{'{name}': JOINT}}")
    joint = roles[role]
    if name in TIP_NAMES:
        t = tip if (tip is not None and name == "right_hand") else _find_tip(names, parents, joint, name)
        if t is not None:
            return Site(name, joint, _offset_through(parents, offsets, fixed, joint, t))
        ends = [np.asarray(off, float) for j, off in end_sites if j == joint]
        if ends:
            return Site(name, joint, ends[0])
    return Site(name, joint, np.zeros(3))


def resolve_effectors(spec, names: Sequence[str], parents: Parents, offsets, fixed,
                      roles: Optional[Dict[str, int]] = None, tip: Optional[int] = None,
                      end_sites=()) -> List[Site]:
    """Effectors from ``spec``: a sequence of names, or a mapping name ->
    joint name | (joint name, offset [3]) | None. A name alone (or mapped to
    None) is a common effector, resolved by the rig's conventions, or else a
    joint's name: an effector at that joint's origin (for orientation goals
    on observed joints). Unknown names raise a ValueError naming the choices."""
    roles = find_roles(names) if roles is None else roles
    items: List[Tuple[str, EffectorSpec]]
    if isinstance(spec, str):
        raise ValueError(f"effectors must be a sequence or a mapping of names, not the string {spec!r}")
    if isinstance(spec, Mapping):
        items = [(str(k), v) for k, v in spec.items()]
    else:
        items = [(str(k), None) for k in spec]
    sites: List[Site] = []
    for name, value in items:
        if any(s.name == name for s in sites):
            raise ValueError(f"effector '{name}' is named twice")
        if value is None:
            if name in EFFECTOR_ROLES:
                sites.append(common_site(name, names, parents, offsets, fixed, roles, tip, end_sites))
            elif name in names:
                sites.append(Site(name, list(names).index(name), np.zeros(3)))
            else:
                raise ValueError(f"unknown effector '{name}': neither a common effector ("
                                 + ", ".join(COMMON_EFFECTORS) + ") nor a joint of this rig; "
                                 + did_you_mean(name, list(COMMON_EFFECTORS) + list(names), "effectors and joints"))
            continue
        joint_name, offset = (value, np.zeros(3)) if isinstance(value, str) else value
        if joint_name not in names:
            raise ValueError(f"effector '{name}': unknown joint '{joint_name}': "
                             + did_you_mean(joint_name, names, "joints"))
        off = np.asarray(offset, float)
        if off.shape != (3,) or not np.all(np.isfinite(off)):
            raise ValueError(f"effector '{name}': the offset must be 3 finite numbers; got {offset!r}")
        sites.append(Site(name, list(names).index(joint_name), off))
    return sites


def require_modelled(sites: Sequence[Site], names: Sequence[str], parents: Parents, modelled: Sequence[int],
                     what: str) -> None:
    """A common effector must hang on a modelled joint or on a joint whose
    parent is modelled (a head fixed on a modelled neck); else IK could move
    it only through the torso. The error names ``what`` leaves it out and a
    preset that models it."""
    modelled_set = set(modelled) | {_root(parents)}
    for s in sites:
        if s.name in EFFECTOR_ROLES and s.joint not in modelled_set and int(parents[s.joint]) not in modelled_set:
            role = EFFECTOR_ROLES[s.name] or ""
            hint = next((p for p, limbs in PRESETS.items()
                         if any(LIMBS[limb][0] == role for limb in limbs)), "full")
            raise ValueError(f"effector '{s.name}' is on joint '{names[s.joint]}', which {what} does not model; "
                             f"model it with to_features(joints='{hint}') (or a joint list that includes it)")


def default_effector_names(roles: Dict[str, int], modelled: Sequence[int]) -> List[str]:
    """The common effectors a skeleton gets when none are named: those of
    ``DEFAULT_EFFECTORS`` whose joint is modelled, and ``right_hand``
    wherever the rig has a right wrist (the paper's effector)."""
    out = []
    for name in DEFAULT_EFFECTORS:
        role = EFFECTOR_ROLES[name]
        if role in roles and (roles[role] in modelled or name == "right_hand"):
            out.append(name)
    return out
