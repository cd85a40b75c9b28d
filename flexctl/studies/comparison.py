"""The controller comparison that survives tuning: three gain configurations, baselines, ablations.

Configurations (rows of every table):

``untuned``
    the gains set once by hand (`flexctl.gain_sets`, ``untuned``), no torque limit (the paper's setting);
``tuned``
    the gains of `flexctl.tune` (tuned with the torque limit on), run without the limit;
``tuned+limit``
    the same gains under the default torque limit `DEFAULT_TAU_MAX` = (2.0, 0.8) N m.

Variants per configuration: STA, NF-SMC, SMC, the computed-torque PD baseline
(CT-PD), a boundary-layer SMC with NF-SMC's lambda and K and its fuzzy gain as
``kc sat(s/phi)`` (BL-SMC), the NF-SMC ablations (network off: gamma = 0;
fuzzy gain off: kf = 0), and every controller with the mid-sample prediction
off ("no midpoint").

Statistics: 20 seeds per point; divergence fractions with 95 % Wilson
intervals; the breaking sigma on the ratio-1.5 axis with its interval
(`flexctl.stats.breaking_sigma`), located by bisection and then bracketed by
its neighbours on the axis. Precision is ``max |e|`` over t in [tf + 1, t_end] =
[4, 10] s, the median over the seeds that did not diverge.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from .._deprecate import renamed_keywords
from ..blocks.controller import DEFAULT_TAU_MAX
from ..laws.registry import entry
from .stats import BreakingSigma, bisect_first, breaking_sigma, sigma_axis, wilson_interval

__all__ = ["SigmaRunner", "bracket", "breaking", "CONFIGS", "VARIANTS", "COMPARISON_AXIS", "TABLE1_SIGMAS", "Variant", "variants", "BreakRow",
           "Table1Row", "breaking_markdown", "table1_markdown", "verdict", "run_comparison", "gain_sets_markdown",
           "plot_breaking", "write_comparison", "update_docs", "generated_block", "summary_markdown", "write_texts"]

CONFIGS = ("untuned", "tuned", "tuned+limit")
#: The comparison's sigma axis [rad/s^2]: ratio 1.5 from 2.
COMPARISON_AXIS = sigma_axis(2.0, 2e4)
TABLE1_SIGMAS = (0.0, 6.0, 20.0, 120.0, 180.0)
PRECISION_WINDOW = "precision = max |e| over t in [4, 10] s (tf + 1 to t_end), median of the non-diverged seeds"


@dataclass(frozen=True)
class Variant:
    """One row label and how to build its block for a configuration."""

    name: str
    controller: str          # gain-set key: sta, nfsmc, smc, pd
    options: tuple = ()      # extra factory keywords (name, value)
    derive: Callable[[dict], dict] | None = None   # gains from the NF-SMC set (BL-SMC)

    def block(self, config: str):
        """The sampled-data block of this variant in `config` (nominal model: the paper's arm, `flexctl.paper.PAPER_ARM`)."""
        from ..laws.gain_sets import gains

        set_name = "untuned" if config == "untuned" else "tuned"
        g = self.derive(gains("nfsmc", set_name)) if self.derive else gains(self.controller, set_name)
        tau_max = DEFAULT_TAU_MAX if config == "tuned+limit" else None
        from .paper import PAPER_ARM

        return entry(self.controller).factory(dt=1e-3, tau_max=tau_max, nominal=PAPER_ARM,
                                              **{**g, **dict(self.options)})


BL_SMC = "BL-SMC (NF-SMC's lam, K, kf, phi_f)"


def _bl_smc(nf: dict) -> dict:
    """BL-SMC: NF-SMC's lambda and K, its fuzzy gain kf sat(s/phi_f) as kc sat(s/phi)."""
    return {"lam": nf["lam"], "K": nf["K"], "kc": nf["kf"], "phi": nf["phi_f"]}


VARIANTS = (
    Variant("STA", "sta"), Variant("NF-SMC", "nfsmc"), Variant("SMC", "smc"), Variant("CT-PD", "pd"),
    Variant(BL_SMC, "smc", derive=_bl_smc),
    Variant("NF-SMC, network off (gamma = 0)", "nfsmc", (("gamma", 0.0),)),
    Variant("NF-SMC, fuzzy gain off (kf = 0)", "nfsmc", (("kf", 0.0),)),
    Variant("STA, no midpoint", "sta", (("midpoint", False),)),
    Variant("NF-SMC, no midpoint", "nfsmc", (("midpoint", False),)),
    Variant("SMC, no midpoint", "smc", (("midpoint", False),)),
    Variant("CT-PD, no midpoint", "pd", (("midpoint", False),)),
)


def variants(names: Sequence[str] | None = None) -> list[Variant]:
    """The variants named (all by default).

    Examples
    --------
    >>> from flexctl.comparison import variants
    >>> [v.name for v in variants(["STA", "CT-PD"])]
    ['STA', 'CT-PD']
    """
    if names is None:
        return list(VARIANTS)
    by = {v.name: v for v in VARIANTS}
    unknown = [n for n in names if n not in by]
    if unknown:
        raise ValueError(f"unknown variant {unknown[0]!r}; known: {sorted(by)}")
    return [by[n] for n in names]


class SigmaRunner:
    """Runs `seeds` seeds at a sigma (rad/s^2) on the engine for one block; caches the divergence counts.

    Shared by the comparison, `flexctl.tune` (its breaking-sigma bisection) and
    the two-axis verdict of `flexctl.robustness` (`arm`: the true plant, the
    nominal arm by default; the block keeps its own nominal model).

    Examples
    --------
    >>> from flexctl.comparison import SigmaRunner
    >>> from flexctl.controllers import smc
    >>> SigmaRunner(smc(), seeds=2, t_end=4.5).count(6.0)
    0
    """

    def __init__(self, block, seeds: int, t_end: float, threads: int | None = None, arm: Any = None) -> None:
        from .paper import PaperSetup

        self.block, self.seeds, self.threads, self.arm = block, seeds, threads, arm
        self.setup = PaperSetup(t_end=t_end)
        self.counts: dict[float, int] = {}
        self.batches: dict[float, Any] = {}

    def batch(self, sigma: float):
        from ..sim.loops import simulate_batch
        from ..signals.reference import disturbance

        if sigma not in self.batches:
            s, T = self.setup, self.setup.T
            d = np.stack([disturbance(T, sigma, seed=k, Tw=s.Tw, scaling="acceleration") for k in range(self.seeds)])
            b = simulate_batch(self.block, T, d, arm=self.arm, theta0=s.theta0, thetaF=s.thetaF, tf=s.tf,
                               threads=self.threads)
            self.batches[sigma] = b
            self.counts[sigma] = int(b.diverged.sum())
        return self.batches[sigma]

    def count(self, sigma: float) -> int:
        self.batch(sigma)
        self.batches.pop(sigma, None)          # keep counts, not trajectories
        return self.counts[sigma]


def bracket(run: SigmaRunner, axis: Sequence[float]) -> BreakingSigma:
    """Bisection for the first level where half diverge, then its neighbours until both sides are confident."""
    n = run.seeds
    lo, hi = bisect_first(len(axis), lambda j: 2 * run.count(axis[j]) >= n)
    j = lo
    while j >= 0 and not wilson_interval(run.count(axis[j]), n)[1] < 0.5:
        j -= 1
    j = hi
    while j < len(axis) and not wilson_interval(run.count(axis[j]), n)[0] > 0.5:
        j += 1
    got = [s for s in axis if s in run.counts]          # the axis only (Table 1 sigmas are cached too)
    return breaking_sigma(got, [run.counts[s] for s in got], n)


def breaking(run: SigmaRunner, axis: Sequence[float]) -> BreakingSigma:
    """The breaking sigma of `run`: 0 where half the seeds already diverge without disturbance, else `bracket`.

    Examples
    --------
    >>> from flexctl.comparison import SigmaRunner, breaking
    >>> from flexctl.controllers import smc
    >>> breaking(SigmaRunner(smc(), seeds=2, t_end=4.5), (10.0, 1e4)).sigmas[0]
    10.0
    """
    if 2 * run.count(0.0) >= run.seeds:
        return BreakingSigma(0.0, 0.0, 0.0, (0.0,), (run.counts[0.0],), run.seeds)
    return bracket(run, axis)


@dataclass(frozen=True)
class BreakRow:
    """One row of the breaking-sigma table."""

    variant: str
    config: str
    breaking: BreakingSigma
    precision0: float
    peak_torque0: float


@dataclass(frozen=True)
class Table1Row:
    """One row of Table 1 (one variant, configuration and sigma)."""

    variant: str
    config: str
    sigma: float
    diverged: int
    n: int
    precision: float
    peak_torque: float
    saturation: float


def _metrics(batch, setup) -> list:
    from ..sim.metrics import Trajectory, compute_metrics

    return [compute_metrics(Trajectory.from_batch(batch, i), setup.theta0, setup.thetaF, setup.tf)
            for i in range(batch.theta.shape[0])]


def _median(values: Sequence[float]) -> float:
    v = [x for x in values if math.isfinite(x)]
    return float(np.median(v)) if v else math.nan


def _rows_for(variant: Variant, config: str, seeds: int, t_end: float, axis: Sequence[float],
              sigmas: Sequence[float]) -> tuple[BreakRow, list[Table1Row]]:
    run = SigmaRunner(variant.block(config), seeds, t_end)
    t1 = []
    for s in sigmas:
        b = run.batch(float(s))
        ms = _metrics(b, run.setup)
        t1.append(Table1Row(variant.name, config, float(s), int(b.diverged.sum()), seeds,
                            _median([m.precision for m in ms]), _median([max(m.peak_torque) for m in ms]),
                            _median([max(m.saturation_fraction) for m in ms])))
    nominal = _metrics(run.batch(0.0), run.setup)[0]
    run.batches.clear()
    br = breaking(run, axis)
    return BreakRow(variant.name, config, br, float(nominal.precision), float(max(nominal.peak_torque))), t1


def _job(args: tuple) -> tuple:
    name, config, seeds, t_end, axis, sigmas = args
    return _rows_for(variants([name])[0], config, seeds, t_end, axis, sigmas)


@renamed_keywords(processes="workers")
def run_comparison(configs: Sequence[str] = CONFIGS, names: Sequence[str] | None = None, seeds: int = 20,
                   t_end: float = 10.0, axis: Sequence[float] = COMPARISON_AXIS,
                   sigmas: Sequence[float] = TABLE1_SIGMAS, workers: int = 1,
                   progress: Callable[[str], None] | None = None) -> tuple[list[BreakRow], list[Table1Row]]:
    """Every variant in every configuration: the breaking-sigma rows and the Table 1 rows.

    Examples
    --------
    >>> from flexctl.comparison import run_comparison
    >>> br, t1 = run_comparison(["tuned"], ["CT-PD"], seeds=2, t_end=4.5, axis=(10.0, 100.0, 1000.0),
    ...                         sigmas=(0.0,))
    >>> br[0].variant, t1[0].diverged
    ('CT-PD', 0)
    """
    for c in configs:
        if c not in CONFIGS:
            raise ValueError(f"config must be one of {CONFIGS}, got {c!r}")
    if isinstance(seeds, bool) or not isinstance(seeds, int) or seeds < 1:
        raise ValueError(f"seeds must be an int >= 1, got {seeds!r}")
    sig = tuple(float(s) for s in sigmas)
    if 0.0 not in sig:
        sig = (0.0,) + sig
    jobs = [(v.name, c, seeds, t_end, tuple(axis), sig) for c in configs for v in variants(names)]
    if workers > 1:
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(max_workers=workers) as ex:
            results = list(ex.map(_job, jobs))
    else:
        results = []
        for j in jobs:
            results.append(_job(j))
            if progress:
                progress(f"{j[0]} ({j[1]})")
    breaks = [r[0] for r in results]
    t1 = [row for r in results for row in r[1] if row.sigma in tuple(float(s) for s in sigmas)]
    return breaks, t1


def _g(v: float, fmt: str = ".2g") -> str:
    return "–" if not math.isfinite(v) else format(v, fmt)


def breaking_markdown(rows: Sequence[BreakRow]) -> str:
    """The breaking-sigma table (Markdown)."""
    n = rows[0].breaking.n if rows else 0
    head = [f"Breaking sigma [rad/s^2] (the smallest sigma of the ratio-1.5 axis at which at least half of "
            f"{n} seeds diverge; [interval]: from the largest sigma where fewer than half diverge, to the "
            "smallest where more than half do, both at 95 % Wilson confidence). sigma = 0 "
            f"{PRECISION_WINDOW.split(', median')[0]}.", "",
            "| variant | gains | breaking sigma [interval] | diverged seeds around it | sigma=0 precision [rad] "
            "| sigma=0 peak torque [N m] |",
            "|---|---|---|---|---|---|"]
    lines = []
    for r in rows:
        b = r.breaking
        around = ", ".join(f"{s:g}: {k}/{b.n}" for s, k in zip(b.sigmas, b.diverged)
                           if (math.isinf(b.value) and s == b.sigmas[-1]) or
                           (not math.isinf(b.value) and b.low <= s <= (b.high if math.isfinite(b.high) else s)))
        lines.append(f"| {r.variant} | {r.config} | {b.label()} | {around} | {_g(r.precision0)} | "
                     f"{_g(r.peak_torque0)} |")
    return "\n".join(head + lines)


def _pivot(rows: Sequence[Table1Row], cell: Callable[[Table1Row], str]) -> list[str]:
    sigmas = sorted({r.sigma for r in rows})
    keys = list(dict.fromkeys((r.variant, r.config) for r in rows))
    by = {(r.variant, r.config, r.sigma): r for r in rows}
    lines = ["| variant | gains | " + " | ".join(f"sigma = {s:g}" for s in sigmas) + " |",
             "|---|---|" + "---|" * len(sigmas)]
    for v, c in keys:
        lines.append(f"| {v} | {c} | " + " | ".join(cell(by[(v, c, s)]) if (v, c, s) in by else ""
                                                  for s in sigmas) + " |")
    return lines


def table1_markdown(rows: Sequence[Table1Row]) -> str:
    """Table 1 (Markdown), three parts: precision, divergence with Wilson intervals, torque.

    Examples
    --------
    >>> from flexctl.comparison import Table1Row, table1_markdown
    >>> print(table1_markdown([Table1Row("STA", "tuned", 6.0, 1, 20, 2e-4, 0.9, 0.0)]).splitlines()[-1])
    | STA | tuned | 0.9 N m, 0.0 % |
    """
    n = rows[0].n if rows else 0
    prec = _pivot(rows, lambda r: _g(r.precision))
    div = _pivot(rows, lambda r: "{}/{} [{:.2f}, {:.2f}]".format(r.diverged, r.n, *wilson_interval(r.diverged, r.n)))
    torque = _pivot(rows, lambda r: f"{_g(r.peak_torque)} N m, {_g(100 * r.saturation, '.1f')} %")
    return "\n".join(
        [f"**Table 1a — precision [rad]**, {PRECISION_WINDOW}; {n} seeds; sigma in rad/s^2 (the paper's axis). "
         "– : every seed diverged.", ""] + prec +
        ["", f"**Table 1b — diverged seeds** of {n}, with the 95 % Wilson interval of the fraction.", ""] + div +
        ["", "**Table 1c — torque**: median peak |tau| over both joints, and the median fraction of samples at "
         "the torque limit (0 without a limit).", ""] + torque)


def _find(rows: Sequence[BreakRow], variant: str, config: str) -> BreakRow:
    return next(r for r in rows if r.variant == variant and r.config == config)


def verdict(rows: Sequence[BreakRow]) -> list[str]:
    """Statements read off the breaking-sigma rows, each marked as holding in every configuration or not.

    One controller is more robust than another in a configuration when its
    breaking sigma is larger and the two intervals do not overlap; otherwise
    they are statistically as robust. A statement "holds for every gain set"
    when its reading is the same in every configuration.
    """
    configs = [c for c in CONFIGS if any(r.config == c for r in rows)]

    def compare(a: str, b: str) -> dict[str, str]:
        out = {}
        for c in configs:
            x, y = _find(rows, a, c).breaking, _find(rows, b, c).breaking
            if x.value > y.value and x.low >= y.high:
                out[c] = "more robust than"
            elif y.value > x.value and y.low >= x.high:
                out[c] = "less robust than"
            else:       # the same breaking sigma, or intervals that overlap
                out[c] = "statistically as robust as"
        return out

    def sentence(a: str, b: str, b_text: str | None = None) -> str:
        res = compare(a, b)
        vals = "; ".join(f"{c}: {_find(rows, a, c).breaking.label()} vs {_find(rows, b, c).breaking.label()}"
                         for c in configs)
        kinds = set(res.values())
        target = b_text or b
        if len(kinds) == 1:
            return f"**Holds for every gain set:** {a} is {next(iter(kinds))} {target} ({vals})."
        per = "; ".join(f"{c}: {res[c]}" for c in configs)
        return f"**Depends on the gain set:** {a} vs {target}: {per} ({vals})."

    def precision(a: str, b: str) -> str:
        ratio = {c: _find(rows, a, c).precision0 / _find(rows, b, c).precision0 for c in configs}
        better = {c: r < 1 for c, r in ratio.items()}
        equal = {c: math.isclose(_find(rows, a, c).precision0, _find(rows, b, c).precision0, rel_tol=0.1)
                 for c in configs}
        vals = "; ".join(f"{c}: {_find(rows, a, c).precision0:.2g} vs {_find(rows, b, c).precision0:.2g} rad"
                         for c in configs)
        words = {c: "as precise as (within 10 %)" if equal[c] else "more precise than" if better[c]
                 else "less precise than" for c in configs}
        if len(set(words.values())) == 1:
            return f"**Holds for every gain set:** at sigma = 0, {a} is {words[configs[0]]} {b} ({vals})."
        per = "; ".join(f"{c}: {words[c]}" for c in configs)
        return f"**Depends on the gain set:** at sigma = 0, {a} vs {b}: {per} ({vals})."

    present = {(r.variant, r.config) for r in rows}
    have = lambda *names: all((n, c) in present for n in names for c in configs)  # noqa: E731
    pairs = [("NF-SMC", "STA", None), ("NF-SMC", BL_SMC, None), ("NF-SMC", "NF-SMC, network off (gamma = 0)", None),
             ("NF-SMC", "NF-SMC, fuzzy gain off (kf = 0)", None), ("NF-SMC", "CT-PD", None), ("STA", "CT-PD", None)]
    pairs += [(n, f"{n}, no midpoint", "itself without the mid-sample prediction")
              for n in ("STA", "NF-SMC", "SMC", "CT-PD")]
    out = [sentence(a, b, text) for a, b, text in pairs if have(a, b)]
    if have("NF-SMC", "STA"):
        out.insert(1, precision("NF-SMC", "STA"))
    limited = [r for r in rows if r.config == "tuned+limit"]
    values = {r.breaking.value for r in limited}
    if limited and len(values) == 1:
        out.append(f"**Under the torque limit** ({DEFAULT_TAU_MAX[0]:g}, {DEFAULT_TAU_MAX[1]:g}) N m "
                   f"every variant, baselines and ablations included, breaks at sigma = {values.pop():g} rad/s^2: "
                   "the actuator, not the control law, sets the ceiling.")
    return out


def summary_markdown(rows: Sequence[BreakRow]) -> str:
    """The short summary for the README: the main readings, with their numbers.

    Examples
    --------
    >>> from flexctl.comparison import BreakRow, summary_markdown
    >>> from flexctl.stats import breaking_sigma
    >>> rows = [BreakRow(v, c, breaking_sigma([10.0, 20.0], [0, 20], 20), 1e-5, 0.8)
    ...         for v in ("STA", "NF-SMC", "CT-PD") for c in ("untuned", "tuned", "tuned+limit")]
    >>> summary_markdown(rows).splitlines()[0][:40]
    '- **NF-SMC vs STA.** Breaking sigma (hal'
    """
    configs = [c for c in CONFIGS if any(r.config == c for r in rows)]
    get = lambda v, c: _find(rows, v, c)  # noqa: E731
    label = lambda v: "; ".join(f"{c} {get(v, c).breaking.label()}" for c in configs)  # noqa: E731
    out = [f"- **NF-SMC vs STA.** Breaking sigma (half of 20 seeds diverge, rad/s^2 [95 % interval]): "
           f"NF-SMC {label('NF-SMC')}; STA {label('STA')}. At sigma = 0 both track to "
           f"{max(get('NF-SMC', c).precision0 for c in configs):.2g} rad or better."]
    if not {"NF-SMC", "STA"} <= {r.variant for r in rows}:
        return "- (the summary needs the STA and NF-SMC rows)"
    if "CT-PD" in {r.variant for r in rows}:
        out.append(f"- **Baseline.** A computed-torque PD through the same decoupling: {label('CT-PD')}.")
    names = {r.variant for r in rows}
    if "NF-SMC, network off (gamma = 0)" in names:
        out.append("- **Where NF-SMC's robustness comes from.** Network off (gamma = 0): "
                   f"{label('NF-SMC, network off (gamma = 0)')}; fuzzy gain off: "
                   f"{label('NF-SMC, fuzzy gain off (kf = 0)')}; the boundary-layer SMC with NF-SMC's lambda, "
                   f"K and kf: {label(BL_SMC)}.")
    limited = {get(v, "tuned+limit").breaking.value for v in names} if "tuned+limit" in configs else set()
    if len(limited) == 1:
        out.append(f"- **Torque limit.** Under ({DEFAULT_TAU_MAX[0]:g}, {DEFAULT_TAU_MAX[1]:g}) N m every "
                   f"variant breaks at sigma = {limited.pop():g} rad/s^2: the actuator sets the ceiling.")
    return "\n".join(out)


# ----------------------------------------------------------------- writing
#: Markers of the generated blocks in README.md and docs/ (``update_docs``).
BEGIN, END = "<!-- flexctl demo: {} begin -->", "<!-- flexctl demo: {} end -->"


def gain_sets_markdown() -> str:
    """The shipped gain sets with their provenance (Markdown)."""
    from ..laws.gain_sets import CONTROLLER_NAMES, load_gain_sets

    lines = ["| controller | set | gains | provenance |", "|---|---|---|---|"]
    for c, sets in load_gain_sets().items():
        for name, e in sets.items():
            g = e.get("gains")
            gtxt = "none" if g is None else ", ".join(f"{k} = {v:.4g}" if isinstance(v, (int, float)) else f"{k} = {v}"
                                                     for k, v in g.items())
            p = e["provenance"]
            ptxt = p.get("note") or (f"`{p['command']}`; {p['objective']}; {p['search']}; {p['seeds']} seeds; "
                                     f"{p['runs']} runs; {p['date']}")
            lines.append(f"| {CONTROLLER_NAMES[c]} | {name} | {gtxt} | {ptxt} |")
    return "\n".join(lines)


def plot_breaking(rows: Sequence[BreakRow], path: str | Path) -> Path:
    """Breaking sigma with its interval per variant, one marker per gain configuration (log axis)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    names = list(dict.fromkeys(r.variant for r in rows))
    configs = [c for c in CONFIGS if any(r.config == c for r in rows)]
    fig, ax = plt.subplots(figsize=(10, 0.45 * len(names) + 1.5))
    for k, (c, marker) in enumerate(zip(configs, "osD")):
        for i, v in enumerate(names):
            r = next((x for x in rows if x.variant == v and x.config == c), None)
            if r is None:
                continue
            b = r.breaking
            y = i + (k - (len(configs) - 1) / 2) * 0.22        # offset: every configuration visible
            if b.value == 0:                                    # diverges without any disturbance
                ax.plot(1.0, y, "x", color=f"C{k}", ms=8, mew=2)
                ax.annotate(r"diverges at $\sigma = 0$", (1.0, y), xytext=(8, 0), textcoords="offset points",
                            va="center", fontsize=7, color=f"C{k}")
                continue
            val = b.value if math.isfinite(b.value) else b.sigmas[-1]
            lo, hi = max(b.low, 1.0), b.high if math.isfinite(b.high) else val
            ax.plot([lo, hi], [y, y], color=f"C{k}", lw=2, alpha=0.6)
            ax.plot(val, y, marker, color=f"C{k}", label=c if i == 0 else None)
    ax.set_xscale("log")
    ax.set_xlim(left=0.8)
    ax.set_yticks(range(len(names)), names, fontsize=8)
    ax.invert_yaxis()
    ax.set_xlabel(r"breaking $\sigma$ [rad/s$^2$] (half of the seeds diverge; bar: 95 % interval)")
    ax.grid(True, axis="x", alpha=0.3)
    ax.legend(title="gains", loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def write_comparison(out: str | Path, breaks: Sequence[BreakRow], t1: Sequence[Table1Row]) -> dict[str, Path]:
    """Write ``breaking_sigma.md``, ``table1.md``, ``verdict.md``, ``gain_sets.md``, CSVs and ``breaking_sigma.png``.

    Each file is written to a temporary name and renamed, so an interrupted run leaves no half file.
    """
    import csv
    import io

    d = Path(out)
    d.mkdir(parents=True, exist_ok=True)
    texts = {"breaking_sigma.md": breaking_markdown(breaks) + "\n", "table1.md": table1_markdown(t1) + "\n",
             "verdict.md": "\n".join(f"- {v}" for v in verdict(breaks)) + "\n",
             "gain_sets.md": gain_sets_markdown() + "\n",
             "summary.md": summary_markdown(breaks) + "\n"}
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["variant", "gains", "breaking_sigma", "low", "high", "sigmas", "diverged", "seeds",
                "precision0_rad", "peak_torque0_Nm"])
    for r in breaks:
        b = r.breaking
        w.writerow([r.variant, r.config, b.value, b.low, b.high, " ".join(f"{s:g}" for s in b.sigmas),
                    " ".join(map(str, b.diverged)), b.n, r.precision0, r.peak_torque0])
    texts["breaking_sigma.csv"] = buf.getvalue()
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["variant", "gains", "sigma", "diverged", "seeds", "precision_rad", "peak_torque_Nm",
                "saturation_fraction"])
    for r in t1:
        w.writerow([r.variant, r.config, r.sigma, r.diverged, r.n, r.precision, r.peak_torque, r.saturation])
    texts["table1.csv"] = buf.getvalue()
    paths = write_texts(d, texts)
    paths["breaking_sigma.png"] = plot_breaking(breaks, d / "breaking_sigma.png")
    return paths


def write_texts(folder: str | Path, texts: dict[str, str]) -> dict[str, Path]:
    """Write each ``{name: text}`` into `folder` through a temporary name and a rename (an interrupted
    write leaves the previous file); returns ``{name: path}``.

    Examples
    --------
    >>> import tempfile
    >>> from flexctl.comparison import write_texts
    >>> write_texts(tempfile.mkdtemp(), {"a.md": "x"})["a.md"].read_text()
    'x'
    """
    import os

    d = Path(folder)
    d.mkdir(parents=True, exist_ok=True)
    paths = {}
    for name, text in texts.items():
        tmp = d / (name + ".tmp")
        tmp.write_text(text)
        os.replace(tmp, d / name)
        paths[name] = d / name
    return paths


def update_docs(root: str | Path, comparison_dir: str | Path) -> list[Path]:
    """Splice the generated tables into the marked blocks of ``README.md`` and ``docs/*.md`` under `root`.

    A block ``<!-- flexctl demo: NAME begin -->`` ... ``end -->`` receives the
    file ``NAME`` of `comparison_dir` (e.g. ``breaking_sigma.md``); a block whose file
    `comparison_dir` lacks is left as it is. Returns the files changed.
    """
    import re

    import shutil

    root, src = Path(root), Path(comparison_dir)
    changed = []
    png = src / "breaking_sigma.png"
    if png.exists() and (root / "docs" / "figures").is_dir():
        shutil.copyfile(png, root / "docs" / "figures" / "comparison_breaking_sigma.png")
    for f in [root / "README.md", *sorted((root / "docs").glob("*.md"))]:
        if not f.exists():
            continue
        text = f.read_text()
        new = text
        for name in re.findall(r"<!-- flexctl demo: (\S+) begin -->", text):
            if not (src / name).exists():          # a block this folder has no file for stays as it is
                continue
            body = (src / name).read_text().strip()
            pattern = re.compile(re.escape(BEGIN.format(name)) + r".*?" + re.escape(END.format(name)), re.S)
            new = pattern.sub(lambda _m: f"{BEGIN.format(name)}\n{body}\n{END.format(name)}", new)
        if new != text:
            f.write_text(new)
            changed.append(f)
    return changed


def generated_block(text: str, name: str) -> str:
    """The body of the generated block `name` in `text` (for tests)."""
    import re

    m = re.search(re.escape(BEGIN.format(name)) + r"\n(.*?)\n" + re.escape(END.format(name)), text, re.S)
    if not m:
        raise ValueError(f"no generated block {name!r}")
    return m.group(1)
