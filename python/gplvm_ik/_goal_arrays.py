"""The goal arrays as the C++ IK takes them: effector targets [T, 3E] and
orientation goals [T, 4E] (or [E, 4] for one frame), float64 and
column-major, converted from the shapes the Python API accepts and checked
against the effectors they are for (the IK solver, the baselines and batch
IK share these)."""

from __future__ import annotations

from typing import Mapping, Optional, Sequence, Tuple

import numpy as np

from gplvm_ik._arrays import as_matrix


def as_targets(targets, n_effectors: int) -> np.ndarray:
    """[T, 3] or [T, E, 3] (or already [T, 3E]) -> [T, 3E] float64."""
    arr = np.asarray(targets, dtype=float) if not isinstance(targets, np.ndarray) else targets
    if arr.dtype.kind not in "fiu":
        raise ValueError(f"targets must hold real numbers; got dtype {arr.dtype}")
    arr = np.asarray(arr, float)
    if arr.ndim == 2 and arr.shape[1] == 3 and n_effectors == 1:
        return np.asfortranarray(arr)
    if arr.ndim == 3 and arr.shape[1:] == (n_effectors, 3):
        return np.asfortranarray(arr.reshape(len(arr), 3 * n_effectors))
    if arr.ndim == 2 and arr.shape[1] == 3 * n_effectors:  # the core's own [T, 3E]
        return np.asfortranarray(arr)
    want = "[T, 3]" if n_effectors == 1 else f"[T, {n_effectors}, 3]"
    raise ValueError(f"targets must be {want} for {n_effectors} effector(s); got shape {arr.shape}")


def as_orientations(orientations, frames: Optional[int], effectors: Sequence[str]) -> np.ndarray:
    """Orientation goals as the core takes them: [T, 4E] for a path (frames
    = T) or [E, 4] for one frame (frames None), Fortran-ordered float64;
    [0, 0] for none. Accepts [T, 4] / [4] (one effector), [T, E, 4] /
    [E, 4], or a mapping effector name -> [T, 4] / [4] for some of the
    effectors. An effector without a goal gets four NaN (the core's 'none')."""
    E = len(effectors)
    if orientations is None:
        return np.zeros((0, 0), order="F")
    shape = (E, 4) if frames is None else (frames, E, 4)
    if isinstance(orientations, Mapping):
        out = np.full(shape, np.nan)
        for name, q in orientations.items():
            if name not in effectors:
                raise ValueError(f"orientation goal for '{name}', which is not one of this solver's effectors "
                                 f"({', '.join(effectors)})")
            q = np.asarray(q, dtype=float)
            one = (4,) if frames is None else (frames, 4)
            if q.shape != one:
                raise ValueError(f"the orientation goal of '{name}' must be {list(one)} (w, x, y, z); got shape "
                                 f"{q.shape}")
            if not np.all(np.isfinite(q)):
                raise ValueError(f"the orientation goal of '{name}' must be finite")
            out[..., effectors.index(name), :] = q
    else:
        out = np.asarray(orientations, dtype=float)
        if (E == 1 and out.shape == shape[:-2] + (4,)) or (frames is not None and out.shape == (frames, 4 * E)):
            out = out.reshape(shape)  # one effector's [T, 4] / [4], or the core's own [T, 4E]
        if out.shape != shape:
            lead = "" if frames is None else "T, "
            forms = (f"[{lead}4] or " if E == 1 else "") + f"[{lead}{E}, 4]"
            what = "orientation" if frames is None else "orientations"
            raise ValueError(f"{what} must be {forms} (w, x, y, z per effector) or a mapping effector name -> "
                             f"quaternions; got shape {np.shape(orientations)}")
    return np.asfortranarray(out.reshape(E, 4) if frames is None else out.reshape(frames, 4 * E))


def as_frame_goals(target, orientation, effectors: Sequence[str]) -> Tuple[np.ndarray, np.ndarray]:
    """One frame's goals as the core takes them: ``target`` [3] or [E, 3] ->
    [E, 3], and ``orientation`` None, [4], [E, 4] or a mapping effector name
    -> [4] -> [E, 4] (see ``as_orientations``)."""
    t = np.atleast_2d(as_matrix("target", np.atleast_2d(np.asarray(target, float))))
    if t.shape != (len(effectors), 3):
        raise ValueError(f"target must be [3] or [{len(effectors)}, 3]; got shape {np.shape(target)}")
    return t, as_orientations(orientation, None, effectors)
