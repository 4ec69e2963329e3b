"""Timing helpers shared by the benchmarks.

Every comparison is measured in one run. The candidates take turns in
blocks (A's block, B's block, A's block, ...), so slow drift of a shared
machine hits them alike, and each block starts after a pause: OpenBLAS
worker threads spin for a while after a call, and numpy's pool spinning on
a core would otherwise slow the next candidate's own BLAS threads.
"""

from __future__ import annotations

import time

import numpy as np


def compare_times(fns, *, rounds: int = 3, block_seconds: float = 0.3, min_calls: int = 3,
                  pause: float = 0.2):
    """Median wall time in seconds of each callable in ``fns`` (name -> fn):
    the median over ``rounds`` of each block's median."""
    blocks = {name: [] for name in fns}
    for _ in range(rounds):
        for name, fn in fns.items():
            time.sleep(pause)
            fn()  # warm-up: caches, lazily created thread pools
            times = []
            start = time.perf_counter()
            while len(times) < min_calls or time.perf_counter() - start < block_seconds:
                t0 = time.perf_counter()
                fn()
                times.append(time.perf_counter() - t0)
            blocks[name].append(float(np.median(times)))
    return {name: float(np.median(b)) for name, b in blocks.items()}


def fmt_ms(seconds: float) -> str:
    return f"{seconds * 1e3:9.3f}"
