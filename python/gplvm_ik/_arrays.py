"""Input conversion shared by the Python wrappers.

Python only converts: to float64, in the memory order the C++ core reads
without a copy (column-major). Shape and value checks happen in C++.
"""

from __future__ import annotations

import numpy as np


def _real_array(name: str, value) -> np.ndarray:
    try:
        arr = np.asarray(value)
    except Exception as exc:  # ragged lists and similar
        raise ValueError(f"{name} must be a numeric array: {exc}") from None
    if arr.dtype.kind not in "fiub":
        raise ValueError(f"{name} must hold real numbers; got dtype {arr.dtype}")
    return arr


def as_matrix(name: str, value, *, shape_hint: str = "[rows, cols]") -> np.ndarray:
    """A 2-D float64 column-major array (a copy only when needed)."""
    arr = _real_array(name, value)
    if arr.ndim != 2:
        raise ValueError(f"{name} must be a 2-D array {shape_hint}; got shape {arr.shape}")
    return np.asfortranarray(arr, dtype=np.float64)


def as_vector(name: str, value) -> np.ndarray:
    """A 1-D float64 array."""
    arr = _real_array(name, value)
    if arr.ndim != 1:
        raise ValueError(f"{name} must be a 1-D array; got shape {arr.shape}")
    return np.ascontiguousarray(arr, dtype=np.float64)


def as_float(name: str, value) -> float:
    """A Python float from a real scalar."""
    arr = _real_array(name, value)
    if arr.ndim != 0:
        raise ValueError(f"{name} must be a scalar; got shape {arr.shape}")
    return float(arr)
