"""Choosing a model by cross-validation on the training trials (method.md
section 8): leave one trial out at a time (or K folds of trials when there
are many, or K contiguous blocks of frames when there are fewer than
three trials), fit each candidate on the rest, solve the left-out goal
paths with IK and score the mean pose error; the candidate of the lowest
mean score over the folds is refitted on all the data.

>>> sel = gplvm_ik.select(data, effectors=("right_hand",))      # the default grid, local cores
>>> print(sel.format_table()); sel.chosen                       # Candidate(kind='bc', latent_dim=2, restarts=2)
>>> sel.save("auto.gplvm")                                      # + auto.skel, auto.selection.json
>>> solver = sel.solver()                                       # IKSolver with the chosen restarts

A candidate is (kind, latent dimension q, IK restarts). Restarts are an IK
option, so each (kind, q, fold) is fitted once and solved with every
restarts value of the grid. Selection never sees test data: it gets only
the poses it is given.

Every selection fit runs on one BLAS thread (the thread count changes a
fit's rounding), so the fold scores are bit-identical whether the folds run
one after another, on local threads or on Dask workers. The refit of the
winner runs at the process's own BLAS thread count, exactly as
``fit_model`` (and so ``gplvm-ik evaluate --method KIND``) fits it.
"""

from __future__ import annotations

import itertools
import json
import os
import pathlib
import time
from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from typing import Dict, Iterator, List, Optional, Sequence, Tuple

import numpy as np

from gplvm_ik import _core, evaluation
from gplvm_ik._files import write_atomically
from gplvm_ik._progress import ProgressBar
from gplvm_ik.goals import Goals
from gplvm_ik.ik import IKSolver
from gplvm_ik.methods import TRAIN_KINDS, fit_model, lookup, solve_test
from gplvm_ik.mocap import PoseData
from gplvm_ik.model import ScaledGPLVM
from gplvm_ik.skeleton import Skeleton

# The default grid: the plain model (sgplvm), back constraints, GPDM, both,
# the LLE topology prior and it with back constraints; q = 2, 3, 4; the
# paper's warm starts alone (0) and the default IK's 2 restarts.
KINDS = ("sgplvm", "bc", "gpdm", "bc+gpdm", "lle", "bc+lle")
LATENT_DIMS = (2, 3, 4)
RESTARTS = (0, 2)
MAX_TRIAL_FOLDS = 5    # trials beyond this are grouped into this many folds
BLOCK_FOLDS = 3        # contiguous blocks of frames with fewer than three trials
SELECTION_SUFFIX = ".selection.json"


@dataclass(frozen=True)
class Candidate:
    """One model to score: a kind of model (a trainable method of
    ``gplvm_ik.methods``; ``sgplvm`` is the plain model), its latent
    dimension and the IK's restarts."""
    kind: str
    latent_dim: int
    restarts: int

    @property
    def label(self) -> str:
        """The table's name of the candidate, e.g. ``bc q=2 restarts=2``."""
        return f"{self.kind} q={self.latent_dim} restarts={self.restarts}"

    @property
    def model_options(self) -> dict:
        """The ScaledGPLVM keywords of the kind."""
        return dict(lookup(self.kind).model_options or {})


