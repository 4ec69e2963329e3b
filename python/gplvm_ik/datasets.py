"""Data sets the project makes itself.

``synthetic_catches`` is the built-in default: a seated upper-body character
(the paper's setting) catching balls thrown toward it with the right hand.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Dict, List, Tuple

import numpy as np
from scipy.optimize import least_squares

from gplvm_ik import rotations
from gplvm_ik.mocap import PoseData
from gplvm_ik.skeleton import Skeleton

FPS = 25.0
GRAVITY = np.array([0.0, -9.81, 0.0])

# The seated character, in metres: Y up, facing +Z, its right side at -X,
# bones at rest along the T-pose. Modelled joints (the paper's set) carry a
# quaternion in the pose vector; the rest keep fixed rotations.
_JOINTS = [
    # name, parent, offset
    ("torso", None, (0.0, 0.60, 0.0)),
    ("neck", "torso", (0.0, 0.50, 0.0)),
    ("head", "neck", (0.0, 0.12, 0.03)),
    ("right_clavicle", "torso", (-0.03, 0.46, 0.0)),
    ("right_upper_arm", "right_clavicle", (-0.17, 0.02, 0.0)),
    ("right_forearm", "right_upper_arm", (-0.29, 0.0, 0.0)),
    ("right_hand", "right_forearm", (-0.25, 0.0, 0.0)),
    ("left_clavicle", "torso", (0.03, 0.46, 0.0)),
    ("left_upper_arm", "left_clavicle", (0.17, 0.02, 0.0)),
    ("left_forearm", "left_upper_arm", (0.29, 0.0, 0.0)),
    ("left_hand", "left_forearm", (0.25, 0.0, 0.0)),
    ("right_hip", "torso", (-0.10, -0.08, 0.0)),
    ("right_knee", "right_hip", (0.0, -0.45, 0.0)),
    ("right_ankle", "right_knee", (0.0, -0.45, 0.0)),
    ("left_hip", "torso", (0.10, -0.08, 0.0)),
    ("left_knee", "left_hip", (0.0, -0.45, 0.0)),
    ("left_ankle", "left_knee", (0.0, -0.45, 0.0)),
]
HAND_TIP = np.array([-0.09, 0.0, 0.0])  # knuckles, in the wrist's frame
MODELLED = ["torso", "neck", "right_clavicle", "right_upper_arm", "right_forearm", "right_hand"]

# Local rotation of each modelled joint: intrinsic Euler angles (radians) in
# the given order, and human ranges. Signs: torso X leans forward, Z leans to
# the right; shoulder Z lowers the arm from horizontal, Y swings it forward,
# X turns it about its own axis; elbow Y flexes, X pronates.
JOINT_RANGES: Dict[str, Tuple[str, Tuple[float, float, float], Tuple[float, float, float]]] = {
    "torso": ("XZY", (-0.20, -0.35, -0.60), (0.60, 0.35, 0.60)),
    "neck": ("YXZ", (-1.20, -0.60, -0.40), (1.20, 0.80, 0.40)),
    "right_clavicle": ("ZYX", (-0.45, -0.30, -0.20), (0.15, 0.30, 0.20)),
    "right_upper_arm": ("YZX", (-0.60, -1.00, -1.20), (1.60, 1.55, 1.20)),
    "right_forearm": ("YXZ", (0.05, -0.80, -0.15), (2.50, 0.80, 0.15)),
    "right_hand": ("ZYX", (-1.00, -0.40, -0.30), (1.00, 0.50, 0.30)),
}
HOME_ANGLES = {
    "torso": (0.05, 0.0, 0.0),
    "neck": (0.0, 0.15, 0.0),
    "right_clavicle": (0.05, 0.0, 0.0),
    "right_upper_arm": (0.30, 1.35, 0.10),
    "right_forearm": (1.30, 0.20, 0.05),
    "right_hand": (0.10, 0.0, 0.0),
}
# Fixed joints: the left arm rests on the lap, the legs are seated.
_FIXED_ANGLES = {
    "left_upper_arm": ("YZX", (-0.3, -1.35, 0.0)),
    "left_forearm": ("YXZ", (-1.3, 0.0, 0.0)),
    "right_hip": ("XYZ", (-1.5, 0.0, 0.0)),
    "right_knee": ("XYZ", (1.5, 0.0, 0.0)),
    "left_hip": ("XYZ", (-1.5, 0.0, 0.0)),
    "left_knee": ("XYZ", (1.5, 0.0, 0.0)),
}
ARM = ["torso", "right_clavicle", "right_upper_arm", "right_forearm", "right_hand"]


def catch_skeleton() -> Skeleton:
    """The seated character: root ``torso`` translated and rotated, the six
    modelled joints, and a ``right_hand`` effector at the knuckles."""
    names = [j[0] for j in _JOINTS]
    parents = [-1 if p is None else names.index(p) for _, p, _ in _JOINTS]
    offsets = [o for _, _, o in _JOINTS]
    fixed = np.tile([1.0, 0.0, 0.0, 0.0], (len(names), 1))
    for name, (order, angles) in _FIXED_ANGLES.items():
        fixed[names.index(name)] = rotations.from_euler(order, angles)
    modelled = [names.index(n) for n in MODELLED]
    return Skeleton(names, parents, offsets, fixed, [0], modelled,
                    [("right_hand", names.index("right_hand"), HAND_TIP)])


# Per modelled joint, the axis (0 X, 1 Y, 2 Z) of each of its three Euler turns.
_EULER_AXES = np.array([["XYZ".index(a) for a in JOINT_RANGES[n][0]] for n in MODELLED])


def angles_to_pose(root_t, angles: Dict[str, np.ndarray]) -> np.ndarray:
    """Pose vectors [T, D] from root translations [T, 3] and per-joint angles [T, 3]."""
    a = np.stack([np.atleast_2d(angles[name]) for name in MODELLED], axis=1)  # [T, J, 3]
    # rotations.from_euler for every joint at once (the same products, the
    # same numbers): q = R_o0 R_o1 R_o2 as three axis turns.
    q = np.zeros(a.shape[:2] + (4,))
    q[..., 0] = 1.0
    J = len(MODELLED)
    for k in range(3):
        turn = np.zeros(a.shape[:2] + (4,))
        turn[..., 0] = np.cos(a[..., k] / 2)
        turn[:, np.arange(J), 1 + _EULER_AXES[:, k]] = np.sin(a[..., k] / 2)
        q = rotations.multiply(q, turn)
    return np.hstack([np.atleast_2d(root_t), q.reshape(len(q), -1)])


def _root_shift(torso_angles):
    """The pelvis slides a little as the upper body leans (seated weight shift)."""
    a = np.atleast_2d(torso_angles)
    return np.column_stack([-0.04 * np.sin(a[:, 1]), -0.01 * (1 - np.cos(a[:, 0])), 0.05 * np.sin(a[:, 0])])


def _min_jerk(s):
    s = np.clip(s, 0.0, 1.0)
    return s ** 3 * (10 - 15 * s + 6 * s ** 2)


@dataclass
class CatchDataset:
    """``poses`` (PoseData, all trials stacked, metres, 25 Hz), ``trials``
    ((start, stop) frame ranges), ``ball`` [T, 3] ball positions,
    ``catch_frames`` (one global frame index per trial), ``angles`` (per
    modelled joint, [T, 3] Euler angles in ``JOINT_RANGES`` order),
    ``home_pose`` [D] and each trial's ``styles``."""
    poses: PoseData
    trials: List[Tuple[int, int]]
    ball: np.ndarray
    catch_frames: List[int]
    angles: Dict[str, np.ndarray]
    home_pose: np.ndarray
    styles: List[dict] = field(default_factory=list)

    @property
    def skeleton(self) -> Skeleton:
        """The catcher's skeleton (the poses' skeleton)."""
        return self.poses.skeleton


