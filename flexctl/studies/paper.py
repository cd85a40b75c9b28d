"""The paper's experiment: Figures 2-11 and Table 1, regenerated with our numbers.

`reproduce(out_dir)` runs the move 0 -> 0.5 rad (both joints, eq. 41 with
t_f = 3 s) with the super-twisting controller and the NF-SMC, sampled at
1 kHz, under the eq. 42 disturbance for sigma in {0, 6, 20, 120, 180} and 10
seeds each, through the fast path (`flexctl.loops.simulate_batch`, the same
equations as the interconnect). It writes into `out_dir`:

- ``fig02_link0_modes.png`` ... ``fig11_position_error_sigma180.png``
  (the paper's Figures 2-11), ``fig_vibration_surfaces.png`` (tip
  deflection with the joint and the elastic sliding surface);
- ``table1.md`` / ``table1.csv``: Table 1 with our numbers beside the paper's;
- ``breaking_sigma.md`` / ``.csv``: the sigma at which each controller breaks,
  on the paper's axis (acceleration scaling) and in N m (torque scaling);
- ``decoupling.md``: reduced-inertia versus rigid-block equivalent control.

Choices (documented in docs/controllers.md): t_f = 3 s (t_f = 2 s puts the
reference's acceleration on link 1's 0.44 Hz mode); Tw = Ts = 1 ms;
sigma on the paper's axis is an acceleration (``scaling="acceleration"``,
``d = M_r(q0) w sin 2 pi t``); gains below (`PaperSetup`).
"""

from __future__ import annotations

import csv
import math
import warnings
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from .._deprecate import renamed_keywords
from ..laws.registry import entry, key_of
from ..sim.loops import simulate_batch
from ..sim.metrics import Metrics, Trajectory, compute_metrics, reference_rise_time
from ..model.params import ArmParameters
from ..signals.reference import disturbance, disturbance_gain
from .paper_figures import paper_figures

__all__ = ["PaperSetup", "PAPER_ARM", "PAPER_TABLE1", "REPRODUCE_STAGES", "SURFACES", "COLUMNS", "make_controller", "run_grid",
           "table1_rows", "breaking_sigma", "robustness_label", "reproduce", "write_index", "Reproduction"]

#: Stages of `reproduce`, in order, as reported to its ``progress`` callback.
REPRODUCE_STAGES = ("Table 1 grid", "breaking sigma (acceleration)", "breaking sigma (torque)",
                    "vibration surfaces", "decoupling variants", "figures")

#: Table 1 of the paper: (controller, sigma) -> (rise time, precision, robustness).
PAPER_TABLE1 = {
    ("STA", 6): ("0.1", "0.015", "Good"), ("STA", 20): ("0.5", "0.02", "Good"),
    ("STA", 120): ("Bad", "0.6", "Bad"), ("STA", 180): ("Bad", "Bad", "Very bad"),
    ("NF-SMC", 6): ("0.1", "1e-7", "Very good"), ("NF-SMC", 20): ("0.2", "1e-5", "Very good"),
    ("NF-SMC", 120): ("0.5", "0.1", "Good"), ("NF-SMC", 180): ("0.6", "0.2", "Good"),
}

#: The paper experiment's gains: the registry's defaults (`flexctl.laws.registry`, the untuned set;
#: STA: Levant's rule with L = 100 rad/s^3).
STA_GAINS = dict(entry("sta").defaults)
NF_GAINS = dict(entry("nfsmc").defaults)
SMC_GAINS = dict(entry("smc").defaults)


#: The reproduction's arm: the paper's two links with De Luca & Siciliano's first-order kinetic
#: energy, the model the paper uses (the user default, ``ArmParameters()``, is the exact model).
PAPER_ARM = ArmParameters(model="first_order")


