"""Convergence in the number of assumed modes on the paper's move, for both kinetic energies.

Does a two-mode model suffice? `mode_convergence` runs the paper's move
(eq. 41, 0 -> 0.5 rad on both joints in 3 s, sigma = 0) with 1 to 4 modes per
link, for every controller and for the first-order and the exact model.
Each controller's nominal model is the plant it drives (same model, same
modes): the study isolates the plant's resolution, not a model mismatch.

For every case it reports whether the run completed, and if not who failed
(`flexctl.robustness.runs.who_failed`: the model's validity range, the
actuator or the controller), checked by rerunning the case with the
controller sampled 4x faster: a run that then completes failed in the
sampled-data loop, even if it stopped at the model's range check
(`ConvergenceCase.verdict`). It also gives the largest tip deflection, the
precision, and the distance of theta(t) and of the tip deflections from the
4-mode run of the same model and controller.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from .._deprecate import renamed_keywords
from ..laws.registry import REGISTRY, make_block
from ..model.params import MAX_MODES, MODELS, ArmParameters

__all__ = ["ConvergenceCase", "ConvergenceResult", "mode_convergence", "CONVERGENCE_CONTROLLERS"]

#: Controllers of the study: key -> label, every controller of `flexctl.laws.registry` (untuned gains).
CONVERGENCE_CONTROLLERS = {k: e.label for k, e in REGISTRY.items()}
_TS = 1e-3


@dataclass(frozen=True)
class ConvergenceCase:
    """One run of the study.

    Attributes
    ----------
    model, n_modes, controller : str, int, str
        The case.
    completed : bool
        The run reached its horizon.
    t_stop : float
        When it stopped (NaN if it completed) [s].
    who_failed : str
        ``"model"``, ``"actuator"``, ``"controller"`` or ``""``.
    max_deflection : tuple of float
        Largest ``|w_i(l_i)| / l_i`` of each link over the run [-].
    precision : float
        ``max |theta_d - theta|`` over ``t >= tf + 1`` [rad] (NaN if stopped).
    d_theta, d_tip : float
        ``max_t |theta_n(t) - theta_4(t)|`` [rad] and ``max_t |w_n(t) - w_4(t)|`` [m]
        against the 4-mode run (NaN if either stopped).
    quarter_ts : bool or None
        For a stopped run: whether the same case completes with the controller
        sampled 4x faster (Ts / 4). True means the sampled-data loop, not the
        plant model, failed, even though the stop was the model's range check.
        None for a completed run.
    """

    model: str
    n_modes: int
    controller: str
    completed: bool
    t_stop: float
    who_failed: str
    max_deflection: tuple
    precision: float
    d_theta: float = math.nan
    d_tip: float = math.nan
    quarter_ts: bool | None = None

    @property
    def verdict(self) -> str:
        """Who failed, with the Ts / 4 check: ``"model"``, ``"controller (sampling)"``, ... or ``""``."""
        if self.completed:
            return ""
        if self.quarter_ts:
            return "controller (sampling)"
        return self.who_failed


@dataclass
class ConvergenceResult:
    """The cases of `mode_convergence` and the time series behind them."""

    cases: list
    t: np.ndarray
    series: dict = field(repr=False, default_factory=dict)   # (model, n, controller) -> (theta, tip)

    def table(self) -> str:
        """A markdown table, one row per case."""
        head = ("| model | modes | controller | completed | who failed (t) | max w/l link 0, 1 | precision [rad] "
                "| max Δθ vs 4 modes [rad] | max Δw vs 4 modes [mm] |\n|---|---|---|---|---|---|---|---|---|")
        rows = []
        for c in self.cases:
            stop = f"{c.verdict} ({c.t_stop:.2f} s)" if not c.completed else "—"
            w = ", ".join(f"{v:.1%}" for v in c.max_deflection)
            rows.append(f"| {c.model.replace('_', '-')} | {c.n_modes} | {CONVERGENCE_CONTROLLERS[c.controller]} "
                        f"| {'yes' if c.completed else 'no'} | {stop} | {w} | {_fmt(c.precision)} "
                        f"| {_fmt(c.d_theta)} | {_fmt(1e3 * c.d_tip)} |")
        return "\n".join([head] + rows)

    def plot(self, controller: str = "sta", axes: Any = None) -> Any:
        """Tip deflection of link 0 for 1-4 modes, one panel per model; returns the figure."""
        import matplotlib.pyplot as plt

        models = sorted({m for m, _, c in self.series if c == controller}, key=MODELS.index)
        if axes is None:
            fig, axes = plt.subplots(1, len(models), figsize=(5 * len(models), 3.4), sharey=True, squeeze=False)
            axes = axes[0]
        for ax, model in zip(np.atleast_1d(axes), models):
            for (m, n, c), (_, tip) in sorted(self.series.items()):
                if m == model and c == controller:      # thinner and dashed with n: overlaps stay visible
                    ax.plot(self.t[:len(tip)], 1e3 * tip[:, 0], lw=2.6 - 0.4 * n,
                            ls=("-", "--", "-.", ":")[(n - 1) % 4], label=f"{n} mode{'s' * (n > 1)}")
            ax.set(title=f"{model.replace('_', '-')} model, {CONVERGENCE_CONTROLLERS[controller]}",
                   xlabel="t [s]", ylabel="tip_deflection[0] [mm]")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8)
        fig = np.atleast_1d(axes)[0].figure
        fig.tight_layout()
        return fig


def _fmt(x: float) -> str:
    return "—" if not math.isfinite(x) else f"{x:.2g}"


def _controller(key: str, p: ArmParameters, dt: float = _TS) -> Any:
    return make_block(key, p, dt=dt)


def _run(key: str, p: ArmParameters, t_end: float, dt: float, backend: str) -> tuple[np.ndarray, Any]:
    """One undisturbed run of the paper's move, controller sampled at `dt`: (T, BatchResult)."""
    from ..sim.loops import simulate_batch

    T = np.arange(0.0, t_end, dt)
    return T, simulate_batch(_controller(key, p, dt), T, np.zeros((p.n_links, T.size)), arm=p, backend=backend)


