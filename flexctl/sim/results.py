"""Save, load, measure, plot and display closed-loop results.

The code behind the methods of `flexctl.loops.LoopResult` (one run through
python-control) and `flexctl.loops.BatchResult` (many runs through the fast
path): ``save``/``load`` (one ``.npz`` file: the arrays plus a JSON
metadata record with the gains, seed and package versions), ``metrics``,
``plot``, a short ``repr`` and ``_repr_html_`` for Jupyter, and
`plot_tip_path`, the end effector's x-y path.

Signals are named as the blocks name them, 0-based: ``tau[0]``,
``theta[1]``, ``tip_deflection[0]``; figure labels use the same indices
(:math:`\\tau_0`, :math:`\\theta_1`).

Examples
--------
>>> import tempfile, pathlib
>>> import numpy as np
>>> from flexctl.controllers import smc
>>> from flexctl.loops import simulate_batch
>>> from flexctl.results import load_result
>>> T = np.arange(0, 0.2, 1e-3)
>>> b = simulate_batch(smc(), T, np.zeros((2, 2, T.size)))
>>> path = b.save(pathlib.Path(tempfile.mkdtemp()) / "runs.npz", metadata={"seed": 0})
>>> again = load_result(path)
>>> bool(np.array_equal(again.theta, b.theta, equal_nan=True)), again.metadata["seed"]
(True, 0)
>>> again
BatchResult(2 runs x 200 samples, t = 0 .. 0.199 s, 0 diverged, 4 modal coordinates)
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

__all__ = ["save_result", "load_result", "result_metrics", "plot_result", "plot_tip_path", "time_response",
           "result_to_pandas", "control_plot",
           "result_repr", "result_html", "envelope", "chatters", "draw_signal", "mark_divergence", "short_reason",
           "divergence_reason", "FORMAT_VERSION"]

#: Version of the ``.npz`` layout written by `save_result`.
FORMAT_VERSION = 1

_META_KEY = "__metadata__"


# ------------------------------------------------------------------ helpers
def _kind(result: Any) -> str:
    from .loops import BatchResult, LoopResult

    if isinstance(result, BatchResult):
        return "BatchResult"
    if isinstance(result, LoopResult):
        return "LoopResult"
    raise ValueError(f"result must be a LoopResult or a BatchResult, got {type(result).__name__}")


def _versions() -> dict[str, str]:
    import control
    import scipy

    from .. import __version__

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
    kind = _kind(result)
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
    arrays[_META_KEY] = np.asarray(json.dumps(record))
    path.parent.mkdir(parents=True, exist_ok=True)
    _atomic_savez(path, arrays)
    return path


def load_result(path: str | os.PathLike) -> Any:
    """Read a result written by `save_result`.

    Returns
    -------
    LoopResult or BatchResult
        With a ``metadata`` attribute: the dict given to `save_result`, plus
        ``"versions"`` (of the saving session) and ``"saved"``.

    Raises
    ------
    ValueError
        If the file is not a flexctl result file.
    FileNotFoundError
        If there is no such file.
    """
    import control as ct

    from .loops import BatchResult, LoopResult

    path = Path(path)
    try:
        data = np.load(path, allow_pickle=False)
    except (OSError, ValueError) as exc:
        if not path.exists():
            raise FileNotFoundError(f"no result file {str(path)!r}") from None
        raise ValueError(f"{str(path)!r} is not a flexctl result file ({exc})") from None
    with data:
        if _META_KEY not in data.files:
            raise ValueError(f"{str(path)!r} is not a flexctl result file (no metadata record)")
        record = json.loads(str(data[_META_KEY]))
        arrays = {k: data[k] for k in data.files if k != _META_KEY}
    meta = {**record.get("metadata", {}), "versions": record.get("versions", {}), "saved": record.get("saved")}
    if record.get("kind") == "BatchResult":
        names = {f.name for f in dataclasses.fields(BatchResult)}
        kw: dict[str, Any] = {k: v for k, v in arrays.items() if k in names}
        for k in record.get("lists", []):
            if k in kw:
                kw[k] = kw[k].tolist()
        for k in record.get("nones", []):
            if k in names:
                kw[k] = None
        result = BatchResult(**kw)
    elif record.get("kind") == "LoopResult":
        response = None
        if "time" in arrays:
            response = ct.TimeResponseData(
                arrays["time"], arrays["outputs"], arrays["states"], arrays["inputs"],
                output_labels=record["output_labels"], state_labels=record["state_labels"],
                input_labels=record["input_labels"], sysname=record.get("sysname"),
                params=record.get("params"), success=record.get("success", True),
                message=record.get("solver_message"))
        result = LoopResult(record["status"], response, record.get("message", ""))
    else:
        raise ValueError(f"{str(path)!r}: unknown result kind {record.get('kind')!r}")
    result.metadata = meta
    return result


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

    if _kind(result) == "LoopResult":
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

    kind = _kind(result)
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
    if _kind(result) == "BatchResult":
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
    if _kind(result) == "BatchResult":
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


def divergence_reason(result: Any, run: int = 0) -> str:
    """Why run `run` diverged, or ``""`` if it did not.

    Uses the result's per-run ``message`` when the engine records one;
    otherwise states what the fast path checks (model validity range, finite
    state and torque).
    """
    if _kind(result) == "LoopResult":
        return result.message if result.diverged else ""
    if not bool(np.asarray(result.diverged)[run]):
        return ""
    msgs = getattr(result, "message", None)
    if msgs is not None and len(msgs) > run and msgs[run]:
        return str(msgs[run])
    return "left the model's validity range or went non-finite"


# ----------------------------------------------------------------- plotting
def envelope(t: np.ndarray, x: np.ndarray, bins: int = 400) -> tuple[np.ndarray, ...]:
    """Running min, mean and max of `x` over `bins` windows: the band to draw for a chattering signal.

    Returns
    -------
    t_mid, lo, mean, hi : ndarray, shape (bins,)
        NaN where a window holds no finite sample.

    Examples
    --------
    >>> import numpy as np
    >>> from flexctl.results import envelope
    >>> t = np.arange(1000.0)
    >>> tm, lo, mean, hi = envelope(t, (-1.0) ** t, bins=10)
    >>> float(lo[0]), float(mean[0]), float(hi[0])
    (-1.0, 0.0, 1.0)
    """
    t, x = np.asarray(t, dtype=float), np.asarray(x, dtype=float)
    if t.shape != x.shape or t.ndim != 1:
        raise ValueError(f"t and x must be 1-D of the same shape, got {t.shape} and {x.shape}")
    if isinstance(bins, bool) or not isinstance(bins, int) or bins < 1:
        raise ValueError(f"bins must be an int >= 1, got {bins!r}")
    bins = min(bins, t.size)
    edges = np.linspace(0, t.size, bins + 1).astype(int)
    out = np.full((4, bins), np.nan)
    with np.errstate(all="ignore"):
        for k in range(bins):
            seg, ts = x[edges[k]:edges[k + 1]], t[edges[k]:edges[k + 1]]
            ok = np.isfinite(seg)
            out[0, k] = ts.mean() if ts.size else np.nan
            if ok.any():
                out[1, k], out[2, k], out[3, k] = seg[ok].min(), seg[ok].mean(), seg[ok].max()
    return tuple(out)


def chatters(x: np.ndarray) -> bool:
    """Whether a sampled signal chatters: its increments change sign at more than 20 % of the samples."""
    d = np.diff(np.asarray(x, dtype=float))
    d = d[np.isfinite(d) & (d != 0)]
    return d.size > 200 and float(np.mean(np.sign(d[1:]) != np.sign(d[:-1]))) > 0.2


def draw_signal(ax: Any, t: np.ndarray, x: np.ndarray, color: str, label: str, compact: bool = False,
                **kw: Any) -> None:
    """A line, or, if it chatters (`chatters`), its min-max band and window mean.

    The band and the mean are labelled ``"<label> (min-max band)"`` and ``"<label> (window mean)"``;
    with `compact`, the mean line alone carries `label` (one legend entry per signal, whether it
    chatters or not; say in the caption what the band is). `kw` (``ls``, ``lw``, ...) styles the line.
    """
    if chatters(x):
        tm, lo, mean, hi = envelope(t, x)
        ax.fill_between(tm, lo, hi, color=color, alpha=0.25, lw=0,
                        label=f"_{label} (min-max band)" if compact else f"{label} (min-max band)")
        ax.plot(tm, mean, color=color, **{"lw": 1.2, **kw}, label=label if compact else f"{label} (window mean)")
    else:
        ax.plot(t, x, color=color, label=label, **kw)


def short_reason(message: str, limit: int = 60) -> str:
    """The gist of a divergence message, for a plot: ``"FlexibleArm: tip deflection beyond ...: tip_deflection[0] = ..."``
    becomes ``"tip deflections beyond ..."``.

    Examples
    --------
    >>> from flexctl.results import short_reason
    >>> short_reason("FlexibleArm: tip deflections beyond the model's range: tip_deflection[0] = 0.1 m")
    "tip deflections beyond the model's range"
    """
    text = str(message).strip()
    head, sep, rest = text.partition(": ")
    if sep and head.replace("_", "").isalnum() and head[:1].isupper() and " " not in head:
        text = rest                                  # drop a "ClassName: " prefix
    text = text.split(": ")[0].split("; ")[0]
    return text if len(text) <= limit else text[:limit - 3].rstrip() + "..."


def mark_divergence(ax: Any, t: np.ndarray, x: np.ndarray, reason: str, color: str = "C3",
                    label: bool = True, slot: int = 0, who: str = "") -> None:
    """Mark where a run stops: a dotted vertical line, a cross on each curve of `x` at its last finite
    sample, and (`label`) a note ``"<who> diverged at t = ... s: <short_reason(reason)>"``.

    `x` is one curve (nt,) or several (nt, k) drawn against `t`. The note is wrapped to the width of
    `ax` and placed inside it, in its top-left corner; the notes of several runs in the same axes
    stack downwards (`slot` is accepted for compatibility, the stacking is automatic).

    Examples
    --------
    >>> import numpy as np, matplotlib.pyplot as plt
    >>> from flexctl.results import mark_divergence
    >>> t = np.linspace(0, 1, 11); x = np.where(t <= 0.5, t, np.nan)
    >>> fig, ax = plt.subplots(); _ = ax.plot(t, x)
    >>> mark_divergence(ax, t, x, "FlexibleArm: tip deflection beyond the model's range: w = 0.1 m")
    >>> ax.texts[0].get_text().replace("\\n", " ")              # wrapped to the axes' width
    "diverged at t = 0.5 s: tip deflection beyond the model's range"
    >>> [float(v) for v in ax.lines[-1].get_xydata()[0]]       # the cross sits on the curve's end
    [0.5, 0.5]
    >>> plt.close(fig)
    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    cols = x.reshape(t.size, -1) if x.ndim > 1 else x[:, None]
    alive = np.flatnonzero(np.isfinite(cols).any(axis=1))
    t_end = float(t[alive[-1]]) if alive.size else float(t[0])
    ax.axvline(t_end, color=color, ls=":", lw=1.2)
    for c in range(cols.shape[1]):
        finite = np.flatnonzero(np.isfinite(cols[:, c]))
        if finite.size:
            ax.plot([t[finite[-1]]], [cols[finite[-1], c]], "x", color=color, ms=8, mew=2)
    if label:
        _note(ax, f"{who + ' ' if who else ''}diverged at t = {t_end:.3g} s: {short_reason(reason)}", color)