@dataclass(frozen=True)
class PaperSetup:
    """Everything that defines the reproduction.

    Attributes
    ----------
    theta0, thetaF, tf : float
        The move (both joints) [rad], [rad], [s].
    Ts, t_end : float
        Control period and run length [s] (``horizon``, the old name of
        `t_end`, is a deprecated alias of the keyword and of the attribute).
    Tw : float
        Hold time of the noise w [s].
    scaling : str
        Meaning of sigma (`flexctl.reference.disturbance_gain`).
    sigmas : tuple of float
        Table 1 / figure sigma values.
    seeds : int
        Seeds per sigma (0 .. seeds-1).
    gains : dict
        Controller name -> gains ("STA", "NF-SMC", "SMC"); another registered controller
        (`flexctl.laws.registry` label) runs with its registry defaults.
    tau_max : float or (2,) or None
        Torque limit of every controller [N m]; None (default): no limit, as in the paper.
    arm : ArmParameters
        The controllers' nominal model and the true plant: `PAPER_ARM`, the
        paper's first-order model, by default, so that the reproduction does
        not change with the user default (the exact model).
    """

    theta0: float = 0.0
    thetaF: float = 0.5
    tf: float = 3.0
    Ts: float = 1e-3
    t_end: float = 10.0
    Tw: float = 1e-3
    scaling: str = "acceleration"
    sigmas: tuple = (0.0, 6.0, 20.0, 120.0, 180.0)
    seeds: int = 10
    gains: dict = field(default_factory=lambda: {"STA": STA_GAINS, "NF-SMC": NF_GAINS, "SMC": SMC_GAINS})
    #: Per-joint torque limit of the controllers [N m]; None: no limit (the paper has none).
    tau_max: Any = None
    #: The nominal model and the true plant (the paper's first-order arm).
    arm: ArmParameters = PAPER_ARM

    def __post_init__(self) -> None:
        for name in ("tf", "Ts", "t_end", "Tw"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"PaperSetup.{name} must be > 0, got {v!r}")
        if self.t_end <= self.tf + 1:
            raise ValueError(f"PaperSetup.t_end must exceed tf + 1 s = {self.tf + 1:g} s (precision is "
                             f"measured over t >= tf + 1 s), got {self.t_end!r}")
        if isinstance(self.seeds, bool) or not isinstance(self.seeds, int) or self.seeds < 1:
            raise ValueError(f"PaperSetup.seeds must be an int >= 1, got {self.seeds!r}")
        if any(not (math.isfinite(s) and s >= 0) for s in self.sigmas):
            raise ValueError(f"PaperSetup.sigmas must be finite and >= 0, got {self.sigmas!r}")
        if not isinstance(self.arm, ArmParameters):
            raise ValueError(f"PaperSetup.arm must be ArmParameters, got {type(self.arm).__name__}")

    @property
    def T(self) -> np.ndarray:
        """The time grid [s]."""
        return np.arange(0.0, self.t_end, self.Ts)

    @property
    def horizon(self) -> float:
        """Deprecated name of `t_end` (one release)."""
        warnings.warn("PaperSetup.horizon is deprecated, use PaperSetup.t_end", DeprecationWarning, stacklevel=2)
        return self.t_end


PaperSetup.__init__ = renamed_keywords(horizon="t_end")(PaperSetup.__init__)  # type: ignore[method-assign]


def make_controller(name: str, setup: PaperSetup, **overrides: Any):
    """The sampled-data controller block of `setup` by its label (``"STA"``, ``"NF-SMC"``, ``"SMC"``, ...).

    `name` is a label of `flexctl.laws.registry`; its gains are ``setup.gains[name]``,
    else the registry's defaults. Its nominal model is ``setup.arm`` unless `overrides`
    give ``nominal``.

    Examples
    --------
    >>> from flexctl.paper import PaperSetup, make_controller
    >>> c = make_controller("NF-SMC", PaperSetup(), kappa=2.0)
    >>> c.dt, c.params["nfsmc_kappa"].tolist(), c.law.model.model
    (0.001, [2.0, 2.0], 'first_order')
    >>> make_controller("CT-PD", PaperSetup()).params["ctpd_K"].tolist()
    [10.0, 10.0]
    """
    e = entry(key_of(name))
    kw = {"tau_max": setup.tau_max, "nominal": setup.arm, **setup.gains.get(name, e.defaults), **overrides}
    return e.factory(dt=setup.Ts, **kw)


def _disturbances(setup: PaperSetup, sigmas: Sequence[float], seeds: int, scaling: str) -> np.ndarray:
    T = setup.T
    return np.array([disturbance(T, s, seed=k, Tw=setup.Tw, scaling=scaling)
                     for s in sigmas for k in range(seeds)])


