"""Small BVH files of humanoids named after the rigs the loader knows, so
that detection (modelled joints, effectors) is tested on names alone."""

from __future__ import annotations

import numpy as np


def bvh_text(joints, frames=3, seed=0):
    """A BVH file for joints [(name, parent index, offset)], every channel a
    little seeded motion, so the rig detection can be tested on names."""
    children = {i: [] for i in range(len(joints))}
    for i, (_, p, _) in enumerate(joints):
        if p >= 0:
            children[p].append(i)
    lines = ["HIERARCHY"]

    def emit(i, depth):
        name, p, off = joints[i]
        pad = "  " * depth
        lines.append(f"{pad}{'ROOT' if p < 0 else 'JOINT'} {name}")
        lines.append(pad + "{")
        lines.append(f"{pad}  OFFSET {off[0]} {off[1]} {off[2]}")
        lines.append(f"{pad}  CHANNELS " + ("6 Xposition Yposition Zposition " if p < 0 else "3 ")
                     + "Zrotation Xrotation Yrotation")
        for c in children[i]:
            emit(c, depth + 1)
        if not children[i]:
            lines.extend([pad + "  End Site", pad + "  {", pad + "    OFFSET 0 1 0", pad + "  }"])
        lines.append(pad + "}")

    emit(0, 0)
    n_channels = 6 + 3 * (len(joints) - 1)
    lines += ["MOTION", f"Frames: {frames}", "Frame Time: 0.04"]
    rng = np.random.default_rng(seed)
    for _ in range(frames):
        lines.append(" ".join(f"{v:.4f}" for v in rng.normal(scale=5.0, size=n_channels)))
    return "\n".join(lines) + "\n"


# The roles of a whole humanoid, in file order, with each one's parent role and bone offset.
FULL_BODY = [
    ("root", None, (0, 100, 0)), ("spine", "root", (0, 10, 0)), ("chest", "spine", (0, 15, 0)),
    ("neck", "chest", (0, 20, 0)), ("head", "neck", (0, 10, 0)),
    ("r_clavicle", "chest", (-3, 18, 0)), ("r_upper_arm", "r_clavicle", (-15, 0, 0)),
    ("r_forearm", "r_upper_arm", (-28, 0, 0)), ("r_wrist", "r_forearm", (-25, 0, 0)),
    ("r_tip", "r_wrist", (-9, 0, 0)),
    ("l_clavicle", "chest", (3, 18, 0)), ("l_upper_arm", "l_clavicle", (15, 0, 0)),
    ("l_forearm", "l_upper_arm", (28, 0, 0)), ("l_wrist", "l_forearm", (25, 0, 0)),
    ("l_tip", "l_wrist", (9, 0, 0)),
    ("r_thigh", "root", (-10, -5, 0)), ("r_shin", "r_thigh", (0, -45, 0)), ("r_foot", "r_shin", (0, -42, 0)),
    ("r_toe", "r_foot", (0, -5, 12)),
    ("l_thigh", "root", (10, -5, 0)), ("l_shin", "l_thigh", (0, -45, 0)), ("l_foot", "l_shin", (0, -42, 0)),
    ("l_toe", "l_foot", (0, -5, 12)),
]
ROLE_ORDER = [r for r, _, _ in FULL_BODY]

# Each rig's joint names for the roles above.
RIG_NAMES = {
    "cmu_bvh": ["Hips", "LowerBack", "Spine1", "Neck", "Head", "RightShoulder", "RightArm", "RightForeArm",
                "RightHand", "RightHandIndex1", "LeftShoulder", "LeftArm", "LeftForeArm", "LeftHand",
                "LeftHandIndex1", "RightUpLeg", "RightLeg", "RightFoot", "RightToeBase", "LeftUpLeg", "LeftLeg",
                "LeftFoot", "LeftToeBase"],
    "cmu_asf": ["root", "lowerback", "thorax", "lowerneck", "head", "rclavicle", "rhumerus", "rradius", "rwrist",
                "rfingers", "lclavicle", "lhumerus", "lradius", "lwrist", "lfingers", "rfemur", "rtibia", "rfoot",
                "rtoes", "lfemur", "ltibia", "lfoot", "ltoes"],
    "mixamo": ["mixamorig:" + n for n in
               ["Hips", "Spine", "Spine1", "Neck", "Head", "RightShoulder", "RightArm", "RightForeArm", "RightHand",
                "RightHandMiddle1", "LeftShoulder", "LeftArm", "LeftForeArm", "LeftHand", "LeftHandMiddle1",
                "RightUpLeg", "RightLeg", "RightFoot", "RightToeBase", "LeftUpLeg", "LeftLeg", "LeftFoot",
                "LeftToeBase"]],
    "character_creator": ["CC_Base_" + n for n in
                          ["Hip", "Waist", "Spine02", "NeckTwist01", "Head", "R_Clavicle", "R_Upperarm", "R_Forearm",
                           "R_Hand", "R_Mid1", "L_Clavicle", "L_Upperarm", "L_Forearm", "L_Hand", "L_Mid1", "R_Thigh",
                           "R_Calf", "R_Foot", "R_ToeBase", "L_Thigh", "L_Calf", "L_Foot", "L_ToeBase"]],
}


def full_body(names, drop=()):
    """[(name, parent index, offset)] of the whole humanoid with ``names``
    (one per role of FULL_BODY), leaving out the roles in ``drop`` and every
    joint below them."""
    gone = set(drop)
    for role, parent, _ in FULL_BODY:
        if parent in gone:
            gone.add(role)
    kept = [r for r in ROLE_ORDER if r not in gone]
    by_role = {r: (names[ROLE_ORDER.index(r)], p, o) for r, p, o in FULL_BODY}
    return [(by_role[r][0], -1 if by_role[r][1] is None else kept.index(by_role[r][1]), by_role[r][2])
            for r in kept]
