"""A small text progress bar for long work (sweeps, the demo).

It writes to standard error, redraws in place on a terminal and prints one
line per 10 % otherwise (logs, CI), so that output stays readable everywhere.

The time left is estimated from the work done: with equal items (runs of a
sweep) it is the mean time per item times the items left; with `weights`
(the expected cost of each item, e.g. the durations of the demo's stages in
a previous run) it is the time so far times the weight left over the weight
done, so a machine twice as slow as the one that measured the weights gets
an estimate twice as long, and one long stage at the end is not estimated
at the average stage's length.
"""

from __future__ import annotations

import math
import sys
import time
from typing import Callable, Sequence, TextIO

__all__ = ["Progress"]


class Progress:
    """Progress over `total` items.

    Parameters
    ----------
    total : int
        Number of items.
    label : str
        Shown before the bar.
    stream : file, optional
        Where to write (standard error by default).
    enabled : bool
        False makes every call a no-op (the durations are still measured).
    weights : sequence of float, optional
        Expected cost of each item (any unit, e.g. seconds measured by an
        earlier run), > 0; default: all items cost the same.
    clock : callable, optional
        Returns the time in seconds (default `time.perf_counter`; tests pass
        a fake clock).

    Attributes
    ----------
    durations : list of float
        Measured duration [s] of each item advanced so far.

    Examples
    --------
    >>> import io
    >>> buf = io.StringIO()
    >>> with Progress(4, "runs", stream=buf) as bar:
    ...     for _ in range(4):
    ...         bar.advance()
    >>> "4/4" in buf.getvalue()
    True
    >>> now = [0.0]
    >>> bar = Progress(3, "stages", weights=[1, 1, 8], clock=lambda: now[0], enabled=False)
    >>> now[0] = 2.0; bar.advance(); now[0] = 4.0; bar.advance()
    >>> bar.eta()          # 4 s for a weight of 2: the last stage, weight 8, takes 16 s
    16.0
    """

    def __init__(self, total: int, label: str = "", stream: TextIO | None = None, enabled: bool = True,
                 weights: Sequence[float] | None = None, clock: Callable[[], float] | None = None) -> None:
        self.total = max(0, int(total))
        self.label = label
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled
        self.done = 0
        if weights is not None:
            weights = [float(w) for w in weights]
            if len(weights) != self.total or not all(math.isfinite(w) and w > 0 for w in weights):
                raise ValueError(f"weights must be {self.total} finite numbers > 0, got {weights!r}")
        self.weights = weights
        self._clock = clock or time.perf_counter
        self._t0 = self._last = self._clock()
        self.durations: list[float] = []
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._last_decile = -1

    def eta(self) -> float:
        """Estimated seconds left (NaN before the first item is done)."""
        elapsed = self._last - self._t0
        if self.done <= 0:
            return float("nan")
        if self.weights is None:
            return elapsed / self.done * (self.total - self.done)
        done_w = sum(self.weights[:self.done])
        return elapsed * sum(self.weights[self.done:]) / done_w

    def advance(self, n: int = 1, note: str = "") -> None:
        """Mark `n` more items done and redraw."""
        now = self._clock()
        self.durations += [(now - self._last) / n] * n if n > 0 else []
        self._last = now
        self.done += n
        if not self.enabled:
            return
        frac = self.done / self.total if self.total else 1.0
        decile = int(frac * 10)
        if not self._tty and decile == self._last_decile and self.done != self.total:
            return
        self._last_decile = decile
        elapsed = now - self._t0
        eta = self.eta()
        width = 28
        bar = "#" * int(frac * width) + "-" * (width - int(frac * width))
        text = (f"{self.label} [{bar}] {self.done}/{self.total} {frac:4.0%} "
                f"{elapsed:6.1f} s elapsed, ~{eta:5.1f} s left {note}")
        if self._tty:
            self.stream.write("\r" + text)
        else:
            self.stream.write(text + "\n")
        self.stream.flush()

    def __enter__(self) -> "Progress":
        return self

    def __exit__(self, *exc) -> None:
        if self.enabled and self._tty:
            self.stream.write("\n")
            self.stream.flush()