@renamed_keywords(horizon="t_end")
def mode_convergence(models: Sequence[str] = MODELS, modes: Sequence[int] = tuple(range(1, MAX_MODES + 1)),
                     controllers: Sequence[str] = tuple(CONVERGENCE_CONTROLLERS), t_end: float = 10.0,
                     backend: str = "c", base: ArmParameters | None = None) -> ConvergenceResult:
    """Run the paper's move for every (model, modes per link, controller).

    Parameters
    ----------
    models : sequence of {"first_order", "exact"}
    modes : sequence of int
        Modes per link (1 to 4). The distances ``d_theta``, ``d_tip`` are taken
        against the largest count given.
    controllers : sequence of str
        Keys of `CONVERGENCE_CONTROLLERS`.
    t_end : float
        Run length [s] (> 4 s: precision is measured from tf + 1 = 4 s);
        ``horizon=``, its old name, is a deprecated alias.
    backend : {"c", "python"}
        `flexctl.loops.simulate_batch`'s backend.
    base : ArmParameters, optional
        The two-link arm (default: the paper's); its model and mode count are replaced.

    Examples
    --------
    >>> from flexctl.convergence import mode_convergence
    >>> r = mode_convergence(models=["exact"], modes=[1, 2], controllers=["pd"], t_end=5.0)
    >>> [(c.n_modes, c.completed) for c in r.cases]
    [(1, True), (2, True)]
    """
    from ..sim.metrics import precision
    from .robustness.runs import who_failed

    for m in models:
        if m not in MODELS:
            raise ValueError(f"mode_convergence: models must be in {MODELS}, got {m!r}")
    for c in controllers:
        if c not in CONVERGENCE_CONTROLLERS:
            raise ValueError(f"mode_convergence: controllers must be in {list(CONVERGENCE_CONTROLLERS)}, got {c!r}")
    if not modes or any(isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= MAX_MODES for n in modes):
        raise ValueError(f"mode_convergence: modes must be ints from 1 to {MAX_MODES}, got {list(modes)!r}")
    if not (isinstance(t_end, (int, float)) and math.isfinite(t_end) and t_end > 4.0):
        raise ValueError(f"mode_convergence: t_end must be > 4 s, got {t_end!r}")
    base = ArmParameters() if base is None else base
    T = np.arange(0.0, t_end, _TS)
    cases, series = [], {}
    lengths = np.array([link.length for link in base.links])
    for model in models:
        for key in controllers:
            for n in modes:
                p = base.replace(model=model, n_modes=n)
                r = _run(key, p, t_end, _TS, backend)[1]
                ok = not bool(r.diverged[0])
                tip = r.tip_deflection[0]
                valid = np.all(np.isfinite(tip), axis=1)
                t_stop = float(r.t_diverged[0]) if not ok else math.nan
                who = "" if ok else who_failed(r.message[0], T, r.tau[0], None, t_stop)
                quarter = None if ok else not bool(_run(key, p, t_end, _TS / 4, backend)[1].diverged[0])
                e = r.theta_d - r.theta[0]
                cases.append(dict(model=model, n_modes=n, controller=key, completed=ok, t_stop=t_stop,
                                  who_failed=who,
                                  max_deflection=tuple(float(v) for v in np.abs(tip[valid]).max(axis=0) / lengths),
                                  precision=precision(T, e, 4.0) if ok else math.nan, quarter_ts=quarter))
                series[(model, n, key)] = (r.theta[0][valid], tip[valid])
    ref_n = max(modes)
    out = []
    for c in cases:
        ref = series[(c["model"], ref_n, c["controller"])]
        own = series[(c["model"], c["n_modes"], c["controller"])]
        both = c["completed"] and len(ref[0]) == len(T)
        if both:
            c["d_theta"] = float(np.abs(own[0] - ref[0]).max())
            c["d_tip"] = float(np.abs(own[1] - ref[1]).max())
        out.append(ConvergenceCase(**c))
    return ConvergenceResult(out, T, series)
