"""Motions out as glTF 2.0, the format game engines, three.js and web viewers
read: ``write_gltf(path, skeleton, Y, frame_time)``, with the arguments of
``write_bvh``.

The file holds the skeleton as a node hierarchy (one node per joint, named
as the joint; its rest transform is the bone offset and the joint's fixed
rotation), one animation with every modelled joint's rotation and every
translated joint's translation (the root's position) at each frame, and a
stick figure skinned to the joints, so that a viewer shows the motion
without a character of its own. A ``.glb`` path gives binary glTF (one
file, the data in its binary chunk), any other path JSON glTF with the data
embedded as a base64 data URI.

glTF lengths are metres and its up axis is +Y, as in our Y-up rigs: pass
``metres_per_unit`` (0.01 for a file in centimetres) so that viewers show
the person at their size. The node transforms reproduce our forward
kinematics exactly (method.md section 4): a node's translation is
o_j + t_j, its rotation q_j, so its world position is P_parent +
R_parent (o_j + t_j).

Writing needs pygltflib, the ``gltf`` extra: ``pip install 'gplvm_ik[gltf]'``.
"""

from __future__ import annotations

import base64
import os
from typing import List, Tuple

import numpy as np

from gplvm_ik import _core, rotations
from gplvm_ik._extras import require
from gplvm_ik._files import write_atomically
from gplvm_ik.skeleton import Skeleton

# glTF constants (the specification's enums).
_FLOAT, _USHORT, _UINT = 5126, 5123, 5125
_ARRAY_BUFFER, _ELEMENT_ARRAY_BUFFER = 34962, 34963
_COMPONENT_TYPE = {np.dtype(np.float32): _FLOAT, np.dtype(np.uint16): _USHORT, np.dtype(np.uint32): _UINT}
_TYPE = {1: "SCALAR", 3: "VEC3", 4: "VEC4", 16: "MAT4"}
# A stick's thickness relative to its length, and where along it the stick is widest.
_STICK_RADIUS, _STICK_WAIST = 0.08, 0.2


class _Blob:
    """The binary buffer, its buffer views and accessors, built up together."""

    def __init__(self, gltf, pygltflib):
        self.gltf, self.lib, self.data = gltf, pygltflib, bytearray()

    def add(self, array: np.ndarray, target=None, bounds: bool = False) -> int:
        """Append ``array`` [count, k] (k of 1, 3, 4, 16) as a buffer view and an
        accessor; returns the accessor's index."""
        array = np.ascontiguousarray(array)
        count, k = array.shape
        self.data += b"\0" * (-len(self.data) % 4)  # every component type here needs 4-byte alignment at most
        view = self.lib.BufferView(buffer=0, byteOffset=len(self.data), byteLength=array.nbytes, target=target)
        self.data += array.astype(array.dtype.newbyteorder("<")).tobytes()
        self.gltf.bufferViews.append(view)
        accessor = self.lib.Accessor(bufferView=len(self.gltf.bufferViews) - 1, byteOffset=0,
                                     componentType=_COMPONENT_TYPE[array.dtype], count=count, type=_TYPE[k])
        if bounds:  # required for POSITION and animation inputs
            accessor.min = [float(v) for v in array.min(axis=0)]
            accessor.max = [float(v) for v in array.max(axis=0)]
        self.gltf.accessors.append(accessor)
        return len(self.gltf.accessors) - 1


def _xyzw(q: np.ndarray) -> np.ndarray:
    """Our (w, x, y, z) quaternions [..., 4] in glTF's (x, y, z, w) order."""
    return np.concatenate([q[..., 1:], q[..., :1]], axis=-1)


