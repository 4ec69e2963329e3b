"""The command's files: BVH file specs (``path.bvh``, ``path.bvh:START-END``
in the file's frames or ``path.bvh:2s-4.5s`` in seconds) read as poses at
their own rate or ``--fps``, saved models, and the JSON and CSV written for its
results (among them each solved BVH's per-frame status, ``BVH.status.csv``)."""

from __future__ import annotations

import csv
import io
import json
import math
import os
import pathlib
import re
import sys
from collections import Counter
from dataclasses import dataclass
from typing import Iterable, List, Optional, Sequence, Tuple, Union

from gplvm_ik._files import write_atomically
from gplvm_ik.cli.errors import CommandError
from gplvm_ik.frame_status import FrameStatus
from gplvm_ik.hierarchical import HierarchicalGPLVM, load_model as load_any_model
from gplvm_ik.mocap import Motion, PoseData, format_rate, load_bvh, same_rate
from gplvm_ik.model import ScaledGPLVM
from gplvm_ik.model_rig import ModelRig


@dataclass
class FileSpec:
    """A BVH file and optionally a range of it: ``path``, ``start``,
    ``stop`` (stop exclusive; None for the whole file), in the file's own
    frames, or in seconds with ``seconds``."""
    path: str
    start: Optional[float] = None
    stop: Optional[float] = None
    seconds: bool = False

    @property
    def range_text(self) -> str:
        """The range as given, ``500-900`` or ``2s-4.5s`` ("" for the whole file)."""
        if self.start is None:
            return ""
        unit = "s" if self.seconds else ""
        return f"{self.start:g}{unit}-{self.stop:g}{unit}"

    @property
    def label(self) -> str:
        """The file's name, with ``:START-END`` for a range."""
        name = os.path.basename(self.path)
        return name if self.start is None else f"{name}:{self.range_text}"

    def frames(self, motion: Motion) -> Tuple[int, int]:
        """The range as the file's frames (start, stop) for ``motion``, the
        file read; seconds name the frames whose time is in [START, END).
        CommandError for a range outside the file."""
        if self.start is None or self.stop is None:
            return 0, motion.num_frames
        if self.seconds:
            start, stop = (int(math.ceil(t * motion.fps - 1e-6)) for t in (self.start, self.stop))
        else:
            start, stop = int(self.start), int(self.stop)
        n = motion.num_frames
        if start >= n or stop > n or stop <= start:
            length = f"{motion.duration + motion.frame_time:.4g} s, " if self.seconds else ""
            raise CommandError(f"range {self.range_text} is outside {self.path} ({length}{n} frames at "
                               f"{format_rate(motion.fps)})")
        return start, stop


_END = r"(\d+(?:\.\d*)?s|\d+)"  # a frame, or seconds with an s


def parse_spec(text: str) -> FileSpec:
    """``path.bvh``, ``path.bvh:START-END`` (the file's own frames, END
    exclusive) or ``path.bvh:STARTs-ENDs`` (seconds)."""
    m = re.match(rf"^(.*\.bvh):{_END}-{_END}$", text, re.IGNORECASE)
    if m:
        a, b = m.group(2).lower(), m.group(3).lower()
        if a.endswith("s") != b.endswith("s"):
            raise CommandError(f"bad range in '{text}': give both ends in frames (500-900) or both in seconds "
                               "(2s-4.5s)")
        seconds = a.endswith("s")
        start, stop = (float(v[:-1]) for v in (a, b)) if seconds else (int(a), int(b))
        if stop <= start:
            raise CommandError(f"bad range in '{text}': END must be greater than START")
        spec = FileSpec(m.group(1), start, stop, seconds)
    elif re.search(r":[^/\\]*$", text) and not os.path.exists(text):
        raise CommandError(f"bad range in '{text}': use path.bvh:START-END in the file's frames (500-900) or "
                           "seconds (2s-4.5s)")
    else:
        spec = FileSpec(text)
    if not os.path.isfile(spec.path):
        raise CommandError(f"no such file: {spec.path}")
    return spec


def load_spec(spec: FileSpec, fps: Optional[float] = None, joints=None, effectors=None,
              velocities: Optional[bool] = None, rig: Optional[ModelRig] = None) -> PoseData:
    """A file spec's poses (``Motion.to_features``: ``joints`` a preset or
    names, ``effectors`` the skeleton's effectors, default the common ones,
    ``velocities`` the velocity columns, ``rig`` a model's: the file must be
    of its rig, and the joints and velocities default to its), from its
    range of the file's frames, at the file's own rate or resampled to
    ``fps`` (CommandError for a range outside the file)."""
    return _load(spec, fps, joints=joints, effectors=effectors, velocities=velocities, rig=rig)[0]


