"""Monte Carlo robustness sweeps that stream, resume and scale out.

A sweep runs one closed-loop simulation per grid point (controller x sigma x
seed x model mismatch) and appends one JSON line per finished run to a
result file, flushed and fsync'ed, so that an interrupted sweep loses
nothing and a restart runs only the missing points.

Runs go to any `concurrent.futures.Executor`: a local process pool by
default, or, for a cluster, dask's ``Client(...).get_executor()``; no code of
ours stands in between.
"""

from __future__ import annotations

import functools
import itertools
import json
import math
import os
import time
from concurrent.futures import Executor, ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

import numpy as np

from .._deprecate import renamed_keywords
from ..progress import Progress

__all__ = ["SweepGrid", "SweepResult", "sweep", "read_rows", "summarize", "point_key", "plot_robustness",
           "stream_rows", "truncate_partial_line", "append_row", "append_rows"]

_AXES = ("controller", "sigma", "seed", "mp", "ei_scale")


@dataclass(frozen=True)
class SweepGrid:
    """The grid of a robustness sweep.

    Parameters
    ----------
    controllers : sequence of str
        Controller names of `flexctl.runner.run_point`: ``"sta"``, ``"nfsmc"``, ``"smc"``
        (others are refused here, before any run).
    sigma : sequence of float
        Disturbance levels on the paper's sigma axis (>= 0).
    seeds : sequence of int
        Random seeds of the disturbance.
    mp : sequence of float
        True payload masses [kg] (the controllers keep their nominal model).
    ei_scale : sequence of float
        True flexural rigidity of every link as a multiple of nominal (> 0),
        e.g. ``(0.8, 1.0, 1.2)`` for EI +/- 20 %.
    t_end : float
        Simulated time per run [s], > 4 (the paper's move and its precision window) and <= 3600.
    options : dict
        Extra keyword arguments for the runner (same for every point):
        ``scaling``, and ``arm``, the nominal arm (`ArmParameters` or its
        ``to_dict``; absent: the paper's arm, and the resume keys of before).

    Examples
    --------
    >>> from flexctl.sweep import SweepGrid
    >>> g = SweepGrid(controllers=("sta",), sigma=(0, 6), seeds=(0, 1, 2))
    >>> len(g.points())
    6
    >>> SweepGrid(sigma=(-1,))
    Traceback (most recent call last):
    ...
    ValueError: SweepGrid.sigma must hold finite values >= 0, got (-1,)
    """

    controllers: Sequence[str] = ("sta", "nfsmc")
    sigma: Sequence[float] = (0.0, 6.0, 20.0, 120.0, 180.0)
    seeds: Sequence[int] = tuple(range(10))
    mp: Sequence[float] = (0.1,)
    ei_scale: Sequence[float] = (1.0,)
    t_end: float = 10.0
    options: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in ("controllers", "sigma", "seeds", "mp", "ei_scale"):
            value = getattr(self, name)
            if isinstance(value, (str, bytes)) or not isinstance(value, Iterable):
                raise ValueError(f"SweepGrid.{name} must be a sequence, got {value!r}")
            value = tuple(value)
            object.__setattr__(self, name, value)
            if not value:
                raise ValueError(f"SweepGrid.{name} must not be empty")
        if not all(isinstance(c, str) and c for c in self.controllers):
            raise ValueError(f"SweepGrid.controllers must hold names, got {self.controllers!r}")
        from .cases import CONTROLLERS, MAX_T_END, MIN_T_END

        unknown = [c for c in self.controllers if c not in CONTROLLERS]
        if unknown:
            raise ValueError(f"SweepGrid.controllers: unknown controller {unknown[0]!r} "
                             f"(choose from {', '.join(CONTROLLERS)})")
        _check_values("sigma", self.sigma, lambda v: v >= 0, ">= 0")
        _check_values("mp", self.mp, lambda v: v >= 0, ">= 0")
        _check_values("ei_scale", self.ei_scale, lambda v: v > 0, "> 0")
        if not all(isinstance(s, (int, np.integer)) and not isinstance(s, bool) and s >= 0 for s in self.seeds):
            raise ValueError(f"SweepGrid.seeds must hold integers >= 0, got {self.seeds!r}")
        if not (isinstance(self.t_end, (int, float)) and math.isfinite(self.t_end) and self.t_end > 0):
            raise ValueError(f"SweepGrid.t_end must be a finite number > 0, got {self.t_end!r}")
        if not MIN_T_END < self.t_end <= MAX_T_END:
            raise ValueError(f"SweepGrid.t_end must be > {MIN_T_END:g} s (the move lasts tf = 3 s and precision "
                             f"is measured over t >= tf + 1 s) and <= {MAX_T_END:g} s, got {self.t_end!r}")
        for name in ("controllers", "sigma", "seeds", "mp", "ei_scale"):     # one resume key per point
            values = getattr(self, name)
            keys = [v if isinstance(v, str) else f"{float(v):g}" for v in values]
            if len(set(keys)) != len(keys):
                raise ValueError(f"SweepGrid.{name} must not repeat values (to the 6 digits of the resume key), "
                                 f"got {values!r}")
        if not isinstance(self.options, dict):
            raise ValueError(f"SweepGrid.options must be a dict, got {self.options!r}")
        if self.options.get("scaling", "acceleration") not in ("acceleration", "torque"):
            raise ValueError(f"SweepGrid.options['scaling'] must be 'acceleration' or 'torque', "
                             f"got {self.options['scaling']!r}")
        if "arm" in self.options:       # the nominal arm, as ArmParameters.to_dict (part of every resume key)
            from ..model.params import ArmParameters

            arm = self.options["arm"]
            try:
                if isinstance(arm, ArmParameters):
                    arm = arm.to_dict()
                ArmParameters.from_dict(arm)
            except ValueError as exc:
                raise ValueError(f"SweepGrid.options['arm']: {exc}") from None
            object.__setattr__(self, "options", {**self.options, "arm": arm})

    def points(self) -> list[dict[str, Any]]:
        """Every grid point as a dict (with its ``key``), in a stable order."""
        pts = []
        for c, s, seed, mp, ei in itertools.product(self.controllers, self.sigma, self.seeds, self.mp,
                                                    self.ei_scale):
            p = {"controller": c, "sigma": float(s), "seed": int(seed), "mp": float(mp),
                 "ei_scale": float(ei), "t_end": float(self.t_end), "options": dict(self.options)}
            p["key"] = point_key(p)
            pts.append(p)
        return pts


