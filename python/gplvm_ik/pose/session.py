"""What one posing connection knows and does, without any web library: the
handles' targets and pins, the IK stream that solves them, the keyframes and
their solved path. ``gplvm_ik.pose.server`` carries its messages.

Every message is a JSON object with a ``type`` (see ``PoseSession.handle``);
a malformed one raises ``MessageError`` and changes nothing. Goal changes
are only recorded when they arrive; ``take`` then hands the latest goals to
one solve, so drags that come faster than the solver are coalesced: only
the latest target of each handle is solved, and nothing queues up.
"""

from __future__ import annotations

import json
import math
import pathlib
import tempfile
import threading
import time
from collections import OrderedDict
from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional, Sequence, Set, Tuple

import numpy as np

from gplvm_ik import plots, rotations
from gplvm_ik.bvh import write_bvh
from gplvm_ik.ik import IKSolver, IKStream
from gplvm_ik.model import ScaledGPLVM
from gplvm_ik.skeleton import Skeleton
from gplvm_ik.units import infer_mm_per_unit

MAX_MESSAGE_CHARS = 64 * 1024
MAX_KEYFRAMES = 64
MAX_PATH_SECONDS = 60.0
MAX_SEQ = 2 ** 53  # integers a browser's JSON keeps exactly
MAX_SOLVERS = 32  # solvers kept per server (goal sets x blend weights)


class MessageError(ValueError):
    """A message that is not valid; the connection goes on."""