def _load(spec: FileSpec, fps: Optional[float], **options) -> Tuple[PoseData, float]:
    """(``load_spec``'s poses, the file's own frame rate)."""
    motion = load_bvh(spec.path)
    if spec.start is not None:
        motion = motion.cut(*spec.frames(motion))
    data = motion.to_features(fps=fps, **options)
    data.sources = [spec.label]
    return data, motion.fps


def load_specs(specs: Sequence[FileSpec], command: str, fps: Optional[float] = None, **options) -> List[PoseData]:
    """``load_spec`` of each of ``specs`` (``options`` its keywords), at
    their own rates or, with ``fps`` (``--fps``), resampled to it: then one
    line on stderr says how many were resampled from what rate."""
    check_fps(fps)
    loaded = [_load(s, fps, **options) for s in specs]
    if fps is not None:
        # (A rate that rounds to --fps, 59.9988 Hz from a Frame Time of
        # 0.016667, is resampled too, and named to 6 digits.)
        moved = Counter(format_rate(r) if format_rate(r) != format_rate(fps) else f"{r:.6g} Hz"
                        for _, r in loaded if not same_rate(r, fps))
        files = f"{len(specs)} file{'s' if len(specs) != 1 else ''}"
        if moved:
            print(f"gplvm-ik {command}: resampled {sum(moved.values())} of {files} to {format_rate(fps)} (--fps): "
                  + ", ".join(f"{n} from {rate}" for rate, n in moved.items()), file=sys.stderr)
        else:
            print(f"gplvm-ik {command}: --fps {fps:g}: {files} at {format_rate(fps)} already, none resampled",
                  file=sys.stderr)
    return [data for data, _ in loaded]


def check_fps(fps: Optional[float]) -> None:
    """CommandError unless ``fps`` (``--fps``) is None or a finite rate > 0."""
    if fps is not None and not (fps > 0 and math.isfinite(fps)):
        raise CommandError(f"--fps must be a rate > 0 (frames per second); got {fps:g}")


def concatenate(parts: Sequence[PoseData], specs: Sequence[FileSpec]) -> PoseData:
    """The training files' poses as one PoseData; CommandError when their
    frame rates differ (naming them: --fps makes them one)."""
    if any(not same_rate(p.fps, parts[0].fps) for p in parts):
        rounded = len({format_rate(p.fps) for p in parts}) == 1  # then name them to 6 digits
        listed = ", ".join(f"{s.label} {f'{p.fps:.6g} Hz' if rounded else format_rate(p.fps)}"
                           for s, p in zip(specs, parts))
        raise CommandError(f"the training files have different frame rates ({listed}): pass --fps to resample "
                           "them to one")
    return PoseData.concatenate(parts)


def load_model(path, command: str) -> Union[ScaledGPLVM, HierarchicalGPLVM]:
    """The model file at ``path``, of either kind (``gplvm_ik.load_model``);
    a file that does not say what it was trained on (written before models
    kept their rig) loads with one line on stderr saying what it lacks."""
    model = load_any_model(path)
    if model.rig is None:
        print(f"gplvm-ik {command}: warning: {path} does not record what it was trained on (written before model "
              "files kept their rig, or fitted on bare poses): --joints must be given as at train and files of "
              "another rig are not refused; train it again to record them", file=sys.stderr)
    return model


def blended(args, model, skeleton, what: str, command: str):
    """(the model or models IKSolver takes, their blend weight or None):
    ``model`` alone, or with --blend-model the two, the second checked
    against ``skeleton`` (named ``what``) as the first is, and --blend."""
    path, s = getattr(args, "blend_model", None), getattr(args, "blend", None)
    if not path:
        if s is not None:
            raise CommandError("--blend S weighs a second model: give it with --blend-model FILE")
        return model, None
    s = 0.5 if s is None else s
    if not 0.0 <= s <= 1.0:
        raise CommandError(f"--blend must be in [0, 1] (the second model's weight); got {s:g}")
    if not os.path.isfile(path):
        raise CommandError(f"no such file: {path}")
    other = load_model(path, command)
    if other.rig is not None:
        other.rig.check(skeleton, what, trained=f"the blend model {path} was trained on")
    if other.core.output_dim != model.core.output_dim:
        raise CommandError(f"the blend model {path} describes poses of D = {other.core.output_dim} entries, the "
                           f"model {args.model} of {model.core.output_dim}: blend models of the same rig and joints")
    return [model, other], float(s)


def rate_warning(command: str, model, rates) -> None:
    """One line on stderr when a model whose prior steps frame by frame
    (dynamics) is to solve clips at another rate than it was trained at."""
    rig = model.rig
    if model.dynamics is None or rig is None or not rig.fps:
        return
    other = sorted({format_rate(r) for r in rates if not same_rate(r, rig.fps)})
    if other:
        print(f"gplvm-ik {command}: warning: the model's dynamics step at its training rate, "
              f"{format_rate(rig.fps)}; solving at {', '.join(other)} (pass --fps {rig.fps:g} to resample to it)",
              file=sys.stderr)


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