def _run_batch(args: tuple) -> tuple[list[Metrics], dict[str, np.ndarray]]:
    """Worker: one controller over sigmas x seeds; metrics for all, traces for seed 0."""
    name, setup, sigmas, seeds, scaling, overrides = args
    ctrl = make_controller(name, setup, **overrides)
    b = simulate_batch(ctrl, setup.T, _disturbances(setup, sigmas, seeds, scaling),
                       theta0=setup.theta0, thetaF=setup.thetaF, tf=setup.tf)
    metrics = [compute_metrics(Trajectory.from_batch(b, i), setup.theta0, setup.thetaF, setup.tf)
               for i in range(len(sigmas) * seeds)]
    first = [j * seeds for j in range(len(sigmas))]
    traces = {k: getattr(b, k)[first] for k in ("theta", "dtheta", "delta", "tip_deflection", "tau", "s")}
    traces.update(theta_d=b.theta_d, dtheta_d=b.dtheta_d, t=b.t, diverged=b.diverged[first])
    msgs = getattr(b, "message", None)
    traces["message"] = [(msgs[i] if msgs is not None and msgs[i] else
                          ("left the model's validity range or went non-finite" if b.diverged[i] else ""))
                         for i in first]
    return metrics, traces


@renamed_keywords(processes="workers")
def run_grid(setup: PaperSetup, controllers: Sequence[str] = ("STA", "NF-SMC"),
             sigmas: Sequence[float] | None = None, seeds: int | None = None,
             scaling: str | None = None, workers: int = 2,
             overrides: dict[str, dict] | None = None) -> dict[str, tuple]:
    """Run controllers x sigmas x seeds through the fast path, one process per controller.

    At most `workers` processes (``processes=``, its old name, is a deprecated alias).

    Returns
    -------
    dict
        Controller name -> (metrics list ordered sigma-major, seed-minor;
        traces of seed 0 per sigma).
    """
    sigmas = tuple(setup.sigmas if sigmas is None else sigmas)
    seeds = setup.seeds if seeds is None else seeds
    scaling = setup.scaling if scaling is None else scaling
    overrides = overrides or {}
    jobs = [(c, setup, sigmas, seeds, scaling, overrides.get(c, {})) for c in controllers]
    if workers > 1 and len(jobs) > 1:
        with ProcessPoolExecutor(max_workers=min(workers, len(jobs))) as ex:
            results = list(ex.map(_run_batch, jobs))
    else:
        results = [_run_batch(j) for j in jobs]
    return dict(zip(controllers, results))


def robustness_label(metrics: Sequence[Metrics]) -> str:
    """Qualitative robustness of one (controller, sigma) cell, as in Table 1.

    ``Very bad``: every seed diverged; ``Bad``: some seed diverged or the median
    precision is >= 0.05 rad; ``Good``: median precision < 0.05 rad;
    ``Very good``: median precision < 1e-3 rad.

    Examples
    --------
    >>> import math
    >>> from flexctl.metrics import Metrics
    >>> from flexctl.paper import robustness_label
    >>> ok = Metrics("ok", (0, 0), (0, 0), (0, 0), 1e-4, 0, 0, (0, 0), (0, 0), (0, 0), (0, 0))
    >>> robustness_label([ok, ok])
    'Very good'
    """
    div = sum(m.diverged for m in metrics)
    if div == len(metrics):
        return "Very bad"
    prec = float(np.median([m.precision for m in metrics if not m.diverged]))
    if div or prec >= 0.05:
        return "Bad"
    return "Very good" if prec < 1e-3 else "Good"


def _median(values: Sequence[float]) -> float:
    vals = [v for v in values if math.isfinite(v)]
    return float(np.median(vals)) if vals else math.nan


