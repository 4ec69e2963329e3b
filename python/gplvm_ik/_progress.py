"""A dependency-free progress bar for long C++ loops (training, trajectories)."""

from __future__ import annotations

import sys
import time


class ProgressBar:
    """Draws ``label [#####.....] i/n  extra`` on one line of ``stream``.

    Redraws at most every ``interval`` seconds (and always at the end), so a
    fast loop is not slowed by terminal output.
    """

    def __init__(self, total: int, label: str = "", stream=None, width: int = 30,
                 interval: float = 0.1):
        self.total = max(int(total), 1)
        self.label = label
        self.stream = stream if stream is not None else sys.stderr
        self.width = width
        self.interval = interval
        self._last = 0.0
        self._start = time.perf_counter()

    def update(self, done: int, extra: str = "") -> None:
        now = time.perf_counter()
        if done < self.total and now - self._last < self.interval:
            return
        self._last = now
        frac = min(done / self.total, 1.0)
        filled = int(round(frac * self.width))
        bar = "#" * filled + "." * (self.width - filled)
        elapsed = now - self._start
        self.stream.write(f"\r{self.label} [{bar}] {done}/{self.total} {elapsed:6.1f}s {extra}")
        self.stream.flush()

    def close(self, message: str = "") -> None:
        self.stream.write(("  " + message if message else "") + "\n")
        self.stream.flush()