@dataclass(frozen=True)
class Grid:
    """The candidates: every (kind, latent_dim, restarts) combination, in
    this order (kinds, then q, then restarts)."""
    kinds: Tuple[str, ...] = KINDS
    latent_dims: Tuple[int, ...] = LATENT_DIMS
    restarts: Tuple[int, ...] = RESTARTS

    def __post_init__(self):
        kinds = tuple(self.kinds)
        bad = [k for k in kinds if k not in TRAIN_KINDS or k == "paper"]
        if bad:
            why = " (paper is sgplvm with restarts 0: put 0 among the restarts)" if "paper" in bad else ""
            raise ValueError(f"unknown model kind(s) {', '.join(bad)} for selection{why}; choose among: "
                             + ", ".join(k for k in TRAIN_KINDS if k != "paper"))
        for name, values, low in (("latent_dims", self.latent_dims, 1), ("restarts", self.restarts, 0)):
            if not values:
                raise ValueError(f"the grid needs at least one value of {name}")
            if any(isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < low for v in values):
                raise ValueError(f"{name} must be integers >= {low}; got {list(values)}")
        for name, values in (("kinds", kinds), ("latent_dims", self.latent_dims), ("restarts", self.restarts)):
            if len(set(values)) != len(values):
                raise ValueError(f"a value of {name} is repeated: {list(values)}")
        if not kinds:
            raise ValueError("the grid needs at least one kind")
        object.__setattr__(self, "kinds", kinds)
        object.__setattr__(self, "latent_dims", tuple(int(v) for v in self.latent_dims))
        object.__setattr__(self, "restarts", tuple(int(v) for v in self.restarts))

    def candidates(self) -> List[Candidate]:
        """Every (kind, latent_dim, restarts) combination, in grid order."""
        return [Candidate(k, q, r) for k, q, r in itertools.product(self.kinds, self.latent_dims, self.restarts)]


@dataclass(frozen=True)
class Fold:
    """The frames a fold fits on and the goal paths it scores: (start,
    stop) ranges of the data's stacked frames, stop exclusive."""
    train: Tuple[Tuple[int, int], ...]
    held_out: Tuple[Tuple[int, int], ...]
    label: str


@dataclass
class CandidateScore:
    """A candidate's mean pose error (degrees) on each fold's left-out
    paths, and their mean, sample standard deviation, min and max."""
    candidate: Candidate
    fold_scores: List[float]

    @property
    def mean(self) -> float:
        """The mean over the folds (the score the choice minimises)."""
        return float(np.mean(self.fold_scores))

    @property
    def std(self) -> float:
        """The sample standard deviation over the folds (0 with one fold)."""
        return float(np.std(self.fold_scores, ddof=1)) if len(self.fold_scores) > 1 else 0.0

    @property
    def min(self) -> float:
        """The best fold's score."""
        return float(np.min(self.fold_scores))

    @property
    def max(self) -> float:
        """The worst fold's score."""
        return float(np.max(self.fold_scores))

    def to_dict(self) -> dict:
        """The candidate, its fold scores and their summary, as JSON takes them."""
        return {**asdict(self.candidate), "label": self.candidate.label, "fold_scores": list(self.fold_scores),
                "mean": self.mean, "std": self.std, "min": self.min, "max": self.max}