def _check_values(name: str, values: Sequence, ok: Callable[[float], bool], rule: str) -> None:
    try:
        good = all(math.isfinite(float(v)) and ok(float(v)) for v in values)
    except (TypeError, ValueError):
        good = False
    if not good:
        raise ValueError(f"SweepGrid.{name} must hold finite values {rule}, got {tuple(values)!r}")


def point_key(point: dict[str, Any]) -> str:
    """Stable identity of a grid point, used to resume a sweep."""
    opts = json.dumps(point.get("options", {}), sort_keys=True)
    return (f"{point['controller']}|sigma={point['sigma']:g}|seed={point['seed']}|mp={point['mp']:g}"
            f"|ei={point['ei_scale']:g}|t={point['t_end']:g}|{opts}")


def read_rows(path: str | os.PathLike) -> list[dict[str, Any]]:
    """Rows of a result file; a truncated last line (interrupted write) is dropped."""
    path = Path(path)
    if not path.exists():
        return []
    rows = []
    with open(path, "r", encoding="utf-8") as fh:
        for line in fh:
            if not line.endswith("\n"):
                break                      # partial line from an interrupted write
            try:
                rows.append(json.loads(line))
            except json.JSONDecodeError:
                continue
    return rows


def truncate_partial_line(path: Path) -> None:
    """Cut an unterminated last line so that appends start on a fresh line."""
    if not path.exists() or path.stat().st_size == 0:
        return
    with open(path, "rb+") as fh:
        data = fh.read()
        if data.endswith(b"\n"):
            return
        fh.truncate(data.rfind(b"\n") + 1)