_NOTE_FONT = 7.0


def _note(ax: Any, text: str, color: str) -> None:
    """A boxed note inside `ax`'s top-left corner, wrapped to its width, below the notes already there."""
    import textwrap

    fig = ax.figure
    width_pt = fig.get_figwidth() * 72.0 * ax.get_position().width
    chars = max(20, int(0.7 * width_pt / (0.6 * _NOTE_FONT)))     # DejaVu Sans: about 0.55 em per character
    lines = textwrap.wrap(text, chars, break_on_hyphens=False) or [""]
    offset = getattr(ax, "_flexctl_note_offset", 4.0)
    ann = ax.annotate("\n".join(lines), xy=(0.0, 1.0), xycoords="axes fraction", xytext=(6.0, -offset),
                      textcoords="offset points", ha="left", va="top", fontsize=_NOTE_FONT, color=color,
                      bbox=dict(boxstyle="round", fc="white", ec=color, alpha=0.9), zorder=10,
                      annotation_clip=False)
    ann.set_in_layout(False)
    ax._flexctl_note_offset = offset + len(lines) * 1.2 * _NOTE_FONT + 2 * 0.3 * _NOTE_FONT + 4.0


def _signals(result: Any, run: int) -> dict[str, np.ndarray]:
    """t and (nt, n) arrays of one run (n joints): theta, theta_d, tip_deflection, tau."""
    if _kind(result) == "BatchResult":
        return {"t": np.asarray(result.t), "theta": result.theta[run], "theta_d": np.asarray(result.theta_d),
                "tip_deflection": result.tip_deflection[run], "tau": result.tau[run]}
    r = result.response
    if r is None:
        raise ValueError(f"the run diverged inside python-control and has no response ({result.message})")
    out = {"t": np.asarray(r.time)}
    n = max(2, sum(1 for name in r.output_labels if name.startswith("theta[")))
    for b in ("theta", "theta_d", "tip_deflection", "tau"):
        names = [f"{b}[{i}]" for i in range(n)]
        if not all(n in r.output_labels for n in names):
            raise ValueError(f"the response has no {names[0]} output (it is not a closed_loop run)")
        out[b] = np.column_stack([np.asarray(r.outputs[n]) for n in names])
    return out


