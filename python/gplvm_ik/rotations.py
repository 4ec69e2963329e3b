"""Quaternion helpers (w, x, y, z; Hamilton product; active rotations),
vectorised over leading axes. Used for data preparation; the hot paths
(FK, Jacobians) are in C++."""

from __future__ import annotations

import numpy as np

_AXES = {"X": 0, "Y": 1, "Z": 2}


def multiply(a, b):
    """Hamilton product a * b of quaternion arrays [..., 4]."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    aw, ax, ay, az = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bw, bx, by, bz = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = aw * bw - ax * bx - ay * by - az * bz
    out[..., 1] = aw * bx + ax * bw + ay * bz - az * by
    out[..., 2] = aw * by - ax * bz + ay * bw + az * bx
    out[..., 3] = aw * bz + ax * by - ay * bx + az * bw
    return out


def conjugate(q):
    """Conjugates [..., 4] (the inverse rotations of unit quaternions)."""
    q = np.asarray(q, float)
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def normalize(q):
    """Unit quaternions [..., 4]: q / |q|."""
    q = np.asarray(q, float)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def axis_angle(axis: str, angle):
    """Quaternions [..., 4] of rotations by angle (radians) about X, Y or Z."""
    angle = np.asarray(angle, float)
    q = np.zeros(angle.shape + (4,))
    q[..., 0] = np.cos(angle / 2)
    q[..., 1 + _AXES[axis]] = np.sin(angle / 2)
    return q


def from_euler(order: str, angles):
    """Intrinsic Euler angles (radians) [..., k] applied in ``order`` (e.g.
    "ZYX": R = Rz(a0) Ry(a1) Rx(a2), the BVH convention)."""
    angles = np.asarray(angles, float)
    q = np.zeros(angles.shape[:-1] + (4,))
    q[..., 0] = 1.0
    for k, axis in enumerate(order):
        q = multiply(q, axis_angle(axis, angles[..., k]))
    return q


def to_matrix(q):
    """Rotation matrices [..., 3, 3] of (not necessarily unit) quaternions."""
    w, x, y, z = np.moveaxis(normalize(q), -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1)], -2)


def to_euler(order: str, q):
    """Intrinsic Euler angles (radians) [..., 3] with R = R_o0 R_o1 R_o2 for a
    permutation ``order`` of "XYZ" (inverse of ``from_euler``)."""
    R = to_matrix(q)
    i, j, k = (_AXES[a] for a in order)
    # Parity of the permutation decides the signs (Shoemake's Euler angles).
    sign = 1.0 if (i, j, k) in ((0, 1, 2), (1, 2, 0), (2, 0, 1)) else -1.0
    a1 = np.arcsin(np.clip(sign * R[..., i, k], -1.0, 1.0))
    a0 = np.arctan2(-sign * R[..., j, k], R[..., k, k])
    a2 = np.arctan2(-sign * R[..., i, j], R[..., i, i])
    # Gimbal lock (|a1| = 90 deg): put all of the shared rotation on a0.
    lock = np.abs(np.abs(sign * R[..., i, k]) - 1.0) < 1e-12
    if np.any(lock):
        a2 = np.where(lock, 0.0, a2)
        a0 = np.where(lock, np.arctan2(sign * R[..., k, j], R[..., j, j]), a0)
    return np.stack([a0, a1, a2], axis=-1)


def rotate(q, v):
    """Rotate vectors v [..., 3] by quaternions q [..., 4]."""
    return np.einsum("...ij,...j->...i", to_matrix(q), np.asarray(v, float))


def make_continuous(q, reference=None):
    """Flip signs along axis 0 (time) so that dot(q_t, q_{t-1}) >= 0; the
    first frame is put in the hemisphere of ``reference`` (default: w >= 0).
    q is [T, ..., 4]; returns a new array."""
    q = np.array(q, float, copy=True)
    ref = np.zeros(q.shape[1:])
    ref[..., 0] = 1.0
    if reference is not None:
        ref = np.broadcast_to(np.asarray(reference, float), q.shape[1:])
    flip = np.sum(q[0] * ref, axis=-1) < 0
    q[0][flip] *= -1
    for t in range(1, len(q)):
        flip = np.sum(q[t] * q[t - 1], axis=-1) < 0
        q[t][flip] *= -1
    return q


def slerp(q0, q1, s):
    """Spherical interpolation between unit quaternions [..., 4] (the short way)."""
    q0, q1 = np.asarray(q0, float), np.asarray(q1, float)
    s = np.asarray(s, float)[..., None]
    d = np.sum(q0 * q1, axis=-1, keepdims=True)
    q1 = np.where(d < 0, -q1, q1)
    d = np.abs(d)
    theta = np.arccos(np.clip(d, -1.0, 1.0))
    sin = np.sin(theta)
    near = sin < 1e-9
    w0 = np.where(near, 1.0 - s, np.sin((1.0 - s) * theta) / np.where(near, 1.0, sin))
    w1 = np.where(near, s, np.sin(s * theta) / np.where(near, 1.0, sin))
    return normalize(w0 * q0 + w1 * q1)


def twist_angle(q, axis):
    """Angle of the twist of q about a unit axis in the decomposition
    q = twist(axis) * swing, with swing's axis perpendicular to ``axis``.
    Turning a rotation by phi about the axis (left product) adds phi."""
    q = np.asarray(q, float)
    return 2.0 * np.arctan2(q[..., 1:] @ np.asarray(axis, float), q[..., 0])


def mean(q):
    """Chordal L2 mean of unit quaternions [T, ..., 4] along axis 0."""
    q = make_continuous(q)
    m = np.sum(q * np.sign(np.sum(q * q[:1], axis=-1, keepdims=True) + 1e-300), axis=0)
    return normalize(m)