@dataclass
class Selection:
    """What ``select`` found: the ``chosen`` candidate, the ``table`` of
    every candidate's scores (grid order), the ``folds``, the ``model``
    refitted on all the data (None with ``refit=False``) and its
    ``skeleton``, the ``goals`` scored, and ``seconds`` spent: fold fits
    and solves (summed over workers), the selection's wall time, the refit."""
    chosen: Candidate
    table: List[CandidateScore]
    folds: List[Fold]
    goals: Goals
    skeleton: Skeleton
    model: Optional[ScaledGPLVM] = None
    settings: dict = field(default_factory=dict)
    seconds: dict = field(default_factory=dict)

    def score(self, candidate: Candidate) -> CandidateScore:
        """The table's row of ``candidate`` (StopIteration if it was not in the grid)."""
        return next(row for row in self.table if row.candidate == candidate)

    def solver(self, skeleton: Optional[Skeleton] = None, **ik_options) -> IKSolver:
        """An IKSolver of the refitted model with the chosen restarts, the
        scored effectors and the velocity rule the candidates were scored
        with (``ik_options`` override them)."""
        if self.model is None:
            raise ValueError("this selection was made with refit=False: it has no model")
        options = {"restarts": self.chosen.restarts,
                   "velocity_from_previous": self.settings.get("velocities") == "fixed", **ik_options}
        return IKSolver(self.model, skeleton or self.skeleton, list(self.goals.effectors), **options)

    def to_dict(self) -> dict:
        """The choice, the table and the folds, as JSON takes them."""
        return {"chosen": {**asdict(self.chosen), "label": self.chosen.label,
                           "method": _method_name(self.chosen)},
                "rule": "the lowest mean pose error over the folds (ties: the earlier candidate of the grid)",
                "effectors": list(self.goals.effectors), "orientation_goals": list(self.goals.oriented),
                "folds": [{"label": f.label, "train": [list(r) for r in f.train],
                           "held_out": [list(r) for r in f.held_out]} for f in self.folds],
                "table": [row.to_dict() for row in self.table], "settings": dict(self.settings),
                "seconds": dict(self.seconds)}

    def format_table(self) -> str:
        """Every candidate's mean, std, min and max pose error (degrees) over the folds, best first."""
        rows = sorted(self.table, key=lambda r: r.mean)  # stable: ties keep grid order
        width = max(len(r.candidate.label) for r in rows)
        lines = [f"{'candidate':<{width}}  {'mean':>6} {'std':>6} {'min':>6} {'max':>6}  per fold (deg)"]
        for r in rows:
            mark = "  <- chosen" if r.candidate == self.chosen else ""
            folds = " ".join(f"{s:.2f}" for s in r.fold_scores)
            lines.append(f"{r.candidate.label:<{width}}  {r.mean:6.2f} {r.std:6.2f} {r.min:6.2f} {r.max:6.2f}  "
                         f"{folds}{mark}")
        return "\n".join(lines)

    def save(self, path) -> pathlib.Path:
        """Writes the refitted model to ``path``, its skeleton beside it
        (``.skel``) and the selection (``.selection.json``: the chosen
        restarts, which ``gplvm-ik solve`` and ``batch`` use, and the table).
        Returns the JSON's path."""
        if self.model is None:
            raise ValueError("this selection was made with refit=False: it has no model to save")
        path = pathlib.Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        self.model.save(path)
        self.skeleton.save(path.with_suffix(".skel"))
        out = selection_path(path)
        write_atomically(out, (json.dumps(self.to_dict(), indent=2) + "\n").encode())
        return out


def selection_path(model_path) -> pathlib.Path:
    """Where a selected model's choice is saved: M.gplvm -> M.selection.json."""
    return pathlib.Path(model_path).with_suffix(SELECTION_SUFFIX)


def _saved(model_path, read):
    """``read(choice)`` of the selection saved beside a model (None: no
    selection there); ValueError naming the file if it is not one."""
    path = selection_path(model_path)
    if not path.is_file():
        return None
    try:
        return read(json.loads(path.read_text()))
    except (ValueError, KeyError, TypeError) as exc:
        raise ValueError(f"{path} is not a selection file of gplvm-ik select: {exc}") from None


def saved_restarts(model_path) -> Optional[int]:
    """The restarts chosen for a model saved by ``Selection.save`` (None: no selection beside it)."""
    return _saved(model_path, lambda d: int(d["chosen"]["restarts"]))


def saved_velocity_rule(model_path) -> Optional[str]:
    """The velocity rule (``free`` or ``fixed``) a saved selection scored
    its candidates with (None: no selection, or a model without velocity
    columns)."""
    def read(d):
        rule = d["settings"].get("velocities")
        if rule not in (None, "free", "fixed"):
            raise ValueError(f"unknown velocity rule {rule!r}")
        return rule
    return _saved(model_path, read)


def _method_name(c: Candidate) -> Optional[str]:
    """The ``gplvm-ik evaluate --method`` that runs this candidate (with ``--latent-dim``), if one does."""
    if c.kind == "sgplvm" and c.restarts == 0:
        return "paper"
    return c.kind if c.restarts == 2 else None


# -- folds ----------------------------------------------------------------------