def _drawn(t: np.ndarray, x: np.ndarray) -> np.ndarray:
    """The columns of `x` as `draw_signal` draws them: NaN for a chattering one (drawn as a band, no curve end)."""
    return np.column_stack([np.full(len(t), np.nan) if chatters(c) else c for c in np.asarray(x, float).T])


def plot_result(result: Any, runs: Sequence[int] | None = None, title: str | None = None, axes: Any = None):
    """Position error, tip deflection and torque of a run against time.

    A chattering torque is drawn as its min-max band and window mean
    (`envelope`); a diverged run is marked where it stops, with the reason.

    Parameters
    ----------
    result : LoopResult or BatchResult
        A closed-loop run (outputs ``theta``, ``theta_d``, ``tip_deflection``, ``tau``).
    runs : sequence of int, optional
        Runs of a `BatchResult` to draw (default: the first 4).
    title : str, optional
        Figure title.
    axes : sequence of 3 matplotlib Axes, optional
        Where to draw; a new figure by default.

    Returns
    -------
    matplotlib.figure.Figure
        (The results' ``plot()`` method wraps it in a `control.ControlPlot`.)

    Examples
    --------
    >>> import numpy as np
    >>> from flexctl.controllers import smc
    >>> from flexctl.loops import simulate_batch
    >>> from flexctl.results import plot_result
    >>> T = np.arange(0, 0.5, 1e-3)
    >>> fig = plot_result(simulate_batch(smc(), T, np.zeros((2, T.size))), title="SMC")
    >>> [ax.get_ylabel() for ax in fig.axes]
    ['$e = \\\\theta - \\\\theta_d$ [rad]', 'tip deflection $w$ [mm]', 'torque $\\\\tau$ [N m]']
    """
    import matplotlib.pyplot as plt

    kind = _kind(result)
    if kind == "BatchResult":
        nb = int(np.shape(result.theta)[0])
        runs = list(range(min(nb, 4))) if runs is None else list(runs)
        bad = [r for r in runs if not (isinstance(r, (int, np.integer)) and 0 <= r < nb)]
        if bad or not runs:
            raise ValueError(f"runs must be indices in [0, {nb - 1}], got {runs!r}")
    else:
        runs = [0]
    if axes is None:
        fig, axes = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    else:
        if len(axes) != 3:
            raise ValueError(f"axes must hold 3 Axes, got {len(axes)}")
        fig = axes[0].figure
    styles = ["-", "--", "-.", ":"]
    for k, run in enumerate(runs):
        sig = _signals(result, run)
        t, suffix = sig["t"], (f", run {run}" if kind == "BatchResult" and len(runs) > 1 else "")
        e = sig["theta"] - sig["theta_d"]
        ls = styles[k % len(styles)]
        for i in range(e.shape[1]):
            c = f"C{i}"
            axes[0].plot(t, e[:, i], color=c, ls=ls, label=f"e[{i}] = theta[{i}] - theta_d[{i}]{suffix}")
            axes[1].plot(t, 1e3 * sig["tip_deflection"][:, i], color=c, ls=ls, label=f"tip_deflection[{i}]{suffix}")
            draw_signal(axes[2], t, sig["tau"][:, i], c, f"tau[{i}]{suffix}", ls=ls)
        reason = divergence_reason(result, run)
        if reason:          # a cross on each drawn curve, in its own panel's units
            for a, (ax, x) in enumerate(zip(axes, (e, 1e3 * sig["tip_deflection"], _drawn(t, sig["tau"])))):
                mark_divergence(ax, t, x, reason, label=a == 0, slot=k)
    axes[0].set_ylabel(r"$e = \theta - \theta_d$ [rad]")
    axes[1].set_ylabel(r"tip deflection $w$ [mm]")
    axes[2].set_ylabel(r"torque $\tau$ [N m]")
    axes[2].set_xlabel(r"$t$ [s]")
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


