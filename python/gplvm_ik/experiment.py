"""The command's inputs, as functions: BVH file specs (``path.bvh:START-END``)
read as poses, joint lists and the command's ``CommandError``. The library
pieces the command builds on moved to modules of their own and are
re-exported here for the command (cli.py) and the examples: ``Goals``
(gplvm_ik.goals), the methods and ``fit_model``/``solve_test``
(gplvm_ik.methods), ``test_metrics`` (gplvm_ik.evaluation),
``infer_mm_per_unit`` (gplvm_ik.units), and ``subsample``, ``home_pose``,
``check_same_layout`` (gplvm_ik.mocap)."""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from typing import Optional

from gplvm_ik import rigs
from gplvm_ik.evaluation import test_metrics  # noqa: F401 (re-exported for the command)
from gplvm_ik.goals import Goals  # noqa: F401
from gplvm_ik.methods import METHODS, MODEL_KINDS, TRAIN_KINDS, fit_model, solve_test  # noqa: F401
from gplvm_ik.mocap import PoseData, check_same_layout, home_pose, load_bvh, subsample  # noqa: F401
from gplvm_ik.units import ADULT_HEIGHT_MM, KNOWN_UNITS, infer_mm_per_unit  # noqa: F401


class CommandError(Exception):
    """A problem with the command line or its inputs: one line, exit 2."""


@dataclass
class FileSpec:
    """A BVH file and optionally a frame range of it: ``path``, ``start``,
    ``stop`` (frames at 25 Hz, stop exclusive; None for the whole file)."""
    path: str
    start: Optional[int] = None
    stop: Optional[int] = None

    @property
    def label(self) -> str:
        """The file's name, with ``:START-END`` for a range."""
        name = os.path.basename(self.path)
        return name if self.start is None else f"{name}:{self.start}-{self.stop}"


def parse_spec(text: str) -> FileSpec:
    """``path.bvh`` or ``path.bvh:START-END`` (frames at 25 Hz, END exclusive)."""
    m = re.match(r"^(.*\.bvh):(\d+)-(\d+)$", text, re.IGNORECASE)
    if m:
        start, stop = int(m.group(2)), int(m.group(3))
        if stop <= start:
            raise CommandError(f"bad frame range in '{text}': END must be greater than START")
        spec = FileSpec(m.group(1), start, stop)
    elif re.search(r":[^/\\]*$", text) and not os.path.exists(text):
        raise CommandError(f"bad frame range in '{text}': use path.bvh:START-END with whole numbers")
    else:
        spec = FileSpec(text)
    if not os.path.isfile(spec.path):
        raise CommandError(f"no such file: {spec.path}")
    return spec


def load_spec(spec: FileSpec, fps: float = 25.0, joints=None, effectors=None, velocities: bool = False) -> PoseData:
    """A file spec's poses (``Motion.to_features``: ``joints`` a preset or
    names, ``effectors`` the skeleton's effectors, default the common ones,
    ``velocities`` the velocity columns), cut to its range (CommandError for a
    range outside the file)."""
    data = load_bvh(spec.path).to_features(fps=fps, joints=joints, effectors=effectors, velocities=velocities)
    if spec.start is not None and spec.stop is not None:
        n = len(data.Y)
        if spec.start >= n or spec.stop > n:
            raise CommandError(f"frame range {spec.start}-{spec.stop} is outside {spec.path} "
                               f"({n} frames at {fps:g} Hz)")
        data.Y = data.Y[spec.start:spec.stop]
        data.trials = [(0, spec.stop - spec.start)]
    data.sources = [spec.label]
    return data


def parse_joints(text: Optional[str]):
    """``--joints``: a preset (upper, arms, full) or a comma list of joint names."""
    if text is None:
        return None
    if "," not in text and text in rigs.PRESETS:
        return text
    names = [n.strip() for n in text.split(",") if n.strip()]
    if len(names) == 1 and names[0] not in rigs.PRESETS and not names[0]:
        raise CommandError("--joints needs a preset (" + ", ".join(rigs.PRESETS) + ") or joint names")
    if len(names) == 1:
        raise CommandError(f"unknown joint preset '{text}'; choose one of: {', '.join(rigs.PRESETS)}, or a comma "
                           "list of two or more joint names")
    return names