class _ArmIK:
    """Regularised IK over the arm and torso angles toward a preferred
    (style) posture, within the human ranges, then an exact touch-up."""

    def __init__(self, skeleton: Skeleton):
        self.skeleton = skeleton
        self.lo = np.concatenate([JOINT_RANGES[n][1] for n in ARM])
        self.hi = np.concatenate([JOINT_RANGES[n][2] for n in ARM])

    def poses(self, thetas, neck):
        """Pose vectors [K, D] for arm angles [K, 15] and one neck posture."""
        thetas = np.atleast_2d(thetas)
        angles = {n: thetas[:, 3 * i:3 * i + 3] for i, n in enumerate(ARM)}
        angles["neck"] = np.tile(neck, (len(thetas), 1))
        return angles_to_pose(_root_shift(angles["torso"]), angles)

    def pose(self, theta, neck):
        return self.poses(theta, neck)[0]

    def tip(self, theta, neck):
        return self.skeleton.effector_positions(self.pose(theta, neck), "right_hand")

    def tip_jacobian(self, theta, neck, h=1e-7):
        """d tip / d theta [3, 15], central differences evaluated as one batch."""
        steps = h * np.eye(len(theta))
        tips = self.skeleton.effector_positions(self.poses(np.vstack([theta + steps, theta - steps]), neck),
                                                "right_hand")
        return ((tips[: len(theta)] - tips[len(theta):]) / (2 * h)).T

    def solve(self, target, preferred, weights, neck):
        eps = 1e-6
        lo, hi = self.lo + eps, self.hi - eps
        x0 = np.clip(preferred, lo, hi)

        def residual(theta, w_tip):
            return np.concatenate([w_tip * (self.tip(theta, neck) - target),
                                   np.sqrt(weights) * (theta - preferred)])

        def jacobian(theta, w_tip):
            return np.vstack([w_tip * self.tip_jacobian(theta, neck), np.diag(np.sqrt(weights))])

        r = least_squares(residual, x0, jac=jacobian, bounds=(lo, hi), args=(30.0,), xtol=1e-12,
                          ftol=1e-12)
        theta = r.x
        # Touch-up: the hand must reach the target exactly.
        r = least_squares(residual, theta, jac=jacobian, bounds=(lo, hi), args=(1e4,), xtol=1e-14,
                          ftol=1e-14, gtol=1e-14)
        theta = r.x
        return theta, float(np.linalg.norm(self.tip(theta, neck) - target))