def append_row(fh, row: dict[str, Any]) -> None:
    """Append one row as a JSON line, flushed and fsync'ed (an interrupted run loses nothing)."""
    append_rows(fh, [row])


def append_rows(fh, rows: Sequence[dict[str, Any]]) -> None:
    """Append rows as JSON lines, then flush and fsync once: every line is on disk when this returns."""
    fh.write("".join(json.dumps(row, sort_keys=True) + "\n" for row in rows))
    fh.flush()
    os.fsync(fh.fileno())


@dataclass(repr=False)
class SweepResult:
    """Rows of a sweep (one per grid point) and where they live.

    Its repr is one line of counts (``SweepResult(160 rows: 160 ran, 0 found in 'runs.jsonl';
    12 diverged)``), not the rows.
    """

    rows: list[dict[str, Any]]
    path: Path
    ran: int
    skipped: int

    def __repr__(self) -> str:
        diverged = sum(1 for r in self.rows if r.get("status") != "ok")
        return (f"SweepResult({len(self.rows)} rows: {self.ran} ran, {self.skipped} found in {str(self.path)!r}; "
                f"{diverged} diverged)")

    def summary(self, metrics: Sequence[str] | None = None) -> list[dict[str, Any]]:
        """Medians and percentiles per controller x sigma x mismatch (see `summarize`)."""
        return summarize(self.rows, metrics)

    def summary_markdown(self, metrics: Sequence[str] | None = None) -> str:
        """The summary as a Markdown table."""
        return _markdown(self.summary(metrics))

    def write_summary(self, outdir: str | os.PathLike, metrics: Sequence[str] | None = None) -> dict[str, Path]:
        """Write ``summary.md``, ``summary.csv`` and ``robustness.png`` into `outdir`."""
        out = Path(outdir)
        out.mkdir(parents=True, exist_ok=True)
        table = self.summary(metrics)
        paths = {"md": out / "summary.md", "csv": out / "summary.csv", "png": out / "robustness.png"}
        paths["md"].write_text(_markdown(table) + "\n")
        paths["csv"].write_text(_csv(table))
        plot_robustness(table, paths["png"])
        return paths


@renamed_keywords(max_workers="workers")
def sweep(grid: SweepGrid, executor: Executor | None = None, out: str | os.PathLike = "sweep.jsonl",
          runner: Callable[[dict[str, Any]], dict[str, Any]] | None = None, workers: int | None = None,
          progress: bool = True, chunk_size: int | None = None) -> SweepResult:
    """Run a robustness sweep, streaming one row per run to `out`; resumable.

    Parameters
    ----------
    grid : SweepGrid
        The points to run.
    executor : concurrent.futures.Executor, optional
        Where runs execute. Default: a local `ProcessPoolExecutor` with
        `workers` processes (all cores). Any Executor works, e.g. dask's
        ``Client(LocalCluster()).get_executor()``. An executor passed in is
        not shut down.
    out : path
        JSON-lines result file. Points already in it are not rerun.
    runner : callable, optional
        ``runner(point) -> dict`` of metrics for one point; must be picklable
        for process pools. Default: the paper's closed loop on the compiled
        engine, points that share a controller and a horizon batched by
        `flexctl.runner.run_points` (a row does not depend on its chunk).
    workers : int, optional
        Size of the default process pool (``max_workers=``, its old name, is
        a deprecated alias).
    progress : bool
        Show a progress bar on standard error.
    chunk_size : int, optional
        Points per task of the default runner (one engine batch each); default:
        enough tasks to keep every worker busy, at most 32 points a task.
        Rows are still written, fsync'ed, one per run as chunks finish.

    Returns
    -------
    SweepResult
        One row per grid point, in grid order.
    """
    if not isinstance(grid, SweepGrid):
        raise ValueError(f"grid must be a SweepGrid, got {type(grid).__name__}")
    if executor is not None and not isinstance(executor, Executor):
        raise ValueError(f"executor must be a concurrent.futures.Executor, got {type(executor).__name__}")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)
                                or workers < 1):
        raise ValueError(f"workers must be an int >= 1, got {workers!r}")
    if chunk_size is not None and (isinstance(chunk_size, bool) or not isinstance(chunk_size, int)
                                   or chunk_size < 1):
        raise ValueError(f"chunk_size must be an int >= 1, got {chunk_size!r}")
    batched = runner is None
    if batched:
        from .cases import group_key

        key: Callable | None = group_key
        run_chunk: Callable[[list[dict[str, Any]]], list[dict[str, Any]]] = _run_chunk
    else:
        run_chunk, key, chunk_size = functools.partial(_run_each, runner), None, 1
    points = grid.points()
    done, ran = stream_rows(points, run_chunk, out, executor=executor, workers=workers, progress=progress,
                            chunk_size=chunk_size, group=key, label="sweep",
                            note=lambda r: f"{r['controller']} sigma={r['sigma']:g}: {r['status']}")
    return SweepResult([done[p["key"]] for p in points], Path(out), ran=ran, skipped=len(points) - ran)


