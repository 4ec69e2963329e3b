"""The command's files: BVH file specs (``path.bvh`` or
``path.bvh:START-END``) read as poses, and JSON written for its results."""

from __future__ import annotations

import json
import os
import pathlib
import re
from dataclasses import dataclass
from typing import Optional

from gplvm_ik._files import write_atomically
from gplvm_ik.cli.errors import CommandError
from gplvm_ik.mocap import PoseData, load_bvh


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


def write_json(path, obj) -> None:
    """Write ``obj`` as indented JSON to ``path`` (its folder made if
    missing), so a failure leaves an existing file intact."""
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_atomically(path, (json.dumps(obj, indent=2) + "\n").encode())
