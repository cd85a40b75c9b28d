"""Sweep throughput: runs per second of the engine-chunked sweep on 1 and on 2 local workers."""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from ..bench import Row
from ..studies.sweep import SweepGrid, sweep

__all__ = ["run"]


def _throughput(workers: int, grid: SweepGrid) -> float:
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        sweep(grid, out=Path(tmp) / "runs.jsonl", workers=workers, progress=False)
        return len(grid.points()) / (time.perf_counter() - t0)


def run(repeats: int) -> list[Row]:
    """Time a 200-run sweep (the paper's loop, 10 s each) on 1 and 2 workers, inside this process."""
    grid = SweepGrid(controllers=("sta", "nfsmc"), sigma=(0.0, 6.0, 20.0, 60.0), seeds=tuple(range(25)),
                     t_end=10.0)
    n = max(1, min(repeats, 3))
    one = sorted(_throughput(1, grid) for _ in range(n))[n // 2]
    two = sorted(_throughput(2, grid) for _ in range(n))[n // 2]
    return [
        Row("sweep throughput, 1 worker", one, "runs/s", note="200 runs of 10 s, engine chunks"),
        Row("sweep throughput, 2 workers", two, "runs/s"),
        Row("sweep speed-up, 2 vs 1 workers", two / one, "x", 1.8, higher_is_better=True),
    ]