def table1_rows(grid: dict[str, tuple], setup: PaperSetup, sigmas: Sequence[float] | None = None,
                seeds: int | None = None) -> list[dict[str, Any]]:
    """Table 1 rows: our medians over seeds beside the paper's values.

    `grid` is the output of `run_grid` (sigma-major, seed-minor); see
    `reproduce` for a complete run.
    """
    sigmas = tuple(setup.sigmas if sigmas is None else sigmas)
    seeds = setup.seeds if seeds is None else seeds
    G = disturbance_gain(setup.scaling)
    rows = []
    for name, (metrics, _) in grid.items():
        for j, sigma in enumerate(sigmas):
            cell = metrics[j * seeds:(j + 1) * seeds]
            ok = [m for m in cell if not m.diverged]
            paper = PAPER_TABLE1.get((name, int(sigma)), ("-", "-", "-"))
            words = [f"{what} '{v}'" for what, v in zip(("rise time", "precision"), paper[:2])
                     if _paper_number(v) is None and v != "-"]
            row = {"controller": name, "sigma": sigma}
            for i in range(2):
                row[f"d_std_Nm[{i}]"] = sigma * float(np.linalg.norm(G[i])) / math.sqrt(2)
            row.update({
                "runs": len(cell), "diverged": len(cell) - len(ok),
                "rise_lag_s": _median([max(m.rise_lag) for m in ok]),
                "precision_rad": _median([m.precision for m in ok]),
                "rms_error_rad": _median([m.rms_position_error for m in ok]),
                "peak_tip_m": _median([max(m.peak_tip_deflection) for m in ok]),
                "peak_torque_Nm": _median([max(m.peak_torque) for m in ok]),
            })
            for i in range(2):
                row[f"chattering_Nm[{i}]"] = _median([m.chattering_index[i] for m in ok])
            row.update({
                "robustness": robustness_label(cell),
                "paper_rise_time_s": _nan_if_none(_paper_number(paper[0])),
                "paper_precision_rad": _nan_if_none(_paper_number(paper[1])),
                "paper_robustness": paper[2],
                "paper_note": "; ".join(words) if words else "-",
            })
            rows.append(row)
    return rows


def _paper_number(v: str) -> float | None:
    try:
        return float(v)
    except ValueError:
        return None


def _nan_if_none(v: float | None) -> float:
    return math.nan if v is None else v


#: What every column of the tables written by `reproduce` means (also in ``index.md``).
COLUMNS: dict[str, str] = {
    "controller": "STA (super-twisting), NF-SMC (neuro-fuzzy SMC) or SMC (classic baseline)",
    "sigma": "disturbance level on the paper's axis: std of the eq. 42 noise w [rad/s^2] "
             "(acceleration scaling) or [N m] (torque scaling)",
    "d_std_Nm[0]": "standard deviation over time of the disturbance torque d[0] on joint 0 [N m]: "
                   "sigma |G[0]| / sqrt(2) (G = disturbance_gain; sqrt(2) from the sin(2 pi t) carrier)",
    "d_std_Nm[1]": "the same for joint 1 [N m]",
    "runs": "number of seeds run",
    "diverged": "runs that left the model's validity range (or went non-finite)",
    "rise_lag_s": "median over seeds of the worst joint's delay of the 90 % crossing behind the "
                  "reference's [s] (the 10-90 % rise time itself is the reference's, 1.45 s, in every row)",
    "precision_rad": "median over seeds of max |theta[i] - theta_d[i]| over t >= tf + 1 s, both joints [rad]",
    "rms_error_rad": "median over seeds of the RMS position error over the run, both joints [rad]",
    "peak_tip_m": "median over seeds of the worst link's peak |tip_deflection[i]| [m]",
    "peak_torque_Nm": "median over seeds of the worst joint's peak |tau[i]| [N m]",
    "chattering_Nm[0]": "median over seeds of the total variation of tau[0] over the run, "
                        "sum_k |tau[0](t_k+1) - tau[0](t_k)| [N m]",
    "chattering_Nm[1]": "the same for tau[1] [N m]",
    "robustness": "our label: Very bad (all seeds diverged), Bad (some diverged or precision >= 0.05 rad), "
                  "Good (< 0.05 rad), Very good (< 1e-3 rad)",
    "paper_rise_time_s": "the paper's Table 1 rise time [s] (- where it gives a word; see paper_note)",
    "paper_precision_rad": "the paper's Table 1 precision [rad] (- where it gives a word; see paper_note)",
    "paper_robustness": "the paper's Table 1 robustness label",
    "paper_note": "the paper's words where a number is expected",
    "scaling": "what sigma measures: acceleration [rad/s^2] or torque [N m]",
    "breaking_sigma": "smallest sigma on the axis at which at least half the seeds diverge; inf = none did",
    "axis": "the sigma values tried",
    "seeds": "seeds per sigma",
    "surface": "sliding surface: joint (s = e' + lam e) or elastic (s = e' + lam e - kappa w / l)",
    "status": "ok or diverged",
    "peak_tip_m[0]": "peak |tip_deflection[0]| (link 0) [m]",
    "peak_tip_m[1]": "peak |tip_deflection[1]| (link 1) [m]",
    "tip_last_2s_m[0]": "max |tip_deflection[0]| over the last 2 s of the run [m]: residual vibration",
    "vibration_settling_s[0]": "last time |tip_deflection[0]| exceeds 10 % of its peak [s]; inf = not within the run",
    "decoupling": "equivalent control: reduced (joint inertia reduced over the elastic coordinates) or rigid block",
    "Ts_s": "sample time of the controller [s]",
    "time_to_divergence_s": "time at which the run left the model's validity range [s]; - if it did not",
    "max_error_rad_2s": "max |theta[i] - theta_d[i]| over the 2 s run [rad]",
}


