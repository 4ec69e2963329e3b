"""An independent, minimal BVH reader and forward kinematics for the tests:
token-level parsing and scipy rotations, sharing no code with gplvm_ik."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation


def read(path):
    with open(path) as f:
        tokens = f.read().split()
    i = 0
    names, parents, offsets, channels = [], [], [], []
    stack = []
    while tokens[i] != "MOTION":
        t = tokens[i]
        if t in ("ROOT", "JOINT"):
            names.append(tokens[i + 1])
            parents.append(stack[-1] if stack else -1)
            i += 2
        elif t == "End":
            # skip "End Site { OFFSET x y z }"
            i += 8
        elif t == "{":
            stack.append(len(names) - 1)
            i += 1
        elif t == "}":
            stack.pop()
            i += 1
        elif t == "OFFSET":
            offsets.append([float(v) for v in tokens[i + 1:i + 4]])
            i += 4
        elif t == "CHANNELS":
            n = int(tokens[i + 1])
            channels.append(tokens[i + 2:i + 2 + n])
            i += 2 + n
        else:
            i += 1
    frames = int(tokens[i + 2])
    values = np.array(tokens[i + 6:], dtype=float).reshape(frames, -1)
    return names, parents, np.array(offsets), channels, values


def joint_positions(path):
    """[T, J, 3] world positions: translation = OFFSET + position channels,
    rotation = intrinsic Euler in the listed channel order (degrees)."""
    names, P, _ = joint_transforms(path)
    return names, P


def joint_transforms(path):
    """Names, world positions [T, J, 3] and world rotations (one scipy
    Rotation of T per joint), as joint_positions computes them."""
    names, parents, offsets, channels, values = read(path)
    T, J = len(values), len(names)
    P = np.zeros((T, J, 3))
    R = [None] * J
    col = 0
    for j in range(J):
        t = np.tile(offsets[j], (T, 1))
        order, angles = "", []
        for c in channels[j]:
            if c.endswith("position"):
                t[:, "XYZ".index(c[0])] += values[:, col]
            else:
                order += c[0]
                angles.append(values[:, col])
            col += 1
        local = Rotation.from_euler(order, np.column_stack(angles), degrees=True) if order else \
            Rotation.identity(T)
        if parents[j] < 0:
            P[:, j] = t
            R[j] = local
        else:
            P[:, j] = P[:, parents[j]] + R[parents[j]].apply(t)
            R[j] = R[parents[j]] * local
    return names, P, R
