"""Figures of closed-loop results: position error, tip deflection and torque; the tip's path.

`plot_result` draws one or more runs of a `flexctl.loops.LoopResult` or
`flexctl.loops.BatchResult` (the ``plot`` method of both); `plot_tip_path`
the end effector's x-y path. The helpers (`envelope`, `chatters`,
`draw_signal`, `mark_divergence`, `short_reason`) draw a chattering signal
as a band and mark where a run diverged; the paper's figures use them too.
All are re-exported by `flexctl.results`.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from .outcome import divergence_reason, result_kind

__all__ = ["envelope", "chatters", "draw_signal", "short_reason", "mark_divergence", "plot_result",
           "plot_tip_path"]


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
    if result_kind(result) == "BatchResult":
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

    kind = result_kind(result)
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
        kind = result_kind(result)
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