def breaking_sigma(grid: dict[str, tuple], sigmas: Sequence[float], seeds: int) -> dict[str, float]:
    """Smallest sigma at which at least half of the seeds diverge (inf if none).

    `grid` is the output of `run_grid` over `sigmas` x `seeds`.

    Examples
    --------
    >>> from flexctl.metrics import Metrics
    >>> from flexctl.paper import breaking_sigma
    >>> z = (0, 0)
    >>> ok, bad = (Metrics(s, z, z, z, 0.0, 0, 0, z, z, z, z) for s in ("ok", "diverged"))
    >>> breaking_sigma({"A": ([ok, ok, ok, bad], None)}, (6.0, 20.0), seeds=2)
    {'A': 20.0}
    """
    out = {}
    for name, (metrics, _) in grid.items():
        out[name] = math.inf
        for j, sigma in enumerate(sigmas):
            if sum(m.diverged for m in metrics[j * seeds:(j + 1) * seeds]) * 2 >= seeds:
                out[name] = float(sigma)
                break
    return out


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        if math.isnan(v):
            return "-"
        return f"{v:.3g}"
    return str(v)


def _write_table(rows: list[dict[str, Any]], path_md: Path, title: str, note: str = "") -> None:
    """``<name>.md`` (title, note, the table, what each column means) and ``<name>.csv``."""
    keys = list(rows[0])
    with open(path_md.with_suffix(".csv"), "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)
    lines = [f"# {title}", ""] + ([note, ""] if note else [])
    lines += ["| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    lines += ["| " + " | ".join(_fmt(r[k]) for k in keys) + " |" for r in rows]
    lines += ["", "Columns (joints and links are numbered from 0, like the signals `tau[0]`, `theta[1]`):", ""]
    lines += [f"- `{k}`: {COLUMNS.get(k, '')}" for k in keys]
    path_md.write_text("\n".join(lines) + "\n")


@dataclass
class Reproduction:
    """What `reproduce` wrote and measured."""

    out_dir: Path
    table1: list[dict[str, Any]]
    breaking: list[dict[str, Any]]
    vibration: list[dict[str, Any]]
    decoupling: list[dict[str, Any]]
    files: list[Path]


#: Sliding surfaces compared for vibration: label -> gain overrides (both controllers).
SURFACES = {
    "joint, lam=5": {},
    "elastic kappa=2, lam=5": {"kappa": 2.0},
    "elastic kappa=2, lam=1": {"kappa": 2.0, "lam": 1.0},
}


def _vibration_rows(setup: PaperSetup, surfaces: dict[str, dict], workers: int
                    ) -> tuple[list[dict], dict]:
    out, traces = [], {}
    for surface, gains in surfaces.items():
        over = {c: gains for c in ("STA", "NF-SMC")}
        grid = run_grid(setup, sigmas=(0.0,), seeds=1, workers=workers, overrides=over)
        for name, (metrics, tr) in grid.items():
            m = metrics[0]
            traces[f"{name}, {surface}"] = (m, tr)
            tail = tr["t"] >= tr["t"][-1] - 2.0
            out.append({"controller": name, "surface": surface, "status": m.status,
                        "peak_tip_m[0]": m.peak_tip_deflection[0], "peak_tip_m[1]": m.peak_tip_deflection[1],
                        "tip_last_2s_m[0]": float(np.abs(tr["tip_deflection"][0, tail, 0]).max()),
                        "vibration_settling_s[0]": m.vibration_settling_time[0],
                        "precision_rad": m.precision, "peak_torque_Nm": max(m.peak_torque)})
    return out, traces


def _decoupling_rows(setup: PaperSetup, sample_times: Sequence[float]) -> list[dict[str, Any]]:
    rows = []
    cases = [("reduced", setup.Ts)] + [("rigid", Ts) for Ts in sample_times]
    for name in ("STA", "NF-SMC"):
        for variant, Ts in cases:
            sub = PaperSetup(theta0=setup.theta0, thetaF=setup.thetaF, tf=setup.tf, Ts=Ts,
                             gains=setup.gains, arm=setup.arm)
            T = np.arange(0.0, 2.0, Ts)
            b = simulate_batch(make_controller(name, sub, decoupling=variant), T, np.zeros((2, T.size)),
                               theta0=setup.theta0, thetaF=setup.thetaF, tf=setup.tf)
            alive = np.isfinite(b.theta[0, :, 0])
            rows.append({"controller": name, "decoupling": variant, "Ts_s": Ts,
                         "status": b.status[0],
                         "time_to_divergence_s": float(T[alive.sum() - 1]) if b.diverged[0] else math.nan,
                         "max_error_rad_2s": float(np.nanmax(np.abs(b.theta[0] - b.theta_d)))})
    return rows


@renamed_keywords(processes="workers")
def reproduce(out_dir: str | Path = "flexctl-out/paper", setup: PaperSetup | None = None,
              workers: int = 2, break_sigmas: Sequence[float] = (6.0, 20.0, 40.0, 60.0, 80.0, 100.0,
                                                                  120.0, 150.0, 180.0),
              break_sigmas_torque: Sequence[float] = (0.001, 0.003, 0.01, 0.03, 0.1, 0.3, 1.0),
              break_seeds: int = 5, surfaces: dict[str, dict] | None = None,
              rigid_sample_times: Sequence[float] = (1e-3, 2e-4, 1e-4),
              figures: bool = True, progress: Callable[[str], None] | None = None) -> Reproduction:
    """Regenerate Figures 2-11 and Table 1 (and the breaking-sigma study) into `out_dir`.

    Parameters
    ----------
    out_dir : str or Path
        Output folder (created).
    setup : PaperSetup, optional
        The experiment (defaults documented in `PaperSetup`).
    workers : int
        Worker processes (one per controller; ``processes=``, its old name,
        is a deprecated alias).
    break_sigmas, break_sigmas_torque : sequence of float
        Sigma axes of the breaking study, acceleration [rad/s^2] and torque [N m].
    break_seeds : int
        Seeds per sigma of the breaking study.
    surfaces : dict, optional
        Sliding surfaces compared for vibration (default `SURFACES`).
    rigid_sample_times : sequence of float
        Sample times at which the rigid-block equivalent control is tried.
    figures : bool
        Write the PNG figures.
    progress : callable, optional
        Called with the name of each stage when it is done (`REPRODUCE_STAGES`
        lists them); each stage's files are written before the call.

    Returns
    -------
    Reproduction

    Examples
    --------
    >>> import tempfile
    >>> from flexctl.paper import PaperSetup, reproduce
    >>> setup = PaperSetup(t_end=4.5, sigmas=(0.0, 6.0), seeds=1)
    >>> rep = reproduce(tempfile.mkdtemp(), setup, workers=1, break_sigmas=(6.0,),
    ...                 break_sigmas_torque=(0.001,), break_seeds=1, surfaces={"joint": {}},
    ...                 rigid_sample_times=(1e-3,), figures=False)
    >>> [r["robustness"] for r in rep.table1 if r["sigma"] == 0.0]
    ['Very good', 'Very good']
    """
    setup = PaperSetup() if setup is None else setup
    if not isinstance(setup, PaperSetup):
        raise ValueError(f"setup must be a PaperSetup, got {type(setup).__name__}")
    for name, v in (("workers", workers), ("break_seeds", break_seeds)):
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise ValueError(f"{name} must be an int >= 1, got {v!r}")
    for name, axis in (("break_sigmas", break_sigmas), ("break_sigmas_torque", break_sigmas_torque),
                       ("rigid_sample_times", rigid_sample_times)):
        if not len(axis) or not all(isinstance(x, (int, float)) and math.isfinite(x) and x >= 0 for x in axis):
            raise ValueError(f"{name} must hold finite numbers >= 0, got {tuple(axis)!r}")
    if 0.0 not in setup.sigmas and figures:
        raise ValueError(f"setup.sigmas must include 0 for the figures, got {setup.sigmas!r}")
    done = progress or (lambda stage: None)
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ValueError(f"out_dir {str(out)!r} is a file, not a folder")
    out.mkdir(parents=True, exist_ok=True)
    grid = run_grid(setup, workers=workers)
    t1 = table1_rows(grid, setup)
    note = (f"Move {setup.theta0} -> {setup.thetaF} rad in tf = {setup.tf} s, Ts = {setup.Ts} s, "
            f"Tw = {setup.Tw} s, sigma scaling '{setup.scaling}', {setup.seeds} seeds; medians over "
            f"the seeds that did not diverge (- where all did). The reference's own 10-90 % rise "
            f"time is {reference_rise_time(setup.tf):.3g} s, so the table gives each controller's "
            f"lag behind it.")
    _write_table(t1, out / "table1.md", "Table 1: STA vs NF-SMC (ours beside the paper's)", note)
    done(REPRODUCE_STAGES[0])
    breaking = []
    for scaling, axis in (("acceleration", break_sigmas), ("torque", break_sigmas_torque)):
        g = run_grid(setup, ("STA", "NF-SMC", "SMC"), axis, break_seeds, scaling, workers)
        for name, s in breaking_sigma(g, axis, break_seeds).items():
            breaking.append({"controller": name, "scaling": scaling, "breaking_sigma": s,
                             "axis": " ".join(f"{a:g}" for a in axis), "seeds": break_seeds})
        done(REPRODUCE_STAGES[1] if scaling == "acceleration" else REPRODUCE_STAGES[2])
    _write_table(breaking, out / "breaking_sigma.md", "Sigma at which each controller breaks",
                 "Smallest sigma on the axis at which at least half the seeds diverge "
                 "(model validity left); inf = none did.")
    vib_rows, vib_traces = _vibration_rows(setup, SURFACES if surfaces is None else surfaces, workers)
    _write_table(vib_rows, out / "vibration.md", "Tip deflection: joint vs elastic sliding surface",
                 "sigma = 0, one run per controller and surface, default gains with the surface's "
                 "overrides; the elastic surface is s = e' + lam e - kappa w / l (w the tip "
                 "deflection, l the link length; docs/controllers.md).")
    done(REPRODUCE_STAGES[3])
    dec = _decoupling_rows(setup, rigid_sample_times)
    _write_table(dec, out / "decoupling.md", "Reduced-inertia vs rigid-block equivalent control",
                 "sigma = 0, 2 s, sampled data at Ts, default gains.")
    done(REPRODUCE_STAGES[4])
    files = sorted(out.glob("*.md")) + sorted(out.glob("*.csv"))
    if figures:
        files += paper_figures(out, grid, setup, setup.sigmas, vib_traces)
    done(REPRODUCE_STAGES[5])
    return Reproduction(out, t1, breaking, vib_rows, dec, files)


#: What each file written by `reproduce` and `flexctl.runner.demo` shows (used by `write_index`).
FILES: dict[str, str] = {
    "paper/table1.md": "Table 1: STA vs NF-SMC, our medians over seeds beside the paper's numbers (also .csv)",
    "paper/breaking_sigma.md": "the sigma at which each controller breaks, on the paper's axis and in N m (also .csv)",
    "paper/vibration.md": "tip deflection with the joint and the elastic sliding surfaces (also .csv)",
    "paper/decoupling.md": "reduced-inertia vs rigid-block equivalent control, sigma = 0 (also .csv)",
    "paper/fig02_link0_modes.png": "Fig. 2: link 0's modal coordinates delta[0], delta[1], each drawn as the tip "
                                   "deflection it causes [mm], STA and NF-SMC, and their difference",
    "paper/fig03_link1_modes.png": "Fig. 3: the same for link 1 (delta[2], delta[3])",
    "paper/fig04_torques.png": "Fig. 4: control torques tau[0], tau[1] at sigma = 0 and their difference",
    "paper/fig05_position_error_sigma0.png": "Fig. 5: position errors theta[i] - theta_d[i] at sigma = 0",
    "paper/fig06_velocity_error_sta.png": "Fig. 6: STA velocity errors, min-max band where they chatter",
    "paper/fig07_velocity_error_nfsmc.png": "Fig. 7: NF-SMC velocity errors",
    "paper/fig08_position_error_sigma6.png": "Fig. 8: position errors at sigma = 6 (seed 0)",
    "paper/fig09_position_error_sigma20.png": "Fig. 9: position errors at sigma = 20 (seed 0)",
    "paper/fig10_position_error_sigma120.png": "Fig. 10: position errors at sigma = 120 (seed 0); a run that "
                                               "leaves the model's validity range is marked where it stops",
    "paper/fig11_position_error_sigma180.png": "Fig. 11: position errors at sigma = 180 (seed 0), marked likewise",
    "paper/fig_vibration_surfaces.png": "tip deflections tip_deflection[0..1] with the three sliding surfaces",
    "modal/mode_shapes.png": "the four elastic mode shapes (joints free, theta[1] = 0), modes numbered from 0",
    "modal/modes.csv": "natural frequencies [Hz] and damping ratios of the elastic modes (mode numbered from 0)",
    "arm.fmu": "the plant as an FMI 2.0 co-simulation and model-exchange FMU (docs/fmu.md)",
}


def write_index(out_dir: str | Path, rep: "Reproduction | None" = None, modal_dir: str | Path | None = None,
                fmu_path: str | Path | None = None) -> Path:
    """Write ``<out_dir>/index.md``: every table and figure under `out_dir`, what it shows, what each column means.

    Parameters
    ----------
    out_dir : path
        The folder of `flexctl.runner.demo` (``paper/``, ``modal/``, ``arm.fmu``).
    rep : Reproduction, optional
        What `reproduce` returned (its setup is described when given).
    modal_dir, fmu_path : path, optional
        The modal-analysis folder and the FMU the demo wrote.

    With `rep`, `modal_dir` or `fmu_path` given, only those files are listed
    (not whatever else the folder holds, e.g. an earlier ``simulate`` run);
    with none, every file under `out_dir`.

    Returns
    -------
    pathlib.Path
        The index written.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from flexctl.paper import write_index
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> _ = (d / "paper").mkdir(), (d / "paper" / "table1.csv").write_text("controller,sigma\\nSTA,0\\n")
    >>> text = write_index(d).read_text()
    >>> "paper/table1.csv" in text and "`sigma`:" in text
    True
    """
    out = Path(out_dir)
    if rep is None and modal_dir is None and fmu_path is None:
        files = sorted(p for p in out.rglob("*") if p.is_file() and p.name != "index.md")
    else:
        chosen = list(rep.files if rep is not None else [])
        chosen += sorted(Path(modal_dir).glob("*")) if modal_dir is not None else []
        chosen += [Path(fmu_path)] if fmu_path is not None else []
        files = sorted({Path(p) for p in chosen if Path(p).is_file()})
    lines = ["# flexctl demo output", "",
             "Everything `flexctl demo` wrote into this folder. Joints, links, modes and runs are numbered "
             "from 0, like the signals (`tau[0]`, `theta[1]`, `tip_deflection[0]`, `delta[2]`).", ""]
    lines += ["## Files", "", "| file | what it shows |", "|---|---|"]
    for p in files:
        rel = p.relative_to(out).as_posix()
        base = rel[:-4] + ".md" if rel.endswith(".csv") else rel
        what = FILES.get(rel) or (f"the table of {base} as CSV" if base in FILES else "")
        lines.append(f"| [{rel}]({rel}) | {what} |")
    lines += ["", "## Table columns", ""]
    for p in files:
        if p.suffix != ".csv":
            continue
        rel = p.relative_to(out).as_posix()
        header = p.read_text().splitlines()[0].split(",") if p.stat().st_size else []
        lines += [f"### {rel}", ""]
        for k in header:
            meaning = COLUMNS.get(k, {"mode": "mode number, from 0", "frequency_hz": "natural frequency [Hz]",
                                      "damping_ratio": "damping ratio of the mode"}.get(k, ""))
            lines.append(f"- `{k}`: {meaning}")
        lines.append("")
    out.mkdir(parents=True, exist_ok=True)
    path = out / "index.md"
    path.write_text("\n".join(lines).rstrip() + "\n")
    return path
