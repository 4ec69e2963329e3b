"""The goals of an IK path: the effectors whose positions are targets,
those of them whose world orientation is a goal too, the effectors planted
where they stand (feet that stay while the hands reach), and their values
along recorded poses (the true path a method is judged on)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Dict, Optional, Tuple

import numpy as np

if TYPE_CHECKING:
    from gplvm_ik.mocap import PoseData
    from gplvm_ik.skeleton import Skeleton

#: The places planted effectors may stay at (``Goals.plant_from``). With
#: ``"first"`` they stay where the path's first frame has them, all along;
#: with ``"source"``, where the source motion has them in each frame.
PLANT_FROM = ("first", "source")


@dataclass(frozen=True)
class Goals:
    """The goals of a path: the effectors whose positions are targets, and
    those of them whose world orientation is a goal too (a headset's
    rotation, an observed joint's rotation); ``planted`` effectors (feet)
    whose targets are where they stand: where the first frame has them
    (``plant_from="first"``), or where the source motion has them in each
    frame (``"source"``). A planted effector is a hard position goal like
    the others, so every solver that takes several effectors keeps it: the
    solvers take ``solved_effectors`` and ``targets``. ValueError for no
    effector, an effector named twice (or both a goal and planted), an
    orientation goal without its effector, or another ``plant_from``."""
    effectors: Tuple[str, ...] = ("right_hand",)
    oriented: Tuple[str, ...] = ()
    planted: Tuple[str, ...] = ()
    plant_from: str = "first"

    def __post_init__(self):
        if not self.effectors:
            raise ValueError("at least one effector is needed")
        if len(set(self.effectors)) != len(self.effectors):
            raise ValueError(f"an effector is named twice in {', '.join(self.effectors)}")
        stray = [n for n in self.oriented if n not in self.effectors]
        if stray:
            raise ValueError("orientation goals need their effector among the effectors "
                             f"({', '.join(self.effectors)}); not among them: {', '.join(stray)}")
        if len(set(self.planted)) != len(self.planted):
            raise ValueError(f"an effector is planted twice in {', '.join(self.planted)}")
        both = [n for n in self.planted if n in self.effectors]
        if both:
            raise ValueError(f"{', '.join(both)} is both a goal with targets and planted: plant it or give it "
                             "targets, not both")
        if self.plant_from not in PLANT_FROM:
            raise ValueError(f"plant_from must be {' or '.join(map(repr, PLANT_FROM))}; got {self.plant_from!r}")

    @classmethod
    def parse(cls, effectors: Optional[str], orientation: Optional[str] = None, plant: Optional[str] = None,
              plant_from: Optional[str] = None) -> "Goals":
        """From comma lists of names, as ``--effectors a,b,c`` (default
        right_hand), ``--orientation a`` and ``--plant left_foot,right_foot``
        give them, and ``--plant-from`` (first, the default, or source)."""
        def names(text):
            out = tuple(n.strip() for n in text.split(",")) if text else ()
            if any(not n for n in out):
                raise ValueError(f"empty effector name in '{text}'")
            return out
        if plant_from is not None and not plant:
            raise ValueError("plant_from (--plant-from) says where planted effectors stay: it needs planted "
                             "effectors (--plant)")
        return cls(names(effectors) or ("right_hand",), names(orientation), names(plant), plant_from or "first")

    @property
    def solved_effectors(self) -> Tuple[str, ...]:
        """Every effector a solver of these goals holds to a target, in the
        order of ``targets``' goals: the effectors, then the planted ones."""
        return self.effectors + self.planted

    @property
    def label(self) -> str:
        """A short name of the goals, e.g. ``right_hand+head +head orientation +planted left_foot+right_foot``."""
        return "+".join(self.effectors) + "".join(f" +{n} orientation" for n in self.oriented) + \
            (f" +planted {'+'.join(self.planted)}" + (" (source)" if self.plant_from == "source" else "")
             if self.planted else "")

    @property
    def columns(self) -> Tuple[str, ...]:
        """The columns of a table of these goals, in order (``gplvm-ik solve
        --targets`` reads them by these names or in this order): ``E_x, E_y,
        E_z`` per effector E, then ``E_qw, E_qx, E_qy, E_qz`` (a unit
        quaternion) per orientation goal. Planted effectors have none: their
        targets come from where they stand."""
        return tuple(f"{e}_{c}" for e in self.effectors for c in "xyz") + \
            tuple(f"{e}_q{c}" for e in self.oriented for c in "wxyz")

    def targets(self, data: PoseData) -> np.ndarray:
        """Every goal's positions along ``data``'s poses [T, E + P, 3] (file
        units, ``solved_effectors``' order): the effectors' path, then the
        planted effectors' ``plant_targets``."""
        path = np.stack([data.skeleton.effector_positions(data.Y, e) for e in self.effectors], axis=1)
        return self.with_plant(path, self.plant_targets(data)) if self.planted else path

    def plant_targets(self, data: PoseData) -> np.ndarray:
        """The planted effectors' targets along ``data``'s poses [T, P, 3]:
        their positions in its first frame, in every frame (``plant_from=
        "first"``), or in each frame (``"source"``)."""
        if self.plant_from == "source":
            return np.stack([data.skeleton.effector_positions(data.Y, e) for e in self.planted], axis=1)
        at = self.plant_at(data.skeleton, data.Y[0])
        return np.broadcast_to(at, (len(data.Y),) + at.shape).copy()

    def plant_at(self, skeleton: Skeleton, pose) -> np.ndarray:
        """Where the planted effectors stand in one pose [D]: [P, 3] (file
        units), the plant of a path whose first frame that pose is."""
        pose = np.asarray(pose, float)
        if pose.ndim != 1:
            raise ValueError(f"pose must be one pose [D]; got shape {pose.shape}")
        return np.stack([skeleton.effector_positions(pose, e) for e in self.planted])

    def with_plant(self, targets, at) -> np.ndarray:
        """The effectors' ``targets`` [T, E, 3] (or [T, 3] for one) joined by
        the planted effectors' [T, E + P, 3]: ``at`` [P, 3] (the same
        place in every frame, e.g. ``plant_at`` of the first frame's pose)
        or [T, P, 3] (a place per frame)."""
        t = np.asarray(targets, float)
        if t.ndim == 2 and len(self.effectors) == 1 and t.shape[1] == 3:
            t = t[:, None, :]
        E, P = len(self.effectors), len(self.planted)
        if t.ndim != 3 or t.shape[1:] != (E, 3):
            raise ValueError(f"targets must be [T, {E}, 3] for the effectors {', '.join(self.effectors)}; got "
                             f"shape {np.shape(targets)}")
        a = np.asarray(at, float)
        if a.shape == (P, 3):
            a = np.broadcast_to(a, (len(t), P, 3))
        if a.shape != (len(t), P, 3):
            raise ValueError(f"the plant must be [{P}, 3] or [{len(t)}, {P}, 3] for the planted effectors "
                             f"{', '.join(self.planted)}; got shape {np.shape(at)}")
        if not np.all(np.isfinite(a)):
            raise ValueError("the plant must be finite")
        return np.concatenate([t, a], axis=1)

    def orientations(self, data: PoseData) -> Optional[Dict[str, np.ndarray]]:
        """The oriented effectors' world orientations along ``data``'s poses, name -> [T, 4]; None without any."""
        if not self.oriented:
            return None
        return {e: data.skeleton.effector_orientations(data.Y, e) for e in self.oriented}
