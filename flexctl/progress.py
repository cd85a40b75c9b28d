"""A small text progress bar for long work (sweeps, the demo).

It writes to standard error, redraws in place on a terminal and prints one
line per 10 % otherwise (logs, CI), so that output stays readable everywhere.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO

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
        False makes every call a no-op.

    Examples
    --------
    >>> import io
    >>> buf = io.StringIO()
    >>> with Progress(4, "runs", stream=buf) as bar:
    ...     for _ in range(4):
    ...         bar.advance()
    >>> "4/4" in buf.getvalue()
    True
    """

    def __init__(self, total: int, label: str = "", stream: TextIO | None = None, enabled: bool = True) -> None:
        self.total = max(0, int(total))
        self.label = label
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled
        self.done = 0
        self._t0 = time.perf_counter()
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._last_decile = -1

    def advance(self, n: int = 1, note: str = "") -> None:
        """Mark `n` more items done and redraw."""
        self.done += n
        if not self.enabled:
            return
        frac = self.done / self.total if self.total else 1.0
        decile = int(frac * 10)
        if not self._tty and decile == self._last_decile and self.done != self.total:
            return
        self._last_decile = decile
        elapsed = time.perf_counter() - self._t0
        eta = elapsed / self.done * (self.total - self.done) if self.done else float("nan")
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