def make_folds(trials: Sequence[Tuple[int, int]], folds: Optional[int] = None) -> List[Fold]:
    """The folds of data whose trials are ``trials`` ((start, stop) ranges of
    the stacked frames). Three or more trials: one fold per trial left out,
    or ``folds`` (default at most 5) folds of neighbouring trials. Fewer:
    ``folds`` (default 3) contiguous blocks of the stacked frames, each left
    out in turn; the rest of each trial is fitted as separate sequences on
    either side of the block, and a block crossing a trial boundary is
    solved as one path per trial."""
    trials = [(int(a), int(b)) for a, b in trials]
    if not trials or any(b <= a for a, b in trials):
        raise ValueError(f"selection needs trials of at least one frame; got {trials}")
    if folds is not None and (isinstance(folds, bool) or not isinstance(folds, (int, np.integer)) or folds < 2):
        raise ValueError(f"folds must be an integer >= 2 (or None: the default); got {folds!r}")
    if len(trials) >= 3:
        k = min(len(trials), MAX_TRIAL_FOLDS if folds is None else int(folds))
        groups = np.array_split(np.arange(len(trials)), k)
        out = []
        for g in groups:
            left = {int(i) for i in g}
            names = ", ".join(str(i) for i in sorted(left))
            out.append(Fold(tuple(t for i, t in enumerate(trials) if i not in left),
                            tuple(trials[i] for i in sorted(left)),
                            f"trial{'s' if len(left) > 1 else ''} {names} left out"))
        return out
    k = BLOCK_FOLDS if folds is None else int(folds)
    n = sum(b - a for a, b in trials)
    frames = np.concatenate([np.arange(a, b) for a, b in trials])
    if n < 3 * k:
        raise ValueError(f"{n} frames are too few for {k} blocks (at least 3 frames each)")
    out = []
    for i, block in enumerate(np.array_split(np.arange(n), k)):
        lo, hi = int(frames[block[0]]), int(frames[block[-1]]) + 1
        held, train = [], []
        for a, b in trials:
            cut = (max(a, lo), min(b, hi))
            if cut[1] > cut[0]:
                held.append(cut)
            train += [r for r in ((a, min(b, lo)), (max(a, hi), b)) if r[1] > r[0]]
        out.append(Fold(tuple(train), tuple(held), f"frames {lo}-{hi} left out"))
    return out


def _subset(data: PoseData, ranges: Sequence[Tuple[int, int]]) -> PoseData:
    """The frames of ``ranges`` as their own data, one sequence per range."""
    Y = np.concatenate([data.Y[a:b] for a, b in ranges])
    starts = np.cumsum([0] + [b - a for a, b in ranges])
    return PoseData(Y=Y, skeleton=data.skeleton, fps=data.fps, trials=[(int(s), int(e)) for s, e in
                                                                        zip(starts[:-1], starts[1:])],
                    rig=data.rig, sources=list(data.sources))


# -- BLAS threads ---------------------------------------------------------------

@contextmanager
def serial_blas() -> Iterator[None]:
    """One BLAS thread for the process while any thread is inside (nested
    and concurrent uses count; the first in saves the count, the last out
    restores it), so concurrent selection fits all run single-threaded.
    The count is the C++ core's (``_core.SerialBlas``), which its own
    single-threaded sections join, so neither side restores the threads
    while the other still needs one."""
    with _core.SerialBlas():
        yield


# -- the work of one (kind, q, fold) --------------------------------------------

@dataclass(frozen=True)
class _Task:
    kind: str
    latent_dim: int
    fold: int


