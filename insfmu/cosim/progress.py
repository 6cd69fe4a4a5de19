"""A progress bar of a run's ticks with the time left, on standard error.

Public: :class:`Progress`.
"""
from __future__ import annotations

import sys
import time


class Progress:
    """A progress bar with the time left, on standard error."""

    def __init__(self):
        self.started = time.perf_counter()

    def __call__(self, done: int, total: int) -> None:
        width = 40
        filled = width * done // total
        elapsed = time.perf_counter() - self.started
        left = elapsed * (total - done) / max(done, 1)
        sys.stderr.write(f"\r[{'#' * filled}{'.' * (width - filled)}] {100 * done // total:3d} %  "
                         f"{elapsed:5.0f} s elapsed, ~{left:4.0f} s left ")
        if done == total:
            sys.stderr.write("\n")
        sys.stderr.flush()