def _neck_toward(skeleton, pose, point):
    """Neck angles (yaw, pitch, roll) that turn the head toward a point,
    clamped to the neck's range."""
    P = skeleton.joint_positions(pose)
    names = skeleton.joint_names
    neck = P[names.index("neck")]
    d = point - neck
    torso_q = pose[3:7]
    d_local = rotations.rotate(rotations.conjugate(torso_q), d)
    yaw = np.arctan2(d_local[0], d_local[2])
    pitch = -np.arctan2(d_local[1], np.hypot(d_local[0], d_local[2]))
    _, lo, hi = JOINT_RANGES["neck"]
    return np.clip([yaw, pitch + 0.1, 0.0], lo, hi)


def synthetic_catches(n_trials: int = 11, seed: int = 0) -> CatchDataset:
    """Seated right-hand catches (the paper's experiment, generated).

    Every trial starts at the same 'home' pose. A ball is thrown from about
    4 m in front on a ballistic path to a catch point around the right side
    of the body; after a reaction time the hand reaches it with a
    minimum-jerk motion (in joint space, all joints within human ranges),
    arriving at the catch frame, the torso leaning and the head tracking the
    ball; then the hand gives way with the ball and settles. Styles vary per
    trial: elbow height, torso lean, reaction time, flight time (speed).
    Frames at 25 Hz; positions in metres.
    """
    if not isinstance(n_trials, (int, np.integer)) or n_trials < 1:
        raise ValueError(f"n_trials must be a positive integer; got {n_trials!r}")
    rng = np.random.default_rng(seed)
    skeleton = catch_skeleton()
    ik = _ArmIK(skeleton)
    home_theta = np.concatenate([HOME_ANGLES[n] for n in ARM])
    home_neck = np.array(HOME_ANGLES["neck"])
    home_pose = ik.pose(home_theta, home_neck)
    shoulder = skeleton.joint_positions(home_pose)[skeleton.joint_index("right_upper_arm")]

    poses, balls, angle_rows, trials, catch_frames, styles = [], [], [], [], [], []
    start = 0
    for _ in range(n_trials):
        style = dict(elbow_height=rng.uniform(0, 1), lean=rng.uniform(0.2, 1.0),
                     reaction=rng.uniform(0.16, 0.32), arrive_early=rng.uniform(0.0, 0.1),
                     give=rng.uniform(0.04, 0.09))
        # A reachable catch point around the right side, and a solution for it.
        for _attempt in range(50):
            c = shoulder + np.array([rng.uniform(-0.35, 0.15), rng.uniform(-0.30, 0.35),
                                     rng.uniform(0.20, 0.50)])
            lateral, forward = -(c[0] - shoulder[0]), c[2]
            preferred = home_theta.copy()
            preferred[0:3] = [style["lean"] * 0.5 * forward, style["lean"] * 0.3 * lateral, 0.2 * lateral]
            preferred[6:9] = [0.9, 0.3 - 0.8 * (c[1] - shoulder[1]), -0.6 + 1.2 * style["elbow_height"]]
            preferred[9:12] = [0.6, 0.0, 0.0]
            weights = np.array([2, 2, 2, 5, 5, 5, 0.3, 0.3, 0.3, 0.5, 0.5, 5, 1, 1, 1.0])
            theta_c, err = ik.solve(c, preferred, weights, home_neck)
            if err < 1e-5:
                break
        else:  # pragma: no cover - the sampling box lies within reach
            raise RuntimeError("could not find a reachable catch point")

        flight_frames = int(rng.integers(22, 32))  # 0.88 - 1.24 s
        flight = flight_frames / FPS
        pre = int(rng.integers(3, 7))
        release = c + np.array([rng.uniform(-0.6, 0.4), rng.uniform(0.1, 0.5), 4.0 - c[2]])
        v0 = (c - release - 0.5 * GRAVITY * flight ** 2) / flight
        v_catch = v0 + GRAVITY * flight
        direction = v_catch / np.linalg.norm(v_catch)
        theta_f, _ = ik.solve(c + style["give"] * direction, theta_c, weights * 0 + 1.0, home_neck)

        give_frames = int(rng.integers(6, 10))
        hold = int(rng.integers(4, 8))
        catch = pre + flight_frames
        T = catch + give_frames + hold + 1
        t = (np.arange(T) - pre) / FPS  # seconds since release
        reach_start = style["reaction"]
        reach_end = flight - style["arrive_early"]
        s = _min_jerk((t - reach_start) / (reach_end - reach_start))
        theta = home_theta + s[:, None] * (theta_c - home_theta)
        after = np.arange(T) >= catch
        g = _min_jerk((np.arange(T) - catch) / give_frames)
        theta[after] = theta_c + g[after, None] * (theta_f - theta_c)

        # Ball: ballistic until the catch, then in the hand.
        ball = np.empty((T, 3))
        tf = np.clip(t, 0, None)
        ball[:] = release + v0 * tf[:, None] + 0.5 * GRAVITY * tf[:, None] ** 2
        ball[t < 0] = release

        # Head: after reacting, turns toward the ball with a lag.
        neck = np.tile(home_neck, (T, 1))
        for k in range(1, T):
            target = home_neck
            if t[k] >= style["reaction"] * 0.6:
                target = _neck_toward(skeleton, ik.pose(theta[k], neck[k - 1]), ball[k])
            neck[k] = neck[k - 1] + 0.35 * (target - neck[k - 1])
        angles_t = {n: theta[:, 3 * i:3 * i + 3] for i, n in enumerate(ARM)}
        angles_t["neck"] = neck
        Yt = angles_to_pose(_root_shift(angles_t["torso"]), angles_t)
        hand = skeleton.effector_positions(Yt, "right_hand")
        later = np.arange(T) > catch  # the catch frame keeps the ballistic position
        ball[later] = hand[later]

        poses.append(Yt)
        balls.append(ball)
        angle_rows.append(np.hstack([theta, neck]))
        trials.append((start, start + T))
        catch_frames.append(start + catch)
        styles.append(dict(style, flight=flight, catch_point=c))
        start += T

    Y = np.vstack(poses)
    rows = np.vstack(angle_rows)
    angles = {n: rows[:, 3 * i:3 * i + 3] for i, n in enumerate(ARM)}
    angles["neck"] = rows[:, 15:18]
    data = PoseData(Y=Y, skeleton=skeleton, fps=FPS, trials=trials, rig="synthetic_catch",
                    sources=[f"synthetic_catches(seed={seed}) trial {i}" for i in range(n_trials)])
    return CatchDataset(poses=data, trials=trials, ball=np.vstack(balls), catch_frames=catch_frames,
                        angles=angles, home_pose=home_pose, styles=styles)
