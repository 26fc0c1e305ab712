"""A one-line progress bar with rate and ETA on stderr (only where asked: a terminal)."""

from __future__ import annotations

import sys
import time

__all__ = ["progress_bar"]


class _Bar:
    def __init__(self, total: int, unit: str):
        self.total, self.done, self.t0, self.last, self.unit = total, 0, time.perf_counter(), 0.0, unit

    def step(self, n: int = 1) -> None:
        self.done += n
        now = time.perf_counter()
        if now - self.last < 0.1 and self.done < self.total:
            return
        self.last = now
        rate = self.done / max(now - self.t0, 1e-9)
        eta = (self.total - self.done) / rate if rate > 0 else float("inf")
        fill = int(30 * self.done / max(self.total, 1))
        sys.stderr.write(f"\r[{'#' * fill}{'.' * (30 - fill)}] {self.done}/{self.total} {self.unit} "
                         f"{rate:7.1f}/s ETA {eta:5.0f} s")
        sys.stderr.flush()

    def close(self) -> None:
        sys.stderr.write("\n")
        sys.stderr.flush()


class _NoBar:
    def step(self, n: int = 1) -> None:
        pass

    def close(self) -> None:
        pass


def progress_bar(total: int, enabled: bool | None, unit: str = "objects", minimum: int = 0):
    """A bar over ``total`` steps (``step(n)``, ``close()``) on stderr; ``enabled`` None: on a
    terminal, for ``minimum`` steps or more."""
    on = (sys.stderr.isatty() and total >= minimum) if enabled is None else bool(enabled)
    return _Bar(total, unit) if on and total > 0 else _NoBar()