@renamed_keywords(max_workers="workers")
def stream_rows(points: Sequence[dict[str, Any]], run_chunk: Callable[[list[dict[str, Any]]], list[dict[str, Any]]],
                out: str | os.PathLike, executor: Executor | None = None, workers: int | None = None,
                progress: bool = True, chunk_size: int | None = None, group: Callable[[dict], Any] | None = None,
                label: str = "runs", note: Callable[[dict], str] | None = None, inline: bool = False
                ) -> tuple[dict[str, dict[str, Any]], int]:
    """The machinery of `sweep`, for any study: run the points not yet in `out`, one fsync'ed line per row.

    Each point is a dict with a unique ``key``; `run_chunk` maps a list of
    points to their rows (each with that ``key``) and must be picklable for
    process pools. Points that share ``group(point)`` are chunked together
    (`chunk_size` each; default: four tasks per worker, at most 32 points).
    Rows are appended to the JSON-lines file `out` as chunks finish (a
    truncated last line of an interrupted write is cut first), so an
    interrupted run loses nothing and a rerun skips the points found there.

    Parameters
    ----------
    executor : concurrent.futures.Executor, optional
        Where chunks run; default a `ProcessPoolExecutor` of `workers`
        (not used for ``inline=True``). An executor passed in is not shut down.
    inline : bool
        Run the chunks one after the other in this process (no executor).

    Returns
    -------
    (dict, int)
        Every row by key (found and new), and the number of points run now.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from flexctl.sweep import stream_rows
    >>> out = pathlib.Path(tempfile.mkdtemp()) / "rows.jsonl"
    >>> pts = [{"key": f"p{i}", "x": i} for i in range(3)]
    >>> square = lambda chunk: [{"key": p["key"], "y": p["x"] ** 2} for p in chunk]
    >>> rows, ran = stream_rows(pts, square, out, progress=False, inline=True)
    >>> ran, rows["p2"]["y"], stream_rows(pts, square, out, progress=False, inline=True)[1]
    (3, 4, 0)
    """
    if executor is not None and not isinstance(executor, Executor):
        raise ValueError(f"executor must be a concurrent.futures.Executor, got {type(executor).__name__}")
    if workers is not None and (not isinstance(workers, int) or workers < 1):
        raise ValueError(f"workers must be an int >= 1, got {workers!r}")
    if chunk_size is not None and (isinstance(chunk_size, bool) or not isinstance(chunk_size, int)
                                   or chunk_size < 1):
        raise ValueError(f"chunk_size must be an int >= 1, got {chunk_size!r}")
    path = Path(out)
    path.parent.mkdir(parents=True, exist_ok=True)
    truncate_partial_line(path)
    wanted = {p["key"] for p in points}
    done = {r["key"]: r for r in read_rows(path) if r.get("key") in wanted}
    pending = [p for p in points if p["key"] not in done]
    own = executor is None and not inline and pending
    if own:
        executor = ProcessPoolExecutor(max_workers=workers)
    n_workers = workers or os.cpu_count() or 1
    chunks = _chunks(pending, chunk_size or _auto_chunk(len(pending), n_workers), group)
    try:
        with open(path, "a", encoding="utf-8") as fh, \
                Progress(len(pending), label, enabled=progress and bool(pending)) as bar:
            if inline:
                results: Iterable = (run_chunk(c) for c in chunks)
            else:
                futures = [executor.submit(run_chunk, c) for c in chunks]
                results = (f.result() for f in as_completed(futures))
            for result in results:
                append_rows(fh, result)             # a chunk's rows arrive together: one fsync for them
                for row in result:
                    done[row["key"]] = row
                    bar.advance(note=note(row) if note else "")
    finally:
        if own:
            executor.shutdown(cancel_futures=True)
    return done, len(pending)


