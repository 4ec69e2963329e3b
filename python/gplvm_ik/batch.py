"""Batch IK: many clips' target paths solved independently, on this
machine's cores or across a Dask cluster.

>>> results = solve_clips(model, skeleton, [targets_a, targets_b])          # local threads
>>> from dask.distributed import Client
>>> results = solve_clips(model, skeleton, clips, client=Client("tcp://scheduler:8786"))

With a ``dask.distributed.Client`` the model and the skeletons go to the
workers once (``scatter``, broadcast), each worker builds one solver per
(model, skeleton, options) and keeps it, and the clips are spread over the
workers. Each clip is solved from the model's home pose, so the answers do
not depend on where or in which order clips run: they equal
``IKSolver(model, skeleton, **ik_options).solve_trajectory(targets)``.
Dask is an optional extra: ``pip install gplvm_ik[distributed]``.
"""

from __future__ import annotations

import threading
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np

from gplvm_ik._progress import ProgressBar
from gplvm_ik._goal_arrays import as_orientations, as_targets
from gplvm_ik.ik import IKSolver, TrajectoryResult
from gplvm_ik.hierarchical import HierarchicalGPLVM
from gplvm_ik.model import ScaledGPLVM
from gplvm_ik.skeleton import Skeleton

SkeletonArg = Union[Skeleton, Sequence[Skeleton]]

# Per worker process: solvers built for scattered (model, skeleton, options),
# newest last. Each entry holds its model and skeleton, so their ids (the
# key) cannot be reused while it lives; the oldest go past _MAX_SOLVERS.
_SOLVERS: Dict[Tuple[int, int, Tuple], IKSolver] = {}
_SOLVERS_LOCK = threading.Lock()
_MAX_SOLVERS = 8


def _options_key(ik_options: dict) -> Tuple:
    return tuple(sorted((k, repr(v)) for k, v in ik_options.items()))


def _worker_solve(model: Union[ScaledGPLVM, HierarchicalGPLVM], skeleton: Skeleton, targets, ik_options: dict,
                  orientations=None) -> TrajectoryResult:
    """On a worker: one clip with this worker's cached solver."""
    key = (id(model), id(skeleton), _options_key(ik_options))
    with _SOLVERS_LOCK:
        solver = _SOLVERS.get(key)
        if solver is None:
            solver = _SOLVERS[key] = IKSolver(model, skeleton, **ik_options)  # holds model and skeleton
            while len(_SOLVERS) > _MAX_SOLVERS:
                del _SOLVERS[next(iter(_SOLVERS))]
    return solver.solve_trajectory(targets, orientations=orientations)


def _per_clip_skeletons(skeleton: SkeletonArg, n: int) -> List[Skeleton]:
    if isinstance(skeleton, Skeleton):
        return [skeleton] * n
    skeletons = list(skeleton)
    if len(skeletons) != n or not all(isinstance(s, Skeleton) for s in skeletons):
        raise ValueError(f"skeleton must be one Skeleton or one per clip ({n}); got {len(skeletons)} items")
    return skeletons


def solve_clips(model: Union[ScaledGPLVM, HierarchicalGPLVM], skeleton: SkeletonArg, clips: Sequence[Any],
                client=None, *,
                progress: bool = False, threads: Optional[int] = None, orientations: Optional[Sequence[Any]] = None,
                **ik_options) -> List[TrajectoryResult]:
    """Solve every clip's target path (each [T, 3], or [T, E, 3] with several
    effectors) and return one TrajectoryResult per clip, in order.
    ``orientations``: None, or one per clip as ``IKSolver.solve_trajectory``
    takes them (None for a clip without orientation goals).

    ``skeleton`` is one Skeleton for all clips or one per clip (each clip's
    own bone lengths). ``ik_options`` are IKSolver's keywords (effectors,
    restarts, max_ms, ...). Without ``client``: this machine's cores
    (``threads``, default all), through the C++ solver's own threads. With a
    ``dask.distributed.Client``: the cluster's workers. ``progress`` draws a
    progress bar on stderr, one step per finished clip.
    """
    if not isinstance(model, (ScaledGPLVM, HierarchicalGPLVM)) or not model.is_fitted:
        raise ValueError("model must be a fitted ScaledGPLVM or HierarchicalGPLVM")
    clips = list(clips)
    skeletons = _per_clip_skeletons(skeleton, len(clips))
    effectors = [str(e) for e in ik_options.get("effectors", ("right_hand",))]
    paths = [as_targets(c, len(effectors)) for c in clips]  # bad clips fail here, before any work is sent
    if orientations is None:
        goals: List[Optional[np.ndarray]] = [None] * len(paths)
    else:
        orientations = list(orientations)
        if len(orientations) != len(paths):
            raise ValueError(f"orientations must have one entry per clip ({len(paths)}); got {len(orientations)}")
        goals = [None if o is None else as_orientations(o, len(p), effectors) for o, p in zip(orientations, paths)]
    if not paths:
        return []
    if client is None:
        return _solve_local(model, skeletons, paths, goals, progress, threads, ik_options)
    return _solve_distributed(client, model, skeletons, paths, goals, progress, ik_options)


def _solve_local(model, skeletons, paths, goals, progress, threads, ik_options) -> List[TrajectoryResult]:
    groups: Dict[int, List[int]] = {}
    for i, s in enumerate(skeletons):
        groups.setdefault(id(s), []).append(i)
    results: List[Optional[TrajectoryResult]] = [None] * len(paths)
    bar = ProgressBar(len(paths), label="batch IK") if progress else None
    done = 0
    try:
        for indices in groups.values():
            solver = IKSolver(model, skeletons[indices[0]], **ik_options)
            # Chunks of the group, so that the bar moves; each chunk on all cores.
            chunk = max(1, (threads or 8) * 2)
            for a in range(0, len(indices), chunk):
                part = indices[a:a + chunk]
                for i, r in zip(part, solver.solve_trajectories([paths[i] for i in part], threads=threads,
                                                                orientations_list=[goals[i] for i in part])):
                    results[i] = r
                done += len(part)
                if bar is not None:
                    bar.update(done, f"{done}/{len(paths)} clips")
    finally:
        if bar is not None:
            bar.close()
    return [r for r in results if r is not None]


def _solve_distributed(client, model, skeletons, paths, goals, progress, ik_options) -> List[TrajectoryResult]:
    try:
        from distributed import as_completed
    except ImportError:  # pragma: no cover - a client implies distributed
        raise ImportError("solve_clips(client=...) needs dask.distributed: pip install gplvm_ik[distributed]") from None
    unique: Dict[int, Skeleton] = {id(s): s for s in skeletons}
    # Once to every worker: the model and each distinct skeleton.
    # hash=False: fresh keys per call, so a previous call's release cannot take them away.
    scattered = client.scatter([model] + list(unique.values()), broadcast=True, hash=False)
    model_future, skel_futures = scattered[0], dict(zip(unique, scattered[1:]))
    futures = [client.submit(_worker_solve, model_future, skel_futures[id(s)], p, ik_options, o, pure=False)
               for s, p, o in zip(skeletons, paths, goals)]
    bar = ProgressBar(len(futures), label="batch IK (dask)") if progress else None
    try:
        if bar is not None:
            for done, _ in enumerate(as_completed(futures), start=1):
                bar.update(done, f"{done}/{len(futures)} clips")
        return client.gather(futures)
    finally:
        if bar is not None:
            bar.close()


__all__ = ["solve_clips"]
