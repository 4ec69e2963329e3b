"""The goals of an IK path: the effectors whose positions are targets and
those of them whose world orientation is a goal too, and their values along
recorded poses (the true path a method is judged on)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Dict, Optional, Tuple

import numpy as np

if TYPE_CHECKING:
    from gplvm_ik.mocap import PoseData


@dataclass(frozen=True)
class Goals:
    """The goals of a path: the effectors whose positions are targets, and
    those of them whose world orientation is a goal too (a headset's
    rotation, an observed joint's rotation). ValueError for no effector, an
    effector named twice, or an orientation goal without its effector."""
    effectors: Tuple[str, ...] = ("right_hand",)
    oriented: Tuple[str, ...] = ()

    def __post_init__(self):
        if not self.effectors:
            raise ValueError("at least one effector is needed")
        if len(set(self.effectors)) != len(self.effectors):
            raise ValueError(f"an effector is named twice in {', '.join(self.effectors)}")
        stray = [n for n in self.oriented if n not in self.effectors]
        if stray:
            raise ValueError("orientation goals need their effector among the effectors "
                             f"({', '.join(self.effectors)}); not among them: {', '.join(stray)}")

    @classmethod
    def parse(cls, effectors: Optional[str], orientation: Optional[str] = None) -> "Goals":
        """From comma lists of names, as ``--effectors a,b,c`` (default
        right_hand) and ``--orientation a`` give them."""
        def names(text):
            out = tuple(n.strip() for n in text.split(",")) if text else ()
            if any(not n for n in out):
                raise ValueError(f"empty effector name in '{text}'")
            return out
        return cls(names(effectors) or ("right_hand",), names(orientation))

    @property
    def label(self) -> str:
        """A short name of the goals, e.g. ``right_hand+head +head orientation``."""
        return "+".join(self.effectors) + "".join(f" +{n} orientation" for n in self.oriented)

    @property
    def columns(self) -> Tuple[str, ...]:
        """The columns of a table of these goals, in order (``gplvm-ik solve
        --targets`` reads them by these names or in this order): ``E_x, E_y,
        E_z`` per effector E, then ``E_qw, E_qx, E_qy, E_qz`` (a unit
        quaternion) per orientation goal."""
        return tuple(f"{e}_{c}" for e in self.effectors for c in "xyz") + \
            tuple(f"{e}_q{c}" for e in self.oriented for c in "wxyz")

    def targets(self, data: PoseData) -> np.ndarray:
        """The effectors' positions along ``data``'s poses [T, E, 3] (file units)."""
        return np.stack([data.skeleton.effector_positions(data.Y, e) for e in self.effectors], axis=1)

    def orientations(self, data: PoseData) -> Optional[Dict[str, np.ndarray]]:
        """The oriented effectors' world orientations along ``data``'s poses, name -> [T, 4]; None without any."""
        if not self.oriented:
            return None
        return {e: data.skeleton.effector_orientations(data.Y, e) for e in self.oriented}