def _auto_chunk(n: int, workers: int) -> int:
    """Four tasks per worker (load balance), at most 32 runs per engine batch (memory)."""
    return max(1, min(32, math.ceil(n / (4 * workers))))


def _chunks(points: list[dict[str, Any]], size: int, group: Callable[[dict], Any] | None = None
            ) -> list[list[dict[str, Any]]]:
    """Consecutive chunks of points that share ``group(point)`` (e.g. a controller, a horizon and options)."""
    groups: dict[Any, list[dict[str, Any]]] = {}
    for p in points:
        groups.setdefault(group(p) if group else None, []).append(p)
    return [g[i:i + size] for g in groups.values() for i in range(0, len(g), size)]


def _run_chunk(points: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One engine batch of points; if the batch fails, each point runs alone (error rows per point)."""
    from .cases import run_point, run_points

    t0 = time.perf_counter()
    try:
        results = run_points(points, threads=1)     # the sweep's workers are the processes
    except Exception:  # noqa: BLE001 - fall back to per-point runs, which record their own errors
        return [_run_one(run_point, p) for p in points]
    each = (time.perf_counter() - t0) / len(points)
    return [_row(p, dict(m), each) for p, m in zip(points, results)]


def _row(point: dict[str, Any], metrics: dict[str, Any], elapsed: float) -> dict[str, Any]:
    status = metrics.pop("status", "ok")
    message = metrics.pop("message", "")
    row = {k: point[k] for k in (*_AXES, "t_end", "key")}
    row.update(status=status, message=message, elapsed_s=elapsed)
    row.update({k: _jsonable(v) for k, v in metrics.items()})
    return row


def _run_each(runner: Callable[[dict[str, Any]], dict[str, Any]], points: list[dict[str, Any]]
              ) -> list[dict[str, Any]]:
    return [_run_one(runner, p) for p in points]


def _run_one(runner: Callable[[dict[str, Any]], dict[str, Any]], point: dict[str, Any]) -> dict[str, Any]:
    """Run one point; an exception becomes a row with status "error", never a dead sweep."""
    t0 = time.perf_counter()
    try:
        metrics = dict(runner(point))
    except Exception as exc:  # noqa: BLE001 - recorded in the row, the sweep goes on
        metrics = {"status": "error", "message": f"{type(exc).__name__}: {exc}"}
    return _row(point, metrics, time.perf_counter() - t0)


def _jsonable(v: Any) -> Any:
    if isinstance(v, (np.floating, float)):
        v = float(v)
        return v if math.isfinite(v) else None
    if isinstance(v, np.integer):
        return int(v)
    if isinstance(v, np.bool_):
        return bool(v)
    return v


def _numeric_metrics(rows: Sequence[dict[str, Any]]) -> list[str]:
    skip = set(_AXES) | {"t_end", "key", "status", "message", "elapsed_s"}
    names: dict[str, None] = {}
    for r in rows:
        for k, v in r.items():
            if k not in skip and isinstance(v, (int, float)) and not isinstance(v, bool):
                names[k] = None
    return list(names)


def summarize(rows: Sequence[dict[str, Any]], metrics: Sequence[str] | None = None) -> list[dict[str, Any]]:
    """Per controller x sigma x (mp, ei_scale): run count, divergence rate, p10/median/p90.

    Percentiles are over the runs that did not diverge.
    """
    metrics = list(metrics) if metrics is not None else _numeric_metrics(rows)
    present = {k for r in rows for k in r}
    if present and any(r.get("status") != "error" for r in rows):     # error rows carry no metrics
        unknown = [m for m in metrics if m not in present]
        if unknown:            # would be an all-NaN column, silently
            raise ValueError(f"metrics: no row has {unknown[0]!r} (the rows have: "
                             f"{', '.join(_numeric_metrics(rows)) or 'no metrics'})")
    groups: dict[tuple, list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault((r["controller"], r["sigma"], r["mp"], r["ei_scale"]), []).append(r)
    table = []
    for (c, s, mp, ei), rs in groups.items():
        ok = [r for r in rs if r["status"] == "ok"]
        entry = {"controller": c, "sigma": s, "mp": mp, "ei_scale": ei, "runs": len(rs),
                 "diverged_rate": sum(r["status"] == "diverged" for r in rs) / len(rs),
                 "errors": sum(r["status"] == "error" for r in rs)}
        for m in metrics:
            vals = np.array([r[m] for r in ok if isinstance(r.get(m), (int, float))], dtype=float)
            p10, p50, p90 = np.percentile(vals, [10, 50, 90]) if vals.size else (np.nan,) * 3
            entry.update({f"{m}_p10": p10, f"{m}_median": p50, f"{m}_p90": p90})
        table.append(entry)
    return table


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return "nan" if math.isnan(v) else f"{v:.4g}"
    return str(v)


def _markdown(table: Sequence[dict[str, Any]]) -> str:
    if not table:
        return "(no rows)"
    cols = list(table[0])
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    lines += ["| " + " | ".join(_fmt(r[c]) for c in cols) + " |" for r in table]
    return "\n".join(lines)


def _csv(table: Sequence[dict[str, Any]]) -> str:
    if not table:
        return ""
    cols = list(table[0])
    return "\n".join([",".join(cols)] + [",".join(_fmt(r[c]) for c in cols) for r in table]) + "\n"


def plot_robustness(table: Sequence[dict[str, Any]], path: str | os.PathLike, metric: str | None = None) -> Path:
    """Median and p10-p90 band of one metric against sigma per controller, plus divergence rate."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    names = sorted({k[:-7] for r in table for k in r if k.endswith("_median")})
    if metric is not None and metric not in names:
        raise ValueError(f"metric {metric!r} is not in the summary (it has: {', '.join(names)})")
    metric = metric or ("rms_position_error" if "rms_position_error" in names else (names[0] if names else None))
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4))
    styles = ("-", "--", ":", "-.")
    series = 0                                  # one colour per controller x mismatch, a line style per mismatch
    for c in sorted({r["controller"] for r in table}):
        rs = sorted((r for r in table if r["controller"] == c), key=lambda r: r["sigma"])
        for j, (mp, ei) in enumerate(sorted({(r["mp"], r["ei_scale"]) for r in rs})):
            i, series = series, series + 1
            ls = styles[j % len(styles)]
            sub = [r for r in rs if (r["mp"], r["ei_scale"]) == (mp, ei)]
            sig = [r["sigma"] for r in sub]
            label = f"{c} (mp={mp:g}, EI x{ei:g})"
            if metric:
                med = [r[f"{metric}_median"] for r in sub]
                ax1.plot(sig, med, marker="o", ls=ls, color=f"C{i % 10}", label=label)
                ax1.fill_between(sig, [r[f"{metric}_p10"] for r in sub], [r[f"{metric}_p90"] for r in sub],
                                 color=f"C{i % 10}", alpha=0.15)
            ax2.plot(sig, [100 * r["diverged_rate"] for r in sub], marker="s", ls=ls, color=f"C{i % 10}", label=label)
    ax1.set_xlabel("sigma (paper's axis)")
    ax1.set_ylabel(f"{metric} (median, p10-p90)" if metric else "no metric")
    ax1.set_yscale("log")
    ax2.set_xlabel("sigma (paper's axis)")
    ax2.set_ylabel("diverged runs [%]")
    for ax in (ax1, ax2):
        ax.grid(True, alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
        else:
            ax.text(0.5, 0.5, "no finished runs to plot", transform=ax.transAxes, ha="center", va="center")
    fig.suptitle("Robustness sweep")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)