def _fold_scores(data: PoseData, fold: Fold, kind: str, latent_dim: int, restarts: Tuple[int, ...],
                 max_iters: int, seed: int, goals: Goals, velocity_from_previous: bool = False) -> dict:
    """Fits one (kind, q) on a fold's training frames and solves its
    left-out paths with every restarts value: {"scores": {restarts: mean
    pose error over the left-out frames}, "fit_seconds", "solve_seconds"}.
    Module-level and given only data, so Dask workers can run it."""
    with serial_blas():
        train = _subset(data, fold.train)
        model, fit_seconds = fit_model(train, latent_dim, max_iters, seed, progress=False,
                                       **(lookup(kind).model_options or {}))
        scores, t0 = {}, time.perf_counter()
        for r in restarts:
            errors = []
            for a, b in fold.held_out:
                path = _subset(data, [(a, b)])
                result, _ = solve_test("sgplvm", model, train, path, goals=goals, restarts=r,
                                       velocity_from_previous=velocity_from_previous)
                errors.append(evaluation.pose_errors_deg(path.skeleton, result.Y, path.Y))
            scores[r] = float(np.mean(np.concatenate(errors)))
        return {"scores": scores, "fit_seconds": fit_seconds, "solve_seconds": time.perf_counter() - t0}


def _run_local(tasks, run, workers: int, bar) -> Dict[_Task, dict]:
    out: Dict[_Task, dict] = {}
    if workers <= 1:
        for i, t in enumerate(tasks, start=1):
            out[t] = run(t)
            if bar is not None:
                bar.update(i, f"{t.kind} q={t.latent_dim} fold {t.fold + 1}")
        return out
    pool = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="gplvm-ik-select")
    try:
        pending = {pool.submit(run, t): t for t in tasks}
        while pending:
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for f in done:
                t = pending.pop(f)
                out[t] = f.result()
                if bar is not None:
                    bar.update(len(out), f"{t.kind} q={t.latent_dim} fold {t.fold + 1}")
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
    return out


def _run_distributed(client, tasks, data, folds, restarts, max_iters, seed, goals, rule, bar) -> Dict[_Task, dict]:
    try:
        from distributed import as_completed
    except ImportError:  # pragma: no cover - a client implies distributed
        raise ImportError("select(client=...) needs dask.distributed: pip install gplvm_ik[distributed]") from None
    # The poses once to every worker (hash=False: fresh keys per call, as batch.py).
    data_future = client.scatter(data, broadcast=True, hash=False)
    futures = {client.submit(_fold_scores, data_future, folds[t.fold], t.kind, t.latent_dim, restarts, max_iters,
                             seed, goals, rule, pure=False): t for t in tasks}
    out: Dict[_Task, dict] = {}
    try:
        for f in as_completed(list(futures)):
            t = futures[f]
            out[t] = f.result()
            if bar is not None:
                bar.update(len(out), f"{t.kind} q={t.latent_dim} fold {t.fold + 1}")
    finally:  # a failed fold (or Ctrl-C) leaves no task running on the cluster
        client.cancel(list(futures))
    return out