def _world(skeleton: Skeleton, quats: np.ndarray, trans: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """World rotations [J, 3, 3] and positions [J, 3] of one pose's local transforms."""
    R_local = rotations.to_matrix(quats)
    R, P = np.empty_like(R_local), np.empty_like(trans)
    for j, p in enumerate(skeleton.parents):
        R_p, P_p = (np.eye(3), np.zeros(3)) if p < 0 else (R[p], P[p])
        R[j], P[j] = R_p @ R_local[j], P_p + R_p @ trans[j]
    return R, P


def _stick(head: np.ndarray, tail: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """An elongated octahedron from head to tail [3]: vertices [6, 3] and
    outward-facing (counter-clockwise) triangles [8, 3]."""
    d = tail - head
    length = np.linalg.norm(d)
    a = np.eye(3)[np.argmin(np.abs(d))]  # the axis least along the stick
    u = np.cross(d, a)
    u *= _STICK_RADIUS * length / np.linalg.norm(u)
    v = np.cross(d / length, u)
    waist = head + _STICK_WAIST * d
    ring = [waist + u, waist + v, waist - u, waist - v]  # counter-clockwise seen from the tail
    faces = [(0, 2 + (k + 1) % 4, 2 + k) for k in range(4)] + [(1, 2 + k, 2 + (k + 1) % 4) for k in range(4)]
    return np.array([head, tail, *ring]), np.array(faces)


def _stick_figure(skeleton: Skeleton, R: np.ndarray, P: np.ndarray):
    """A stick per bone (parent to joint) and per effector (joint to effector
    point) in the rest pose's world frame [J] R, P: vertices [V, 3],
    triangles [F, 3], and the joint that moves each vertex [V]."""
    sticks: List[Tuple[int, np.ndarray, np.ndarray]] = []
    for j, p in enumerate(skeleton.parents):
        if p >= 0:
            sticks.append((int(p), P[p], P[j]))
    for name in skeleton.effectors:
        joint_name, offset = skeleton.effector(name)
        j = skeleton.joint_index(joint_name)
        sticks.append((j, P[j], P[j] + R[j] @ offset))
    size = max(float(np.ptp(np.vstack([P] + [t for _, _, t in sticks]), axis=0).max()), 1e-300)
    verts: List[np.ndarray] = []
    faces: List[np.ndarray] = []
    joints: List[np.ndarray] = []
    for joint, head, tail in sticks:
        if np.linalg.norm(tail - head) <= 1e-6 * size:  # a joint on its parent: nothing to draw
            continue
        v, f = _stick(head, tail)
        faces.append(f + 6 * len(verts))
        verts.append(v)
        joints.append(np.full(6, joint))
    if not verts:
        return None
    return np.vstack(verts), np.vstack(faces), np.concatenate(joints)


def _check(skeleton: Skeleton, Y, frame_time: float, metres_per_unit: float) -> np.ndarray:
    Y = np.atleast_2d(np.asarray(Y, float))
    if Y.ndim != 2 or Y.shape[1] != skeleton.feature_dim or len(Y) == 0:
        raise ValueError(f"Y must be [T, {skeleton.feature_dim}] with T >= 1; got {list(Y.shape)}")
    if not np.all(np.isfinite(Y)):
        raise ValueError("Y must be finite")
    if not (np.isfinite(frame_time) and frame_time > 0):
        raise ValueError(f"frame_time must be a positive number of seconds; got {frame_time}")
    if not (np.isfinite(metres_per_unit) and metres_per_unit > 0):
        raise ValueError(f"metres_per_unit must be > 0; got {metres_per_unit}")
    return Y


def write_gltf(path, skeleton: Skeleton, Y, frame_time: float, metres_per_unit: float = 1.0,
               stick_figure: bool = True) -> None:
    """Write poses Y [T, D] of ``skeleton``, one every ``frame_time`` seconds,
    as glTF 2.0: binary (``.glb``) or JSON with the data embedded (any other
    suffix).

    Lengths are multiplied by ``metres_per_unit`` (glTF's unit is the metre;
    the default 1 leaves them as they are). ``stick_figure`` adds a mesh
    skinned to the joints (a stick per bone and per effector) for viewers to
    draw. Written to a temporary file and renamed, so a failure leaves an
    existing file intact. Raises ValueError for poses of another shape or
    non-finite numbers, MissingExtraError without pygltflib."""
    lib = require("pygltflib", "gltf", "glTF export")
    Y = _check(skeleton, Y, frame_time, metres_per_unit)
    gltf = lib.GLTF2(asset=lib.Asset(version="2.0", generator=f"gplvm_ik {_core.__version__}"))
    blob = _Blob(gltf, lib)
    rest_q, rest_t = skeleton.local_transforms(skeleton.rest_pose())
    root = _add_joints(gltf, lib, skeleton, rest_q[0], rest_t[0] * metres_per_unit)
    scene = [root]
    if stick_figure:
        R, P = _world(skeleton, rest_q[0], rest_t[0] * metres_per_unit)
        figure = _add_stick_figure(gltf, blob, skeleton, R, P, root)
        if figure is not None:
            scene.append(figure)
    _add_animation(gltf, blob, skeleton, Y, frame_time, metres_per_unit)
    gltf.scenes.append(lib.Scene(name="motion", nodes=scene))
    gltf.scene = 0

    blob.data += b"\0" * (-len(blob.data) % 4)
    gltf.buffers.append(lib.Buffer(byteLength=len(blob.data)))
    if os.fspath(path).lower().endswith(".glb"):
        gltf.set_binary_blob(bytes(blob.data))
        write_atomically(path, b"".join(gltf.save_to_bytes()))
    else:
        gltf.buffers[0].uri = "data:application/octet-stream;base64," + base64.b64encode(blob.data).decode("ascii")
        write_atomically(path, gltf.gltf_to_json().encode("utf-8"))


def _add_joints(gltf, lib, skeleton: Skeleton, rest_q: np.ndarray, rest_t: np.ndarray) -> int:
    """A node per joint (node j is joint j) at its rest transform; returns the
    one root node (a plain node above the joints when the skeleton has several)."""
    parents = skeleton.parents
    for j, name in enumerate(skeleton.joint_names):
        node = lib.Node(name=name, translation=[float(v) for v in rest_t[j]],
                        rotation=[float(v) for v in _xyzw(rest_q[j])])
        children = [int(c) for c in np.flatnonzero(parents == j)]
        if children:
            node.children = children
        gltf.nodes.append(node)
    roots = [int(j) for j in np.flatnonzero(parents < 0)]
    if len(roots) == 1:
        return roots[0]
    gltf.nodes.append(lib.Node(name="skeleton", children=roots))  # a skin's joints need one common root
    return len(gltf.nodes) - 1


def _add_stick_figure(gltf, blob: _Blob, skeleton: Skeleton, R: np.ndarray, P: np.ndarray, root: int):
    """The stick figure's mesh, its skin (inverse bind matrices from the rest
    pose's world rotations R [J, 3, 3] and positions P [J, 3]) and the node
    that draws it; returns that node, or None for a skeleton with no bone."""
    lib = blob.lib
    sticks = _stick_figure(skeleton, R, P)
    if sticks is None:
        return None
    verts, faces, vert_joints = sticks
    joints = np.zeros((len(verts), 4), np.uint16)
    joints[:, 0] = vert_joints
    weights = np.zeros((len(verts), 4), np.float32)
    weights[:, 0] = 1.0  # each stick moves rigidly with one joint
    attributes = lib.Attributes(POSITION=blob.add(verts.astype(np.float32), _ARRAY_BUFFER, bounds=True),
                                JOINTS_0=blob.add(joints, _ARRAY_BUFFER), WEIGHTS_0=blob.add(weights, _ARRAY_BUFFER))
    indices = blob.add(faces.reshape(-1, 1).astype(np.uint32), _ELEMENT_ARRAY_BUFFER)
    colour = lib.PbrMetallicRoughness(baseColorFactor=[0.12, 0.37, 0.75, 1.0], metallicFactor=0.0, roughnessFactor=0.8)
    gltf.materials.append(lib.Material(name="stick", pbrMetallicRoughness=colour))
    gltf.meshes.append(lib.Mesh(name="sticks", primitives=[lib.Primitive(attributes=attributes, indices=indices,
                                                                         material=0)]))
    # Inverse bind matrices: the inverse [R^T, -R^T P] of each joint's rest world transform, column-major.
    J = len(R)
    ibm = np.zeros((J, 4, 4))
    ibm[:, :3, :3] = np.transpose(R, (0, 2, 1))
    ibm[:, :3, 3] = -np.einsum("jab,ja->jb", R, P)
    ibm[:, 3, 3] = 1.0
    ibm_accessor = blob.add(np.transpose(ibm, (0, 2, 1)).reshape(J, 16).astype(np.float32))
    gltf.skins.append(lib.Skin(name="skeleton", joints=list(range(J)), inverseBindMatrices=ibm_accessor,
                               skeleton=root))
    # At the scene's root, untransformed: a skinned mesh's own node transform is ignored.
    gltf.nodes.append(lib.Node(name="stick figure", mesh=0, skin=0))
    return len(gltf.nodes) - 1


def _add_animation(gltf, blob: _Blob, skeleton: Skeleton, Y: np.ndarray, frame_time: float,
                   metres_per_unit: float) -> None:
    """One animation: a keyframe per pose, each modelled joint's rotation and
    each translated joint's (and root's) translation, linearly interpolated."""
    lib = blob.lib
    T, parents = len(Y), skeleton.parents
    quats, trans = skeleton.local_transforms(Y)
    times = blob.add((np.arange(T) * frame_time).astype(np.float32).reshape(T, 1), bounds=True)
    animation = lib.Animation(name="motion")

    def channel(node: int, path: str, values: np.ndarray) -> None:
        animation.samplers.append(lib.AnimationSampler(input=times, output=blob.add(values), interpolation="LINEAR"))
        animation.channels.append(lib.AnimationChannel(sampler=len(animation.samplers) - 1,
                                                       target=lib.AnimationChannelTarget(node=node, path=path)))

    for j in skeleton.rotated_joints:
        q = _xyzw(rotations.make_continuous(quats[:, j])).astype(np.float32)  # continuous: slerp takes the short way
        channel(j, "rotation", q / np.linalg.norm(q, axis=1, keepdims=True))  # unit in single precision too
    for j in sorted(set(skeleton.translated_joints) | {int(j) for j in np.flatnonzero(parents < 0)}):
        channel(j, "translation", (trans[:, j] * metres_per_unit).astype(np.float32))
    gltf.animations.append(animation)
