"""Save, measure and display closed-loop results (the file format, metrics, python-control views).

The code behind the methods of `flexctl.loops.LoopResult` (one run through
python-control) and `flexctl.loops.BatchResult` (many runs through the fast
path): ``save``/``load`` (one ``.npz`` file: the arrays plus a JSON
metadata record with the gains, seed and package versions), ``metrics``,
a short ``repr`` and ``_repr_html_`` for Jupyter. The figures are in
`flexctl.sim.plots`, the result types and ``load`` in `flexctl.sim.records`.

Signals are named as the blocks name them, 0-based: ``tau[0]``,
``theta[1]``, ``tip_deflection[0]``; figure labels use the same indices
(:math:`\\tau_0`, :math:`\\theta_1`).

Examples
--------
>>> from flexctl.sim.records import LoopResult
>>> from flexctl.sim.result_io import result_repr
>>> result_repr(LoopResult("ok"))
"LoopResult('ok', no response)"
"""

from __future__ import annotations

import dataclasses
import html
import json
import math
import os
import platform
import time
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from .outcome import divergence_reason, result_kind

__all__ = ["save_result", "META_KEY", "FORMAT_VERSION", "result_metrics", "time_response", "result_to_pandas",
           "control_plot", "result_repr", "result_html"]

#: Version of the ``.npz`` layout written by `save_result`; `META_KEY` holds its JSON record.
FORMAT_VERSION = 1

META_KEY = "__metadata__"


# ------------------------------------------------------------------ helpers
def _versions() -> dict[str, str]:
    import control
    import scipy

    from .._version import __version__

    return {"flexctl": __version__, "numpy": np.__version__, "scipy": scipy.__version__,
            "control": control.__version__, "python": platform.python_version()}


def _plain(v: Any) -> Any:
    """JSON-ready copy of metadata (arrays to lists, non-finite floats to strings)."""
    if isinstance(v, dict):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if isinstance(v, np.ndarray):
        return _plain(v.tolist())
    if isinstance(v, (np.bool_, bool)):
        return bool(v)
    if isinstance(v, (np.integer, int)):
        return int(v)
    if isinstance(v, (np.floating, float)):
        v = float(v)
        return v if math.isfinite(v) else str(v)
    if v is None or isinstance(v, str):
        return v
    return repr(v)


def _atomic_savez(path: Path, arrays: dict[str, np.ndarray]) -> None:
    tmp = path.with_name(path.name + ".part")
    try:
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, **arrays)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


