"""The command's files: BVH file specs (``path.bvh`` or
``path.bvh:START-END``) read as poses, and the JSON and CSV written for its
results (among them each solved BVH's per-frame status, ``BVH.status.csv``)."""

from __future__ import annotations

import csv
import io
import json
import os
import pathlib
import re
from dataclasses import dataclass
from typing import Iterable, Optional, Sequence

from gplvm_ik._files import write_atomically
from gplvm_ik.cli.errors import CommandError
from gplvm_ik.frame_status import FrameStatus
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


def write_csv(path, header: Sequence[str], rows: Iterable[Sequence], float_format: str = ".17g") -> None:
    """Write a header row and ``rows`` as CSV to ``path`` atomically (a
    failure leaves an existing file intact); floats as ``float_format``
    (default: 17 significant digits, exact)."""
    text = io.StringIO()
    writer = csv.writer(text, lineterminator="\n")
    writer.writerow(header)
    writer.writerows([format(v, float_format) if isinstance(v, float) else v for v in row] for row in rows)
    write_atomically(path, text.getvalue().encode())


def status_path(bvh) -> pathlib.Path:
    """The per-frame status file beside a solved BVH: ``BVH.status.csv``."""
    bvh = pathlib.Path(bvh)
    return bvh.with_name(bvh.name + ".status.csv")


def write_status(bvh, status: FrameStatus) -> pathlib.Path:
    """Write ``status`` beside the solved ``bvh`` (``status_path``): a row per
    frame, ``frame`` (0-based) then ``FrameStatus.columns``; returns its path."""
    path = status_path(bvh)
    write_csv(path, ["frame"] + status.columns, ([i] + row for i, row in enumerate(status.rows())), ".6g")
    return path