def _number(value, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise MessageError(f"{what} must be a number; got {type(value).__name__}")
    out = float(value)
    if not math.isfinite(out):
        raise MessageError(f"{what} must be finite")
    return out


def _vector(value, n: int, what: str) -> np.ndarray:
    if not isinstance(value, list) or len(value) != n:
        raise MessageError(f"{what} must be a list of {n} numbers")
    return np.array([_number(v, what) for v in value])


def _reject_constant(name):
    raise MessageError(f"{name} is not a number JSON allows")


def floats(a) -> list:
    """A numpy array as nested lists of Python floats (JSON writes them at
    full precision: they read back as the same doubles)."""
    return np.asarray(a, float).tolist()


@dataclass
class Keyframe:
    time: float
    targets: Dict[str, np.ndarray]
    orientations: Dict[str, np.ndarray]

    def message(self) -> dict:
        """The keyframe as the page receives it: its time, targets and orientations as lists."""
        return {"time": self.time, "targets": {k: floats(v) for k, v in self.targets.items()},
                "orientations": {k: floats(v) for k, v in self.orientations.items()}}


@dataclass
class Plan:
    """One solve's input: the goals as they were when it was taken."""
    kind: str                                   # "pose" or "path"
    seq: int = -1
    effectors: Tuple[str, ...] = ()
    targets: Optional[np.ndarray] = None        # [E, 3]
    orientations: Dict[str, np.ndarray] = field(default_factory=dict)
    keyframes: List[Keyframe] = field(default_factory=list)
    blend: Optional[float] = None               # the second model's weight s (None: one model)


class PoseModel:
    """What every connection shares: the model (or two to blend), the
    skeleton, IKSolvers per set of goal effectors and blend weight (built on
    first use and kept, the most recently used ``MAX_SOLVERS`` of them;
    solvers are read-only, each stream has its own workspace), and the
    page's fixed data. ``planted`` effectors (feet) start every connection,
    and every return home, pinned where the home pose has them, so they stay
    while the other handles move (dragging one moves its pin).

    ``model`` a fitted ScaledGPLVM, or two of the same rig and joints
    ``[model_a, model_b]`` to blend (style blending, as
    ``IKSolver([model_a, model_b], ..., blend=s)``): ``blend`` is then the
    second model's weight s in [0, 1] each connection starts at (its page's
    slider moves it), and ``names`` the two models' labels there (default:
    their file names are not known here, "model A" and "model B")."""

    def __init__(self, model, skeleton: Skeleton, *, blend: Optional[float] = None,
                 names: Optional[Sequence[str]] = None, max_ms: Optional[float] = None,
                 fps: float = 25.0, restarts: int = 2, planted: Sequence[str] = (),
                 bounds: Optional[dict] = None):
        models = list(model) if isinstance(model, (list, tuple)) else [model]
        if len(models) not in (1, 2):
            raise ValueError(f"the posing page takes one model, or two to blend; got {len(models)}")
        for i, m in enumerate(models):
            what = "the model" if len(models) == 1 else f"model {'AB'[i]}"
            if not m.is_fitted:
                raise ValueError(f"{what} is not fitted")
            if m.Y.shape[1] != skeleton.feature_dim:
                raise ValueError(f"{what}'s poses have D = {m.Y.shape[1]} entries, the skeleton's "
                                 f"{skeleton.feature_dim}: they were not made together")
        if len(models) == 2:
            blend = 0.5 if blend is None else _blend_weight(blend, ValueError)
            self.names: Tuple[str, ...] = tuple(str(n) for n in (names or ("model A", "model B")))
            if len(self.names) != 2:
                raise ValueError(f"names must name the two models; got {len(self.names)}")
        elif blend is not None:
            raise ValueError("a blend weight needs two models to blend: PoseModel([model_a, model_b], ..., blend=s)")
        else:
            self.names = (str(names[0]),) if names else ("model",)
        if not skeleton.effectors:
            raise ValueError("the skeleton has no effectors to drag")
        self.models: List[ScaledGPLVM] = models
        self.model = models[0]
        self.blend: Optional[float] = blend  # each connection's first s (None: one model, no blend)
        self.skeleton = skeleton
        self.max_ms, self.fps, self.restarts = max_ms, float(fps), int(restarts)
        self.bound_options = dict(bounds or {})  # IKSolver's bound keywords (gplvm_ik.bounds; none: free, no limits)
        self.effectors: List[str] = list(skeleton.effectors)
        self.planted: Tuple[str, ...] = tuple(str(e) for e in planted)
        stray = [e for e in self.planted if e not in self.effectors]
        if stray:
            raise ValueError(f"cannot plant {', '.join(stray)}: the skeleton's effectors are "
                             f"{', '.join(self.effectors)}")
        self._solvers: "OrderedDict[Tuple[Tuple[str, ...], Optional[float]], IKSolver]" = OrderedDict()
        self._lock = threading.Lock()
        self.home_x, self.home_y = self.home(blend)
        self.mm_per_unit = infer_mm_per_unit(skeleton)[0]
        # The scene's extent: the (first) home pose's joints, so the camera
        # stays put while the figure moves (and the blend changes).
        P = skeleton.joint_positions(self.home_y)
        self.size = float(np.ptp(P, axis=0).max()) or 1.0
        self.centre = 0.5 * (P.min(0) + P.max(0))
        lo, hi = P.min(0), P.max(0)
        self.bounds = [[a, b, c] for a in (lo[0], hi[0]) for b in (lo[1], hi[1]) for c in (lo[2], hi[2])]
        self.train_sigma2 = [np.asarray(m.predict(m.X)[1]) for m in models]
        self._init: Optional[dict] = None

    def solver(self, effectors: Tuple[str, ...], blend: Optional[float] = None) -> IKSolver:
        """The IKSolver for these goal effectors (and, with two models, the
        second one's weight ``blend``), made once and shared by the connections."""
        weight = None
        if len(self.models) == 2:
            weight = self.blend if blend is None else blend
            assert weight is not None  # two models: the PoseModel's own s is set
            weight = float(weight)
        key = (tuple(effectors), weight)
        with self._lock:
            s = self._solvers.get(key)
            if s is None:
                model = self.model if key[1] is None else self.models
                s = IKSolver(model, self.skeleton, key[0], blend=key[1], max_ms=self.max_ms, restarts=self.restarts,
                             **self.bound_options)
                self._solvers[key] = s
                while len(self._solvers) > MAX_SOLVERS:  # a slider's every stop makes one
                    self._solvers.popitem(last=False)
            else:
                self._solvers.move_to_end(key)
            return s

    def home(self, blend: Optional[float] = None) -> Tuple[np.ndarray, np.ndarray]:
        """The home pose (x, y) at the blend weight ``blend`` (one model: its home)."""
        x, y = self.solver(tuple(self.effectors[:1]), blend).start()
        return np.array(x, float), np.array(y, float)

    def view(self, solver: IKSolver, x) -> Tuple[int, np.ndarray]:
        """(which model's latent plane the page shows, x's part in it) for
        ``solver``'s answer x: the model of the larger weight (the first at
        s = 0.5), whose part of x a blend always has; one model: (0, x)."""
        if len(self.models) == 1:
            return 0, np.asarray(x, float)
        i = 0 if solver.blend[0] >= solver.blend[1] else 1
        part = solver.latent_parts(x)[i]
        assert part is not None  # a weight >= 0.5 is never left out
        return i, part

    def describe(self, y) -> dict:
        """A pose's joints [J, 3] and each effector's position and orientation."""
        return {"joints": floats(self.skeleton.joint_positions(y)),
                "effector_positions": {e: floats(self.skeleton.effector_positions(y, e)) for e in self.effectors},
                "effector_orientations": {e: floats(self.skeleton.effector_orientations(y, e))
                                          for e in self.effectors}}

    def sigma2(self, x, model: int = 0) -> float:
        """A model's predictive variance sigma^2(x) at a latent point x [q] of its own."""
        return float(self.models[model].predict(np.asarray(x, float)[None, :])[1][0])

    def _latent(self, i: int) -> dict:
        """Model i's latent figure for the page: its variance grid and training points."""
        model, train = self.models[i], self.train_sigma2[i]
        gx, gy, var = plots.latent_grid(model, 72)
        return {"x0": float(gx[0, 0]), "x1": float(gx[0, -1]), "y0": float(gy[0, 0]),
                "y1": float(gy[-1, 0]), "n": int(gx.shape[0]),
                "log_precision": np.round(-np.log(var), 4).tolist(),
                "points": np.round(plots.latent_plane(model.X), 5).tolist(),
                "sigma2_train": {"min": float(train.min()), "median": float(np.median(train)),
                                 "max": float(train.max())}}

    def init_message(self) -> dict:
        """The page's first message: the skeleton, the handles, the home pose,
        the latent figure's data (its variance grid, the training points) and,
        with two models, ``blend``: their names, the first s and each one's
        latent figure and size (the page then shows the blend slider)."""
        if self._init is None:
            about = [{"N": int(m.Y.shape[0]), "q": int(m.X.shape[1]), "dynamics": m.has_dynamics}
                     for m in self.models]
            latents = [self._latent(i) for i in range(len(self.models))]
            self._init = {
                "type": "init", "effectors": self.effectors, "planted": list(self.planted),
                "parents": [int(p) for p in self.skeleton.parents],
                "joint_names": self.skeleton.joint_names, "bounds": floats(self.bounds), "up": "y",
                "fps": self.fps, "mm_per_unit": self.mm_per_unit, "max_ms": self.max_ms,
                "latent": latents[0], "model": about[0],
                "blend": None if self.blend is None else {"s": self.blend, "names": list(self.names),
                                                          "latents": latents, "models": about},
            }
        return dict(self._init)


def _blend_weight(value, error=MessageError) -> float:
    """The second model's blend weight s: a finite number in [0, 1] (else ``error``)."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise error(f"s must be a number; got {type(value).__name__}")
    s = float(value)
    if not math.isfinite(s):
        raise error("s must be finite")
    if not 0.0 <= s <= 1.0:
        raise error(f"s must be in [0, 1] (the second model's weight); got {s:g}")
    return s


class PoseSession:
    """One connection: its handles, its IK stream, its keyframes and, with
    two models, its blend weight ``blend`` (the page's slider)."""

    def __init__(self, shared: PoseModel, token: str = ""):
        self.shared = shared
        self.token = token
        self.blend: Optional[float] = shared.blend
        self.targets: Dict[str, np.ndarray] = {}
        self.pinned: Set[str] = set()
        self.dragging: Optional[str] = None
        self.orientations: Dict[str, np.ndarray] = {}
        self.seq = -1
        self.dirty = True  # the first answer: the home pose
        self.path_wanted = False
        self.path_blend: Optional[float] = self.blend
        self.keyframes: List[Keyframe] = []
        self.x, self.y = shared.home_x.copy(), shared.home_y.copy()
        # x split per model (None: a model of weight 0, with no part of x),
        # so that a stream of another blend starts from the same latent points.
        self.x_parts: List[Optional[np.ndarray]] = shared.solver(tuple(shared.effectors[:1])).latent_parts(self.x)
        self._plant()
        self.stream: Optional[IKStream] = None
        self.stream_key: Optional[Tuple[Tuple[str, ...], Optional[float]]] = None
        self.path: Optional[dict] = None
        self.bvh: Optional[bytes] = None

    # -- messages -------------------------------------------------------------
    def handle(self, text) -> List[dict]:
        """Apply one message (JSON text); returns the immediate replies (the
        solves come from ``take``/``run``). Raises MessageError for a bad one."""
        if not isinstance(text, str):
            raise MessageError("messages must be JSON text")
        if len(text) > MAX_MESSAGE_CHARS:
            raise MessageError(f"message too long ({len(text)} characters; at most {MAX_MESSAGE_CHARS})")
        try:
            msg = json.loads(text, parse_constant=_reject_constant)
        except MessageError:
            raise
        except (ValueError, RecursionError) as exc:
            raise MessageError(f"not JSON: {str(exc).splitlines()[0][:200]}") from None
        if not isinstance(msg, dict):
            raise MessageError("a message must be a JSON object")
        kind = msg.get("type")
        if not isinstance(kind, str) or kind not in _HANDLERS:
            raise MessageError(f"unknown message type {str(kind)[:40]!r}; one of: {', '.join(sorted(_HANDLERS))}")
        fields, handler = _HANDLERS[kind]
        unknown = set(msg) - set(fields) - {"type", "seq"}
        if unknown:
            raise MessageError(f"'{kind}' takes no field {sorted(unknown)[0][:40]!r}")
        seq = msg.get("seq")
        if seq is not None and (isinstance(seq, bool) or not isinstance(seq, int) or not 0 <= seq < MAX_SEQ):
            raise MessageError(f"seq must be a whole number from 0 to 2^53; got {str(seq)[:40]}")
        for name, required in fields.items():
            if required and name not in msg:
                raise MessageError(f"'{kind}' needs '{name}'")
        replies = handler(self, msg)
        if seq is not None:
            self.seq = max(self.seq, seq)
        return replies

    def _effector(self, msg) -> str:
        name = msg.get("effector")
        if not isinstance(name, str) or name not in self.shared.effectors:
            raise MessageError(f"unknown effector {str(name)[:40]!r}; this skeleton has: "
                               f"{', '.join(self.shared.effectors)}")
        return name

    def _target(self, value) -> np.ndarray:
        t = _vector(value, 3, "target")
        if np.linalg.norm(t - self.shared.centre) > 100 * self.shared.size:
            raise MessageError("target is more than 100 body sizes from the character")
        return t

    def _drag(self, msg) -> List[dict]:
        name, target = self._effector(msg), self._target(msg["target"])
        self.targets[name] = target
        self.dragging = name
        self.dirty = True
        return []

    def _release(self, msg) -> List[dict]:
        name = self._effector(msg)
        if self.dragging == name:
            self.dragging = None
            self.dirty = True
        return []

    def _pin(self, msg) -> List[dict]:
        name, pinned = self._effector(msg), msg["pinned"]
        if not isinstance(pinned, bool):
            raise MessageError("pinned must be true or false")
        if pinned:
            target = self._target(msg["target"]) if "target" in msg else self.targets.get(name)
            if target is None:  # where the effector is now
                target = np.asarray(self.shared.skeleton.effector_positions(self.y, name), float)
            self.targets[name] = target
            self.pinned.add(name)
        else:
            if "target" in msg:
                raise MessageError("unpinning takes no target")
            self.pinned.discard(name)
            self.orientations.pop(name, None)
            if self.dragging != name:
                self.targets.pop(name, None)
        self.dirty = True
        return []

    def _orient(self, msg) -> List[dict]:
        name, value = self._effector(msg), msg["orientation"]
        if value is None:
            self.orientations.pop(name, None)
        else:
            q = _vector(value, 4, "orientation")
            norm = float(np.linalg.norm(q))
            if not 0.5 <= norm <= 2.0:
                raise MessageError(f"orientation must be a quaternion (w, x, y, z) of length about 1; got {norm:.3g}")
            self.orientations[name] = q / norm
        self.dirty = True
        return []

    def _home(self, msg) -> List[dict]:
        self.targets.clear()
        self.pinned.clear()
        self.orientations.clear()
        self.dragging = None
        self.dirty = True
        self._plant()
        return []

    def _plant(self) -> None:
        """Pin the planted effectors where the home pose (at the current blend) has them."""
        home_y = self.shared.home(self.blend)[1] if self.shared.planted else None
        for name in self.shared.planted:
            self.targets[name] = np.asarray(self.shared.skeleton.effector_positions(home_y, name), float)
            self.pinned.add(name)

    def _blend(self, msg) -> List[dict]:
        if self.blend is None:
            raise MessageError("this page has one model: there is nothing to blend (gplvm-ik pose --blend-model "
                               "B.gplvm serves two)")
        self.blend = _blend_weight(msg["s"])
        self.dirty = True  # the current goals, solved again under the new blend
        return []

    def _keyframe(self, msg) -> List[dict]:
        t = _number(msg["time"], "time")
        if not 0 <= t <= MAX_PATH_SECONDS:
            raise MessageError(f"time must be from 0 to {MAX_PATH_SECONDS:g} s")
        if not self.pinned:
            raise MessageError("pin at least one handle before storing a keyframe")
        names = sorted(self.pinned)
        if self.keyframes and sorted(self.keyframes[0].targets) != names:
            raise MessageError(f"every keyframe needs the same pinned handles: the others have "
                               f"{', '.join(sorted(self.keyframes[0].targets))}; now pinned: {', '.join(names)}")
        oriented = sorted(n for n in self.orientations if n in self.pinned)
        if self.keyframes and sorted(self.keyframes[0].orientations) != oriented:
            raise MessageError("every keyframe needs the same orientation goals")
        kept = [k for k in self.keyframes if k.time != t]
        if len(kept) >= MAX_KEYFRAMES:
            raise MessageError(f"at most {MAX_KEYFRAMES} keyframes")
        kept.append(Keyframe(t, {n: self.targets[n].copy() for n in names},
                             {n: self.orientations[n].copy() for n in oriented}))
        self.keyframes = sorted(kept, key=lambda k: k.time)
        return [self.keyframes_message()]

    def _keyframe_delete(self, msg) -> List[dict]:
        i = msg["index"]
        if isinstance(i, bool) or not isinstance(i, int) or not 0 <= i < len(self.keyframes):
            raise MessageError(f"index must name one of the {len(self.keyframes)} keyframes")
        del self.keyframes[i]
        return [self.keyframes_message()]

    def _keyframes_clear(self, msg) -> List[dict]:
        self.keyframes = []
        return [self.keyframes_message()]

    def _path(self, msg) -> List[dict]:
        if len(self.keyframes) < 2:
            raise MessageError("a path needs at least two keyframes")
        self.path_wanted = True
        self.path_blend = self.blend  # solved at the s of the page when it asked, whatever comes next
        return []

    def _export(self, msg) -> List[dict]:
        if self.bvh is None:
            raise MessageError("solve a path first (it is what the BVH holds)")
        return [{"type": "export", "url": f"/export/{self.token}.bvh", "frames": len(self.path["times"])
                 if self.path else 0}]

    def keyframes_message(self) -> dict:
        """The page's message listing every keyframe of the session."""
        return {"type": "keyframes", "keyframes": [k.message() for k in self.keyframes]}

    # -- solving --------------------------------------------------------------
    def goal_effectors(self) -> Tuple[str, ...]:
        """The effectors with goals now (pinned or dragged), in the skeleton's order."""
        active = set(self.pinned) | ({self.dragging} if self.dragging else set())
        return tuple(e for e in self.shared.effectors if e in active)

    def take(self) -> Optional[Plan]:
        """The next solve, with the goals as they are now (None: nothing to do)."""
        if self.path_wanted:
            self.path_wanted = False
            return Plan("path", seq=self.seq, keyframes=list(self.keyframes), blend=self.path_blend)
        if not self.dirty:
            return None
        self.dirty = False
        names = self.goal_effectors()
        targets = np.array([self.targets[n] for n in names]).reshape(len(names), 3)
        orient = {n: self.orientations[n] for n in names if n in self.orientations}
        return Plan("pose", seq=self.seq, effectors=names, targets=targets, orientations=orient, blend=self.blend)

    def run(self, plan: Plan) -> dict:
        """Solve a plan (in a worker thread: it touches only the stream and
        the current pose) and return the reply."""
        if plan.kind == "path":
            return self._solve_path(plan)
        return self._solve_pose(plan)

    def _solve_pose(self, plan: Plan) -> dict:
        shared = self.shared
        start = None
        t0 = time.perf_counter()
        if not plan.effectors:  # nothing pinned, nothing dragged: the home pose
            self.stream, self.stream_key = None, None
            solver = shared.solver(tuple(shared.effectors[:1]), plan.blend)
            self.x, self.y = shared.home(plan.blend)
            result: Dict[str, Any] = {"status": "home", "error": 0.0, "orientation_error": 0.0, "iterations": 0}
        else:
            key = (plan.effectors, plan.blend)
            if key != self.stream_key or self.stream is None:
                # Other goals or another blend: that solver's stream, from the pose shown now.
                solver = shared.solver(plan.effectors, plan.blend)
                x0 = self._carried(solver)
                self.stream = solver.stream(x0, self.y)
                self.stream_key = key
                start = {"x": floats(x0), "y": floats(self.y)}
            solver = self.stream.solver
            r = self.stream.step(plan.targets, orientation=plan.orientations or None)
            self.x, self.y = r.x, r.y
            result = {"status": r.status, "error": r.error, "orientation_error": r.orientation_error,
                      "iterations": r.iterations}
        self.x_parts = solver.latent_parts(self.x)
        view, view_x = shared.view(solver, self.x)
        ms = (time.perf_counter() - t0) * 1e3
        reply = {"type": "pose", "seq": plan.seq,
                 "solved": {"effectors": list(plan.effectors), "targets": floats(plan.targets),
                            "orientations": {k: floats(v) for k, v in plan.orientations.items()}},
                 "start": start, "x": floats(self.x), "y": floats(self.y), "blend": plan.blend,
                 "view": view, "view_x": floats(view_x), "sigma2": shared.sigma2(view_x, view),
                 "error_mm": result["error"] * shared.mm_per_unit, "ms": ms, **result,
                 **shared.describe(self.y)}
        return reply

    def _carried(self, solver: IKSolver) -> np.ndarray:
        """The current latent point in ``solver``'s layout: each model's part
        of x as it is now, and the solver's home part for a model that had
        none (its weight was 0)."""
        home = solver.latent_parts(solver.home)
        parts = [now if now is not None else h for now, h in zip(self.x_parts, home) if h is not None]
        return np.concatenate(parts) if parts else np.zeros(0)

    def _solve_path(self, plan: Plan) -> dict:
        shared = self.shared
        keys = plan.keyframes
        names = tuple(e for e in shared.effectors if e in keys[0].targets)
        times, targets, orientations = path_goals(keys, names, shared.fps)
        solver = shared.solver(names, plan.blend)
        result = solver.solve_trajectory(targets, orientations=orientations or None)
        views = [shared.view(solver, x) for x in result.X]
        view = views[0][0] if views else 0
        view_x = np.array([v for _, v in views])
        sigma2 = shared.models[view].predict(view_x)[1]
        joints = shared.skeleton.joint_positions(result.Y)
        digits = max(3, int(6 - np.floor(np.log10(shared.size))))
        with tempfile.TemporaryDirectory() as tmp:
            path = pathlib.Path(tmp) / "path.bvh"
            write_bvh(path, shared.skeleton, result.Y, 1.0 / shared.fps)
            self.bvh = path.read_bytes()
        self.path = {"type": "path", "seq": plan.seq, "effectors": list(names), "times": floats(times),
                     "targets": floats(targets), "x": floats(result.X), "y": floats(result.Y),
                     "blend": plan.blend, "view": view, "view_x": floats(view_x),
                     "sigma2": floats(sigma2), "errors_mm": floats(result.errors * shared.mm_per_unit),
                     "statuses": list(result.statuses), "joints": np.round(joints, digits).tolist(),
                     "ms": floats(result.ms_per_frame)}
        return self.path


def path_goals(keyframes: List[Keyframe], names: Tuple[str, ...], fps: float):
    """The in-between goals of keyframes (sorted by time, the same handles
    each): frame times [T] at ``fps`` from the first keyframe to the last
    (the last frame at the last keyframe), targets [T, E, 3] linearly
    interpolated, and orientation goals (name -> [T, 4], slerped)."""
    t_key = np.array([k.time for k in keyframes])
    frames = int(math.ceil((t_key[-1] - t_key[0]) * fps - 1e-9)) + 1
    times = np.minimum(t_key[0] + np.arange(frames) / fps, t_key[-1])
    targets = np.stack([np.column_stack([np.interp(times, t_key, [k.targets[n][c] for k in keyframes])
                                         for c in range(3)]) for n in names], axis=1)
    orientations = {}
    for n in keyframes[0].orientations:
        seg = np.clip(np.searchsorted(t_key, times, side="right") - 1, 0, len(t_key) - 2)
        span = t_key[seg + 1] - t_key[seg]
        s = np.where(span > 0, (times - t_key[seg]) / np.where(span > 0, span, 1), 0.0)
        q0 = np.array([keyframes[i].orientations[n] for i in seg])
        q1 = np.array([keyframes[i + 1].orientations[n] for i in seg])
        orientations[n] = rotations.slerp(q0, q1, s)
    return times, targets, orientations


_HANDLERS = {
    # type: ({field: required}, handler)
    "drag": ({"effector": True, "target": True}, PoseSession._drag),
    "release": ({"effector": True}, PoseSession._release),
    "pin": ({"effector": True, "pinned": True, "target": False}, PoseSession._pin),
    "orient": ({"effector": True, "orientation": True}, PoseSession._orient),
    "home": ({}, PoseSession._home),
    "keyframe": ({"time": True}, PoseSession._keyframe),
    "keyframe_delete": ({"index": True}, PoseSession._keyframe_delete),
    "keyframes_clear": ({}, PoseSession._keyframes_clear),
    "path": ({}, PoseSession._path),
    "export": ({}, PoseSession._export),
    "blend": ({"s": True}, PoseSession._blend),
}


def encode(reply: dict) -> str:
    """A reply as JSON text (full-precision floats; never NaN)."""
    return json.dumps(reply, separators=(",", ":"), allow_nan=False)


__all__ = ["MessageError", "PoseModel", "PoseSession", "Plan", "Keyframe", "path_goals", "encode", "floats",
           "MAX_MESSAGE_CHARS"]