# ---------------------------------------------------------------- save/load
def save_result(result: Any, path: str | os.PathLike, metadata: dict[str, Any] | None = None) -> Path:
    """Write a `LoopResult` or `BatchResult` to one ``.npz`` file.

    The file holds every array of the result and a JSON record: the kind of
    result, `metadata` (e.g. gains, seed, sigma), the versions of flexctl,
    numpy, scipy, python-control and Python, and the time of saving. The
    file is written to a temporary name and renamed, so an interrupted save
    leaves no half-written file.

    Parameters
    ----------
    result : LoopResult or BatchResult
        The result (a diverged `LoopResult` without response saves its
        status and message only).
    path : path-like
        Must end in ``.npz``; parent folders are created.
    metadata : dict, optional
        JSON-ready information to keep with the arrays; merged over the
        result's own ``metadata`` attribute if it has one.

    Returns
    -------
    pathlib.Path
        The file written.

    Raises
    ------
    ValueError
        For a path without the ``.npz`` suffix or a result of another type.
    """
    kind = result_kind(result)
    path = Path(path)
    if path.suffix != ".npz":
        raise ValueError(f"path must end in .npz, got {str(path)!r}")
    if metadata is not None and not isinstance(metadata, dict):
        raise ValueError(f"metadata must be a dict, got {type(metadata).__name__}")
    user = {**getattr(result, "metadata", {}), **(metadata or {})}
    arrays: dict[str, np.ndarray] = {}
    record: dict[str, Any] = {"format": FORMAT_VERSION, "kind": kind, "metadata": _plain(user),
                              "versions": _versions(), "saved": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
    if kind == "BatchResult":
        lists, nones = [], []
        for f in dataclasses.fields(result):
            v = getattr(result, f.name)
            if v is None:
                nones.append(f.name)
            elif isinstance(v, (list, tuple)):
                lists.append(f.name)
                arrays[f.name] = np.asarray(v, dtype=str) if all(isinstance(x, str) for x in v) else np.asarray(v)
            else:
                arrays[f.name] = np.asarray(v)
        record.update(lists=lists, nones=nones)
    else:
        record.update(status=result.status, message=result.message)
        r = result.response
        if r is not None:
            arrays.update(time=np.asarray(r.time), outputs=np.asarray(r.outputs),
                          states=np.asarray(r.states), inputs=np.asarray(r.inputs))
            record.update(output_labels=list(r.output_labels), state_labels=list(r.state_labels),
                          input_labels=list(r.input_labels), sysname=r.sysname,
                          params=_plain(dict(getattr(r, "params", None) or {})),
                          success=bool(r.success), solver_message=r.message)
    arrays[META_KEY] = np.asarray(json.dumps(record))
    path.parent.mkdir(parents=True, exist_ok=True)
    _atomic_savez(path, arrays)
    return path


# ------------------------------------------------- python-control conventions
#: Signals of a `BatchResult` in `time_response` order: the order of `flexctl.loops.closed_loop`'s
#: outputs (plant, reference, controller), restricted to those the fast path records.
BATCH_SIGNALS = ("theta", "dtheta", "delta", "ddelta", "tip_deflection", "theta_d", "dtheta_d", "tau", "s")


def time_response(result: Any, squeeze: bool | None = None) -> Any:
    """The result as a `control.TimeResponseData`: ``.time``, ``.outputs``, ``.states``, named signals.

    A `LoopResult` gives its own response (one trace: arrays indexed
    (signal, time)). A `BatchResult` gives one trace per run, indexed
    (signal, run, time) as python-control holds several traces, with the
    names of `flexctl.loops.closed_loop`'s outputs (``theta[0]``, ...,
    ``theta_d[1]``, ``tau[0]``, ``s[1]``; the reference has the run axis like
    every signal); its states are the plant's ``[q, q']``; it has no inputs
    (the batch does not keep the disturbance).

    Parameters
    ----------
    result : LoopResult or BatchResult
    squeeze : bool, optional
        python-control's `squeeze`: True drops the run axis of a one-run batch.

    Examples
    --------
    >>> import numpy as np
    >>> from flexctl.controllers import smc
    >>> from flexctl.loops import simulate_batch
    >>> from flexctl.results import time_response
    >>> T = np.arange(0, 0.1, 1e-3)
    >>> r = time_response(simulate_batch(smc(), T, np.zeros((3, 2, T.size))))
    >>> r.outputs.shape, r.outputs["theta[0]"].shape, r.output_labels[-1]
    ((22, 3, 100), (3, 100), 's[1]')
    """
    import control as ct

    from ..blocks.plant import plant_signals

    if result_kind(result) == "LoopResult":
        if result.response is None:
            raise ValueError(f"the run diverged inside python-control and has no response ({result.message})")
        return result.response(squeeze=squeeze)
    nb, nt = np.shape(result.theta)[:2]
    arrays = {k: np.broadcast_to(np.asarray(getattr(result, k), dtype=float),
                                 (nb, nt, np.shape(getattr(result, k))[-1])) for k in BATCH_SIGNALS}
    names = [f"{k}[{i}]" for k in BATCH_SIGNALS for i in range(arrays[k].shape[-1])]
    y = np.concatenate([np.moveaxis(arrays[k], -1, 0) for k in BATCH_SIGNALS])
    x = np.concatenate([np.moveaxis(arrays[k], -1, 0) for k in ("theta", "delta", "dtheta", "ddelta")])
    n, nd = arrays["theta"].shape[-1], arrays["delta"].shape[-1]
    counts = tuple(nd // n + (1 if i < nd % n else 0) for i in range(n))   # the names depend on nd only
    return ct.TimeResponseData(np.asarray(result.t, dtype=float), y, x, None, output_labels=names,
                               state_labels=plant_signals(counts, n).names("states"),
                               multi_trace=True, trace_labels=[f"run {i}" for i in range(nb)], squeeze=squeeze,
                               issiso=False,
                               sysname="batch", plot_inputs=False)


def result_to_pandas(result: Any) -> Any:
    """The result as a `pandas.DataFrame` (`control.TimeResponseData.to_pandas`: a ``time`` column, a
    ``trace`` column for a batch, one column per signal).

    Raises
    ------
    ImportError
        Without pandas, which flexctl does not depend on (``pip install pandas``).
    """
    try:
        import pandas  # noqa: F401
    except ImportError:
        raise ImportError("to_pandas needs pandas, which flexctl does not install: pip install pandas") from None
    return time_response(result).to_pandas()


def control_plot(fig: Any, axes: Sequence[Any]) -> Any:
    """A `control.ControlPlot` for a figure drawn by flexctl: ``.figure``, ``.axes`` (one column),
    ``.lines`` (the lines of each axes) and ``.legend``."""
    import control as ct

    n = len(axes)
    ax_arr, lines, legends = (np.empty((n, 1), dtype=object) for _ in range(3))
    for i, ax in enumerate(axes):
        ax_arr[i, 0], lines[i, 0], legends[i, 0] = ax, list(ax.get_lines()), ax.get_legend()
    return ct.ControlPlot(lines, ax_arr, fig, legends)


# ------------------------------------------------------------------ metrics
def _move(theta0: Any, thetaF: Any, tf: Any) -> tuple[Any, Any, float]:
    """The reference move: the arguments given, else the eq. 41 defaults 0 -> 0.5 rad in 3 s."""
    return (0.0 if theta0 is None else theta0, 0.5 if thetaF is None else thetaF,
            3.0 if tf is None else float(np.max(tf)))


def result_metrics(result: Any, theta0: Any = None, thetaF: Any = None, tf: float | None = None):
    """Metrics of a run (`flexctl.metrics.compute_metrics`).

    Parameters
    ----------
    result : LoopResult or BatchResult
        A run of a loop with a ``theta_d`` reference (`flexctl.loops.closed_loop`,
        `flexctl.loops.simulate_batch`).
    theta0, thetaF, tf : float or array_like, optional
        The move of the loop's reference. Default: 0 -> 0.5 rad in 3 s, the
        defaults of `flexctl.reference.reference` and `simulate_batch`.

    Returns
    -------
    Metrics or list of Metrics
        One `Metrics` for a `LoopResult`, one per run for a `BatchResult`.
    """
    from .metrics import Trajectory, compute_metrics

    kind = result_kind(result)
    th0, thF, t_f = _move(theta0, thetaF, tf)
    if kind == "BatchResult":
        return [compute_metrics(Trajectory.from_batch(result, i), th0, thF, t_f) for i in range(len(result.theta))]
    T = getattr(result, "metadata", {}).get("T")
    return compute_metrics(Trajectory.from_response(result, T), th0, thF, t_f)


# ------------------------------------------------------------------ display
def _batch_summary(b: Any) -> tuple[int, int, int, float, float, int]:
    nb, nt = int(np.shape(b.theta)[0]), int(np.size(b.t))
    t0 = float(b.t[0]) if nt else math.nan
    t1 = float(b.t[-1]) if nt else math.nan
    return nb, nt, int(np.sum(b.diverged)), t0, t1, int(np.shape(b.delta)[-1])


def result_repr(result: Any) -> str:
    """A one-line description of a result (sizes and status, never the arrays)."""
    if result_kind(result) == "BatchResult":
        nb, nt, nd, t0, t1, nq = _batch_summary(result)
        return (f"BatchResult({nb} run{'s' if nb != 1 else ''} x {nt} samples, t = {t0:g} .. {t1:g} s, "
                f"{nd} diverged, {nq} modal coordinates)")
    r = result.response
    span = "no response" if r is None else f"{np.size(r.time)} samples, t = {r.time[0]:g} .. {r.time[-1]:g} s"
    why = f", {result.message!r}" if result.message else ""
    return f"LoopResult({result.status!r}, {span}{why})"


def result_html(result: Any) -> str:
    """An HTML table describing a result, for Jupyter's ``_repr_html_``."""
    rows: list[tuple[str, str]] = []
    if result_kind(result) == "BatchResult":
        nb, nt, nd, t0, t1, nq = _batch_summary(result)
        rows += [("runs", str(nb)), ("samples", f"{nt} (t = {t0:g} .. {t1:g} s)"), ("diverged", f"{nd}/{nb}"),
                 ("modal coordinates", str(nq))]
        for i in np.flatnonzero(np.asarray(result.diverged))[:5]:
            rows.append((f"run {i}", divergence_reason(result, int(i))))
        title = "BatchResult"
    else:
        r = result.response
        rows += [("status", result.status)]
        if result.message:
            rows.append(("message", result.message))
        if r is not None:
            rows += [("samples", f"{np.size(r.time)} (t = {r.time[0]:g} .. {r.time[-1]:g} s)"),
                     ("outputs", ", ".join(list(r.output_labels)[:8]) + (" ..." if len(r.output_labels) > 8 else ""))]
        title = "LoopResult"
    meta = getattr(result, "metadata", {})
    for k in ("controller", "sigma", "seed"):
        if k in meta:
            rows.append((k, str(meta[k])))
    body = "".join(f"<tr><th style='text-align:left'>{html.escape(k)}</th><td>{html.escape(v)}</td></tr>"
                   for k, v in rows)
    return f"<table><caption><b>{title}</b></caption>{body}</table>"
