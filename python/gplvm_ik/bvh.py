"""The BVH format: reading a file into its joints, channels and frames
(``read_bvh``, checked line by line: ``BvhError`` names the line), and
writing poses of a skeleton as a file (``write_bvh``) that any BVH viewer
shows. ``mocap.load_bvh`` makes a ``Motion`` of what ``read_bvh`` reads."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Dict, List, NamedTuple, Optional, Tuple

import numpy as np

from gplvm_ik import rotations
from gplvm_ik._files import write_atomically
from gplvm_ik.skeleton import Skeleton

_CHANNELS = {f"{a}{kind}" for a in "XYZ" for kind in ("position", "rotation")}


class BvhError(ValueError):
    """A malformed BVH file; the message names the file and line."""

    def __init__(self, path, line: int, message: str):
        super().__init__(f"{path}:{line}: {message}")
        self.line = line


@dataclass
class _Joint:
    name: str
    parent: int
    line: int
    offset: Optional[np.ndarray] = None
    channels: List[str] = field(default_factory=list)


# Larger magnitudes are no length or angle any capture holds (1e12 mm is a
# million kilometres): they are corruption, and would overflow downstream.
_ABSURD = 1e12


def _floats(tokens, path, line, what):
    try:
        values = [float(t) for t in tokens]
    except ValueError:
        bad = next(t for t in tokens if not _is_float(t))
        raise BvhError(path, line, f"{what}: '{bad}' is not a number") from None
    for v in values:
        if not abs(v) <= _ABSURD:
            raise BvhError(path, line, f"{what}: {v:g} is not a finite number of plausible size (|x| <= 1e12)")
    return values


def _is_float(token) -> bool:
    try:
        float(token)
        return True
    except ValueError:
        return False


def _pending_line(pending, joints, ln):
    return joints[pending[1]].line if pending[0] == "joint" else ln - 1


def _parse_bvh(text: str, path):
    lines = text.splitlines()
    n = len(lines)
    i = 0

    def next_line():
        nonlocal i
        while i < n and not lines[i].strip():
            i += 1
        if i >= n:
            return None, n
        i += 1
        return lines[i - 1].strip(), i

    first, ln = next_line()
    if first is None or first.split()[0].upper() != "HIERARCHY":
        raise BvhError(path, ln, "a BVH file starts with HIERARCHY")
    joints: List[_Joint] = []
    end_sites: List[Tuple[int, Optional[np.ndarray]]] = []
    stack: List[Tuple[str, int]] = []  # ("joint", index) or ("end", index into end_sites)
    pending: Optional[Tuple[str, int]] = None
    while True:
        line, ln = next_line()
        if line is None:
            raise BvhError(path, ln, f"unexpected end of file in HIERARCHY ({len(stack)} '{{' not closed)")
        tokens = line.split()
        key = tokens[0].upper()
        opens = tokens[-1] == "{" and key != "{"
        if opens:
            tokens = tokens[:-1]
        if key in ("ROOT", "JOINT"):
            if pending is not None:
                raise BvhError(path, ln, f"expected '{{' after line {pending[1]}")
            if key == "JOINT" and not stack:
                raise BvhError(path, ln, "JOINT outside of any ROOT (missing '{' or extra '}')")
            if key == "ROOT" and stack:
                raise BvhError(path, ln, "ROOT inside another joint (missing '}')")
            if stack and stack[-1][0] == "end":
                raise BvhError(path, ln, "a joint inside an End Site (missing '}')")
            name = line.strip()[len(tokens[0]):].strip().rstrip("{").strip()
            if not name:
                raise BvhError(path, ln, f"{key} without a name")
            if any(j.name == name for j in joints):
                raise BvhError(path, ln, f"joint name '{name}' appears twice")
            parent = stack[-1][1] if stack else -1
            joints.append(_Joint(name, parent, ln))
            pending = ("joint", len(joints) - 1)
        elif key == "END":
            if pending is not None:
                raise BvhError(path, ln, f"expected '{{' after line {joints[pending[1]].line}")
            if not stack or stack[-1][0] != "joint":
                raise BvhError(path, ln, "End Site outside of a joint")
            end_sites.append((stack[-1][1], None))
            pending = ("end", len(end_sites) - 1)
        elif key == "{":
            if pending is None:
                raise BvhError(path, ln, "unexpected '{'")
            stack.append(pending)
            pending = None
            continue
        elif key == "}":
            if pending is not None:
                raise BvhError(path, ln, "expected '{' before '}'")
            if not stack:
                raise BvhError(path, ln, "unmatched '}'")
            kind, idx = stack.pop()
            if kind == "joint" and joints[idx].offset is None:
                raise BvhError(path, ln, f"joint '{joints[idx].name}' has no OFFSET")
            if kind == "end" and end_sites[idx][1] is None:
                raise BvhError(path, ln, "End Site has no OFFSET")
            continue
        elif key == "OFFSET":
            target = stack[-1] if stack else None
            if pending is not None:
                raise BvhError(path, ln, f"expected '{{' after line {_pending_line(pending, joints, ln)}")
            if target is None:
                raise BvhError(path, ln, "OFFSET outside of a joint's braces")
            if len(tokens) != 4:
                raise BvhError(path, ln, f"OFFSET needs 3 numbers; got {len(tokens) - 1}")
            off = np.array(_floats(tokens[1:], path, ln, "OFFSET"))
            if target[0] == "joint":
                joints[target[1]].offset = off
            else:
                end_sites[target[1]] = (end_sites[target[1]][0], off)
        elif key == "CHANNELS":
            if pending is not None:
                raise BvhError(path, ln, f"expected '{{' after line {_pending_line(pending, joints, ln)}")
            if not stack or stack[-1][0] != "joint":
                raise BvhError(path, ln, "CHANNELS outside of a joint's braces")
            if len(tokens) < 2 or not tokens[1].isdigit():
                raise BvhError(path, ln, "CHANNELS needs a count, then the channel names")
            count, names = int(tokens[1]), tokens[2:]
            if count != len(names):
                raise BvhError(path, ln, f"CHANNELS says {count} channels but lists {len(names)}")
            for c in names:
                if c not in _CHANNELS:
                    raise BvhError(path, ln, f"unknown channel '{c}' (expected Xposition ... Zrotation)")
            if len(set(names)) != len(names):
                raise BvhError(path, ln, "a channel is listed twice")
            joints[stack[-1][1]].channels = names
        elif key == "MOTION":
            if stack or pending is not None:
                raise BvhError(path, ln, f"MOTION before the hierarchy is closed ({len(stack)} '{{' open)")
            break
        else:
            raise BvhError(path, ln, f"unexpected '{tokens[0]}' in HIERARCHY")
        if opens:
            if pending is None:  # "OFFSET 0 1 0 {": a brace that opens nothing
                raise BvhError(path, ln, "unexpected '{'")
            stack.append(pending)
            pending = None
    if not joints:
        raise BvhError(path, ln, "the hierarchy has no joints")

    line, ln = next_line()
    if line is None or not line.lower().startswith("frames"):
        raise BvhError(path, ln, "expected 'Frames: N' after MOTION")
    try:
        n_frames = int(line.split(":", 1)[1]) if ":" in line else int(line.split()[1])
    except (ValueError, IndexError):
        raise BvhError(path, ln, "expected 'Frames: N' with an integer N") from None
    if n_frames < 0:
        raise BvhError(path, ln, f"Frames must be >= 0; got {n_frames}")
    line, ln = next_line()
    if line is None or not line.lower().startswith("frame time"):
        raise BvhError(path, ln, "expected 'Frame Time: seconds' after Frames")
    try:
        frame_time = float(line.split(":", 1)[1])
    except (ValueError, IndexError):
        raise BvhError(path, ln, "expected 'Frame Time: seconds' with a number") from None
    if not 0 < frame_time <= 3600:
        raise BvhError(path, ln, f"Frame Time must be a number of seconds in (0, 3600]; got {frame_time}")
    n_channels = sum(len(j.channels) for j in joints)
    rows = []  # not preallocated: the declared count is checked against the lines found
    t = 0
    while True:
        line, ln = next_line()
        if line is None:
            break
        if t >= n_frames:
            raise BvhError(path, ln, f"more frame lines than the {n_frames} declared")
        tokens = line.split()
        if len(tokens) != n_channels:
            raise BvhError(path, ln, f"frame {t} has {len(tokens)} numbers; the hierarchy has "
                           f"{n_channels} channels")
        rows.append(_floats(tokens, path, ln, f"frame {t}"))
        t += 1
    if t != n_frames:
        raise BvhError(path, ln, f"the file declares {n_frames} frames but holds {t}")
    values = np.array(rows, dtype=float).reshape(n_frames, n_channels)
    return joints, end_sites, frame_time, values



class BvhContent(NamedTuple):
    """What a BVH file holds, in the order ``Motion`` takes it: the joints'
    ``joint_names``, ``parents`` [J] (-1 for a root), ``offsets`` [J, 3] and
    ``channels`` (names per joint, in file order), the ``end_sites`` (joint,
    offset [3]), the ``frame_time`` (seconds) and the channel ``values``
    [T, C]."""
    joint_names: List[str]
    parents: List[int]
    offsets: np.ndarray
    channels: List[List[str]]
    end_sites: List[Tuple[int, Optional[np.ndarray]]]
    frame_time: float
    values: np.ndarray


def read_bvh(path) -> BvhContent:
    """The content of the BVH file at ``path``: any channel order and Euler
    order the format allows. A malformed file raises ``BvhError`` (a
    ValueError) naming the line."""
    path = os.fspath(path)
    with open(path, "r", encoding="utf-8", errors="replace") as f:
        text = f.read()
    joints, end_sites, frame_time, values = _parse_bvh(text, path)
    return BvhContent([j.name for j in joints], [j.parent for j in joints], np.array([j.offset for j in joints]),
                      [j.channels for j in joints], end_sites, frame_time, values)


def write_bvh(path, skeleton: Skeleton, Y, frame_time: float) -> None:
    """Write poses Y [T, D] of ``skeleton`` as BVH: the root (and any translated
    joint) with position channels, every joint with Z, Y, X rotation channels
    (degrees), End Sites at effector offsets or zero. Written to a temporary
    file and renamed, so a failure leaves an existing file intact.

    A joint with position channels gets OFFSET 0 0 0 and its whole local
    position (bone offset plus translation) in the channels. BVH readers
    disagree on whether position channels add to the OFFSET (we add them,
    Blender's importer replaces the OFFSET with them); with a zero OFFSET
    every reader places the character where we do."""
    Y = np.atleast_2d(np.asarray(Y, float))
    if Y.shape[1] != skeleton.feature_dim:
        raise ValueError(f"Y must be [T, {skeleton.feature_dim}]; got {list(Y.shape)}")
    if not np.all(np.isfinite(Y)):
        raise ValueError("Y must be finite")
    names, parents, offsets = skeleton.joint_names, skeleton.parents, skeleton.offsets
    J = len(names)
    translated = set(skeleton.translated_joints) | {j for j in range(J) if parents[j] < 0}
    children: Dict[int, List[int]] = {j: [] for j in range(J)}
    for j in range(J):
        if parents[j] >= 0:
            children[parents[j]].append(j)
    ends: Dict[int, np.ndarray] = {}
    for name in skeleton.effectors:
        jname, off = skeleton.effector(name)
        ends.setdefault(names.index(jname), off)

    lines = ["HIERARCHY"]

    def emit(j, depth):
        pad = "  " * depth
        lines.append(f"{pad}{'ROOT' if parents[j] < 0 else 'JOINT'} {names[j]}")
        lines.append(pad + "{")
        o = np.zeros(3) if j in translated else offsets[j]
        lines.append(f"{pad}  OFFSET {o[0]:.9g} {o[1]:.9g} {o[2]:.9g}")
        ch = (["Xposition", "Yposition", "Zposition"] if j in translated else []) + \
             ["Zrotation", "Yrotation", "Xrotation"]
        lines.append(f"{pad}  CHANNELS {len(ch)} " + " ".join(ch))
        for c in children[j]:
            emit(c, depth + 1)
        if not children[j]:
            e = ends.get(j, np.zeros(3))
            lines.extend([f"{pad}  End Site", pad + "  {",
                          f"{pad}    OFFSET {e[0]:.9g} {e[1]:.9g} {e[2]:.9g}", pad + "  }"])
        lines.append(pad + "}")

    order = []
    for j in range(J):
        if parents[j] < 0:
            emit(j, 0)

    def walk(j):
        order.append(j)
        for c in children[j]:
            walk(c)

    for j in range(J):
        if parents[j] < 0:
            walk(j)
    T = len(Y)
    quats, trans = skeleton.local_transforms(Y)
    euler = np.degrees(rotations.to_euler("ZYX", quats))
    lines.extend(["MOTION", f"Frames: {T}", f"Frame Time: {frame_time:.9g}"])
    for t in range(T):
        row = []
        for j in order:
            if j in translated:
                row += list(trans[t, j])
            row += list(euler[t, j])
        lines.append(" ".join(f"{v:.9g}" for v in row))
    write_atomically(path, ("\n".join(lines) + "\n").encode())
