"""Benchmark table: ``python -m flexctl.bench``.

Each module in `flexctl.benchmarks` is a suite with a function
``run(repeats: int) -> list[Row]``. This module times nothing itself; it
collects the rows of every suite and prints one table of medians, with the
target and the ratio to it side by side. Timings are measurements, never
test assertions.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import statistics
import time
from dataclasses import dataclass
from typing import Callable, Sequence

__all__ = ["Row", "median_time", "run_suites", "format_table", "main"]


@dataclass(frozen=True)
class Row:
    """One benchmark result.

    Attributes
    ----------
    name : str
        What was measured.
    value : float
        The median, in `unit`.
    unit : str
        Unit of `value` (``"us"``, ``"s"``, ``"x real time"``, ``"runs/s"`` ...).
    target : float or None
        The target from the issue, in the same unit.
    higher_is_better : bool
        Whether a larger value is better (throughputs, speed-ups).
    note : str
        Free text: repeats, comparison partner, ...
    """

    name: str
    value: float
    unit: str
    target: float | None = None
    higher_is_better: bool = False
    note: str = ""

    @property
    def meets_target(self) -> bool | None:
        """Whether the target is met, or None without a target."""
        if self.target is None:
            return None
        return self.value >= self.target if self.higher_is_better else self.value <= self.target


def median_time(fn: Callable[[], object], repeats: int, number: int = 1) -> float:
    """Median wall time of ``number`` calls of `fn` over `repeats` repeats [s per call]."""
    fn()  # warm-up: caches, imports, first-call allocation
    samples = []
    for _ in range(max(1, repeats)):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        samples.append((time.perf_counter() - t0) / number)
    return statistics.median(samples)


def available_suites() -> list[str]:
    """Names of the benchmark suites in `flexctl.benchmarks`."""
    from . import benchmarks

    return sorted(m.name for m in pkgutil.iter_modules(benchmarks.__path__) if not m.name.startswith("_"))


def run_suites(names: Sequence[str] | None = None, repeats: int = 5,
               progress: Callable[[str], None] | None = None) -> list[Row]:
    """Run benchmark suites and return their rows."""
    rows: list[Row] = []
    known = available_suites()
    for name in names or known:
        if name not in known:
            raise ValueError(f"unknown benchmark suite {name!r}; available: {', '.join(known)}")
        if progress:
            progress(name)
        module = importlib.import_module(f"flexctl.benchmarks.{name}")
        rows.extend(module.run(repeats))
    return rows


def format_table(rows: Sequence[Row]) -> str:
    """Format rows as a Markdown table: median, target, ratio to target, verdict."""
    lines = ["| benchmark | median | target | ratio to target | met | note |",
             "|---|---|---|---|---|---|"]
    for r in rows:
        if r.target is None:
            target = ratio = met = "-"
        else:
            target = f"{'>=' if r.higher_is_better else '<='} {r.target:.4g} {r.unit}"
            ratio = f"{r.value / r.target:.3g}"
            met = "yes" if r.meets_target else "NO"
        lines.append(f"| {r.name} | {r.value:.4g} {r.unit} | {target} | {ratio} | {met} | {r.note} |")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry: print the benchmark table."""
    ap = argparse.ArgumentParser(prog="python -m flexctl.bench", description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5, help="repeats per benchmark (median taken)")
    ap.add_argument("--suite", action="append", help="run only this suite (repeatable)")
    args = ap.parse_args(argv)
    if args.repeats < 1:
        ap.error(f"--repeats must be >= 1, got {args.repeats}")
    try:
        rows = run_suites(args.suite, args.repeats, progress=lambda n: print(f"running suite {n} ...", flush=True))
    except ValueError as exc:
        ap.error(str(exc))
    print(format_table(rows))
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
