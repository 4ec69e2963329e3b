"""A dependency-free progress bar for long C++ loops (training, trajectories)."""

from __future__ import annotations

import sys
import time
from typing import Optional, Tuple


class ProgressBar:
    """Draws ``label [#####.....] i/n  extra`` on one line of ``stream``.

    On a terminal it redraws that line (a carriage return) at most every
    ``interval`` seconds, and always at the end, so a fast loop is not slowed
    by terminal output. On anything else (a file, a pipe, a CI log) it writes
    plain lines instead: at the start, each time another 10% is done or
    ``log_interval`` seconds have passed since the last line, and at the end;
    never a carriage return.
    """

    def __init__(self, total: int, label: str = "", stream=None, width: int = 30,
                 interval: float = 0.1, log_interval: float = 30.0):
        self.total = max(int(total), 1)
        self.label = label
        self.stream = stream if stream is not None else sys.stderr
        self.width = width
        self.interval = interval
        self.log_interval = log_interval
        self.terminal = bool(getattr(self.stream, "isatty", lambda: False)())
        self._last = 0.0
        self._start = time.perf_counter()
        self._logged_tenths = -1  # the 10% steps written as lines (not on a terminal)
        self._pending: Optional[Tuple[int, str]] = None  # (done, extra) not yet written as a line

    def update(self, done: int, extra: str = "") -> None:
        """Report ``done`` of ``total`` steps, with ``extra`` after the count."""
        now = time.perf_counter()
        if not self.terminal:
            self._log(done, extra, now)
            return
        if done < self.total and now - self._last < self.interval:
            return
        self._last = now
        frac = min(done / self.total, 1.0)
        filled = int(round(frac * self.width))
        bar = "#" * filled + "." * (self.width - filled)
        self.stream.write(f"\r{self.label} [{bar}] {done}/{self.total} {now - self._start:6.1f}s {extra}")
        self.stream.flush()

    def _log(self, done: int, extra: str, now: float) -> None:
        percent = 100 * min(max(done, 0), self.total) // self.total
        tenths = percent // 10
        if tenths > self._logged_tenths or now - self._last >= self.log_interval:
            self._logged_tenths = max(tenths, self._logged_tenths)
            self._last = now
            self._pending = None
            line = f"{self.label} {percent:3d}% {done}/{self.total} {now - self._start:.1f}s {extra}"
            self.stream.write(line.rstrip() + "\n")
            self.stream.flush()
        else:
            self._pending = (done, extra)

    def close(self, message: str = "") -> None:
        """End the bar (a loop may stop short of ``total``), with ``message`` after it."""
        if self.terminal:
            self.stream.write(("  " + message if message else "") + "\n")
        else:
            if self._pending is not None:  # the last state, as the loop ended
                done, extra = self._pending
                self._pending = None
                self._logged_tenths = -1  # written whatever its step
                self._log(done, extra, time.perf_counter())
            if message:
                self.stream.write(f"{self.label} {message}\n")
        self.stream.flush()