def plot_tip_path(result: Any, run: int = 0, arm: Any = None, ax: Any = None, every: int = 1):
    """The end effector's x-y path, with the arm drawn at the start and at the end.

    Parameters
    ----------
    result : LoopResult, BatchResult, control.TimeResponseData or array_like
        A run with the ``tip[0]``, ``tip[1]`` outputs (a plant or loop
        response), a `BatchResult` (the tip is computed from ``theta`` and
        ``delta`` with `arm`), or an array of shape (nt, 2) of tip positions.
    run : int
        Run of a `BatchResult`.
    arm : FlexibleArm or ArmParameters, optional
        The arm of a `BatchResult` (default: the De Luca & Siciliano arm).
    ax : matplotlib Axes, optional
        Where to draw.
    every : int
        Use every `every`-th sample (>= 1).

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> import numpy as np
    >>> import flexctl
    >>> from flexctl.controllers import smc
    >>> T = np.arange(0, 0.5, 1e-3)
    >>> b = flexctl.simulate_batch(smc(), T, np.zeros((2, T.size)))
    >>> fig = flexctl.plot_tip_path(b, every=10)
    >>> fig.axes[0].get_xlabel(), fig.axes[0].get_ylabel()
    ('tip[0] = $x_E$ [m]', 'tip[1] = $y_E$ [m]')
    """
    import matplotlib.pyplot as plt

    from ..model.arm import FlexibleArm
    from ..model.params import ArmParameters

    if isinstance(every, bool) or not isinstance(every, (int, np.integer)) or every < 1:
        raise ValueError(f"every must be an int >= 1, got {every!r}")
    if arm is None or isinstance(arm, ArmParameters):
        arm = FlexibleArm(arm)
    elif not isinstance(arm, FlexibleArm):
        raise ValueError(f"arm must be FlexibleArm, ArmParameters or None, got {type(arm).__name__}")
    q_first = q_last = None
    kind = None
    try:
        kind = _kind(result)
    except ValueError:
        pass
    if kind == "BatchResult":
        nb = int(np.shape(result.theta)[0])
        if isinstance(run, bool) or not isinstance(run, (int, np.integer)) or not 0 <= run < nb:
            raise ValueError(f"run must be an index in [0, {nb - 1}], got {run!r}")
        if np.shape(result.delta)[-1] != arm.n_delta:
            raise ValueError(f"arm has {arm.n_delta} modal coordinates, the result {np.shape(result.delta)[-1]}")
        q = np.concatenate([result.theta[run], result.delta[run]], axis=1)[::every]
        q = q[np.all(np.isfinite(q), axis=1)]
        xy = np.array([arm.link_tips(qk)[-1] for qk in q]).reshape(-1, 2)
        if len(q):
            q_first, q_last = q[0], q[-1]
    else:
        resp = result.response if kind == "LoopResult" else result
        if hasattr(resp, "outputs") and hasattr(resp, "output_labels"):
            if "tip[0]" not in resp.output_labels:
                raise ValueError("the response has no tip[0], tip[1] outputs")
            xy = np.column_stack([np.asarray(resp.outputs["tip[0]"]), np.asarray(resp.outputs["tip[1]"])])[::every]
        elif resp is None:
            raise ValueError(f"the run has no response ({result.message})")
        else:
            xy = np.asarray(result, dtype=float)
            if xy.ndim != 2 or xy.shape[1] != 2:
                raise ValueError(f"tip positions must have shape (nt, 2), got {xy.shape}")
            xy = xy[::every]
    if ax is None:
        fig, ax = plt.subplots(figsize=(6, 5))
    fig = ax.figure
    ax.plot(xy[:, 0], xy[:, 1], "C0-", lw=1.5, label="tip path")
    if len(xy):
        ax.plot(*xy[0], "go", label="start")
        ax.plot(*xy[-1], "rs", label="end")
    for q, style, name in ((q_first, "0.6", "arm at start"), (q_last, "0.2", "arm at end")):
        if q is not None:
            tips = arm.link_tips(q)
            pts = np.vstack([[0.0, 0.0], tips])
            ax.plot(pts[:, 0], pts[:, 1], "-o", color=style, lw=1, ms=3, label=name)
    ax.set_xlabel("tip[0] = $x_E$ [m]")
    ax.set_ylabel("tip[1] = $y_E$ [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("End-effector path")
    fig.tight_layout()
    return fig