def select(data: PoseData, grid: Optional[Grid] = None, effectors: Sequence[str] = ("right_hand",),
           orientation: Sequence[str] = (), *, folds: Optional[int] = None, max_iters: int = 300,
           refit_iters: Optional[int] = None, seed: int = 0, workers: Optional[int] = None, client=None,
           progress: bool = False, refit: bool = True, velocity_from_previous: bool = False) -> Selection:
    """Cross-validated choice of a model for ``data`` (a PoseData: poses,
    skeleton, trials) and goal paths of ``effectors`` (and orientation goals
    of ``orientation``, a subset of them), as method.md section 8 describes.

    ``grid``: the candidates (default ``Grid()``: kinds sgplvm, bc, gpdm,
    bc+gpdm, lle, bc+lle; q = 2, 3, 4; restarts 0 and 2). ``folds``: see
    ``make_folds``. Each fold fits every (kind, q) on its training frames
    (``max_iters`` SCG iterations, ``seed``) and solves the left-out
    paths' goals from the model's home as ``methods.solve_test`` does;
    a candidate's fold score is the mean pose error (degrees) over the
    left-out frames, its score the mean over the folds. The lowest mean
    wins (ties: the earlier candidate of the grid), and is refitted on all
    of ``data`` with ``refit_iters`` (default ``max_iters``) iterations
    unless ``refit=False``.

    Folds run on ``workers`` local threads (default: the machine's cores;
    the fits and solves release the GIL), or on the workers of a
    ``dask.distributed.Client`` ``client``. The scores are the same to the
    last bit either way (one BLAS thread per fit). ``progress`` draws a
    bar on stderr, one step per fitted (kind, q, fold).
    ``velocity_from_previous``: the IK's rule for poses with velocity
    columns (see IKSolver).
    """
    grid = Grid() if grid is None else grid
    if workers is not None and workers < 1:
        raise ValueError(f"workers must be >= 1 (or None: the machine's cores); got {workers}")
    for name, value in (("max_iters", max_iters), ("refit_iters", refit_iters)):
        if value is not None and value < 1:
            raise ValueError(f"{name} must be >= 1; got {value}")
    goals = Goals(tuple(effectors), tuple(orientation))
    missing = [e for e in goals.effectors if e not in data.skeleton.effectors]
    if missing:
        raise ValueError(f"the data's skeleton has no effector {', '.join(missing)}; its effectors are: "
                         f"{', '.join(data.skeleton.effectors)}")
    fold_list = make_folds(data.trials, folds)
    smallest = min(sum(b - a for a, b in f.train) for f in fold_list)
    if smallest <= max(grid.latent_dims):
        raise ValueError(f"a fold fits on {smallest} frames, too few for q = {max(grid.latent_dims)}")
    tasks = [_Task(k, q, f) for k, q in itertools.product(grid.kinds, grid.latent_dims)
             for f in range(len(fold_list))]
    restarts = grid.restarts
    bar = ProgressBar(len(tasks), label="selection" + (" (dask)" if client is not None else "")) if progress \
        else None
    t0 = time.perf_counter()
    try:
        if client is None:
            n = min(len(tasks), workers or os.cpu_count() or 1)
            with serial_blas():
                results = _run_local(tasks, lambda t: _fold_scores(data, fold_list[t.fold], t.kind, t.latent_dim,
                                                                   restarts, max_iters, seed, goals,
                                                                   velocity_from_previous), n, bar)
        else:
            results = _run_distributed(client, tasks, data, fold_list, restarts, max_iters, seed, goals,
                                       velocity_from_previous, bar)
    finally:
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - t0
    table = [CandidateScore(c, [results[_Task(c.kind, c.latent_dim, f)]["scores"][c.restarts]
                                for f in range(len(fold_list))]) for c in grid.candidates()]
    chosen = min(table, key=lambda r: r.mean).candidate  # min keeps the first of equal means: grid order
    seconds = {"fits": float(sum(r["fit_seconds"] for r in results.values())),
               "solves": float(sum(r["solve_seconds"] for r in results.values())), "selection_wall": wall}
    model = None
    if refit:
        model, seconds["refit"] = fit_model(data, chosen.latent_dim, max_iters if refit_iters is None else refit_iters,
                                            seed, progress=progress, **chosen.model_options)
    settings = {"max_iters": int(max_iters), "refit_iters": int(max_iters if refit_iters is None else refit_iters),
                "seed": int(seed), "grid": {"kinds": list(grid.kinds), "latent_dims": list(grid.latent_dims),
                                            "restarts": list(grid.restarts)},
                "frames": int(len(data.Y)), "trials": len(data.trials),
                "velocities": None if not data.skeleton.has_velocities else
                "fixed" if velocity_from_previous else "free"}
    return Selection(chosen, table, fold_list, goals, data.skeleton, model, settings, seconds)


__all__ = ["Candidate", "CandidateScore", "Fold", "Grid", "Selection", "make_folds", "saved_restarts", "select",
           "saved_velocity_rule", "selection_path", "serial_blas"]
