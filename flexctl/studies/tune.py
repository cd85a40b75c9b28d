"""One tuning protocol for every controller: maximise the breaking sigma under stated constraints.

The objective, the same for every controller:

- **maximise** the breaking sigma: the smallest sigma of the geometric axis
  `flexctl.stats.sigma_axis` (ratio 1.5, sigma in rad/s^2, the paper's
  acceleration axis) at which at least half of `seeds` seeds diverge, found by
  bisection on the axis (divergence is taken as monotone in sigma);
- **subject to**, on the nominal move (sigma = 0): precision (``max |e|`` for
  t >= tf + 1 s) <= 1e-3 rad, and no sample at the torque limit (the limit,
  `DEFAULT_TAU_MAX` = (2.0, 0.8) N m, is on throughout, so the applied torque
  never exceeds it; the nominal move must not lean on it);
- **inside** sampled-data bounds on the gains at Ts = 1 ms (`SPACES`):
  lambda Ts <= 0.1, K Ts <= 0.5, STA k2 Ts <= 11 rad/s^2 per sample
  (L <= 1e4 rad/s^3), NF-SMC gamma Ts <= 5.

Ties on the breaking sigma are broken by the smaller sigma = 0 precision.

The search is documented and seeded: a scrambled Sobol sequence
(`scipy.stats.qmc.Sobol`) over the log of the gain box, the untuned gains
as the first candidate, then a second Sobol stage in a box 4 times narrower
(in log space) around the best candidates of the first. Every evaluated
candidate is one fsync'ed JSON line of the result file (the sweep's
format): a killed tuning run resumes where it stopped and gives the same
result. Candidates run in parallel on a process pool, each on the compiled
engine.
"""

from __future__ import annotations

import datetime
import hashlib
import json
import math
import os
import sys
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from ..blocks.controller import DEFAULT_TAU_MAX
from ..laws.gains import levant_gains
from ..laws.registry import controller_keys, entry
from .stats import bisect_first, sigma_axis
from .._deprecate import renamed_keywords

__all__ = ["SPACES", "UNTUNED", "ROBUST_SPACES", "ROBUST_UNTUNED", "ROBUST_OPTIONS", "OBJECTIVES", "Candidate",
           "TuneResult", "make_tuned_controller", "evaluate", "tune", "write_gain_sets", "PRECISION_LIMIT",
           "TUNE_AXIS"]

#: Required sigma = 0 precision [rad].
PRECISION_LIMIT = 1e-3
#: The sigma axis of the objective [rad/s^2] (ratio 1.5).
TUNE_AXIS = sigma_axis(1.0, 1e4)

#: Gain boxes (low, high) searched in log space, one per registered controller
#: (`flexctl.laws.registry`); per-joint equal gains. The STA and the composite SMC's slow STA are
#: parametrized by L (k1 = 1.5 sqrt(L), k2 = 1.1 L, Levant's rule); the composite SMC also by its
#: linear reaching gain K (the sampled-data bound K Ts <= 0.5) and the fast loop's target damping
#: zeta_f of `flexctl.controllers.fast_gain`.
SPACES: dict[str, dict[str, tuple[float, float]]] = {
    "sta": {"lam": (1.0, 100.0), "L": (10.0, 1e4), "phi": (1e-3, 0.2)},
    "nfsmc": {"lam": (1.0, 100.0), "K": (1.0, 500.0), "gamma": (1.0, 5000.0), "kf": (0.1, 100.0),
              "phi_f": (5e-3, 1.0)},
    "smc": {"lam": (1.0, 100.0), "K": (1.0, 500.0), "kc": (0.1, 100.0), "phi": (5e-3, 1.0)},
    "pd": {"lam": (1.0, 100.0), "K": (1.0, 500.0)},
    "composite": {"lam": (1.0, 100.0), "K": (1.0, 500.0), "L": (1.0, 1e4), "zeta_f": (0.3, 1.0)},
}


def _search_point(key: str) -> dict[str, float]:
    """The registry's default gains of `key` in the coordinates of its space (``L = (k1 / 1.5)^2``);
    a coordinate the defaults do not set takes the law's own default."""
    if key not in SPACES:
        raise ValueError(f"flexctl.tune: controller {key!r} of the registry has no gain box in SPACES")
    g = {**entry(key).law.default_gains, **entry(key).defaults}
    if "L" in SPACES[key]:
        g["L"] = (g["k1"] / 1.5) ** 2
    return {k: float(g[k]) for k in SPACES[key]}


#: The untuned gains (`flexctl.laws.registry` defaults, see docs/controllers.md) in the coordinates of
#: `SPACES`: the first candidate of every search.
UNTUNED: dict[str, dict[str, float]] = {k: _search_point(k) for k in controller_keys()}

#: The objectives: ``"sigma"`` (breaking sigma on the nominal plant, the module docstring) and
#: ``"robust"`` (breaking sigma at the worst plant of an uncertainty box, `flexctl.tune_robust`).
OBJECTIVES = ("sigma", "robust")
#: Gain boxes of the robust objective: those of `SPACES`.
ROBUST_SPACES: dict[str, dict[str, tuple[float, float]]] = SPACES
#: The first candidate of the robust search: the untuned gains.
ROBUST_UNTUNED: dict[str, dict[str, float]] = UNTUNED
#: Fixed factory options of the robust objective, per controller. The composite damps the two lowest
#: locked-joint modes only (the margin map of docs/controllers.md: damping the 2.67 Hz mode through the
#: joints is fragile) and its slow STA has the boundary layer phi = 0.01 rad/s (smooth at the end point).
ROBUST_OPTIONS: dict[str, dict[str, Any]] = {"sta": {}, "nfsmc": {}, "smc": {}, "pd": {},
                                             "composite": {"modes": [0, 1], "phi": 0.01}}


def _block_gains(controller: str, g: dict[str, float]) -> dict[str, Any]:
    """Factory keywords of search coordinates `g`."""
    g = dict(g)
    if "L" in g:                # Levant's rule (the STA and the composite SMC's slow STA)
        k1, k2 = levant_gains(g.pop("L"))
        g.update(k1=float(k1[0]), k2=float(k2[0]))
    return g


def make_tuned_controller(controller: str, gains: dict[str, float], Ts: float = 1e-3,
                          tau_max: Any = DEFAULT_TAU_MAX, **options: Any):
    """The sampled-data block of `controller` (``"sta"``, ``"nfsmc"``, ``"smc"``, ``"pd"``, ``"composite"``) at search point `gains`.

    Tuning searches on the paper's experiment: the nominal model is
    `flexctl.paper.PAPER_ARM` (first order) unless `options` give ``nominal``.

    Examples
    --------
    >>> from flexctl.tune import make_tuned_controller
    >>> c = make_tuned_controller("sta", {"lam": 10.0, "L": 400.0, "phi": 0.01})
    >>> c.params["sta_k1"].tolist(), c.dt
    ([30.0, 30.0], 0.001)
    """
    factory = entry(controller).factory
    from .paper import PAPER_ARM

    options = {"nominal": PAPER_ARM, **options}
    return factory(dt=Ts, tau_max=tau_max, **options, **_block_gains(controller, gains))


@dataclass(frozen=True)
class Candidate:
    """One evaluated gain set: the objective and the constraint values."""

    key: str
    stage: int
    gains: dict
    feasible: bool
    breaking_sigma: float
    precision: float
    saturation: float
    runs: int
    why: str = ""
    #: Fraction of the objective's plants on which the constraints hold (1 plant for ``"sigma"``).
    passed: float = 1.0
    #: Worst residual tip vibration [m] (robust objective, vibration controllers; None otherwise).
    residual: float | None = None

    def score(self) -> tuple:
        """Sort key: feasible first, then more plants passing, larger breaking sigma, smaller precision."""
        bs = self.breaking_sigma if math.isfinite(self.breaking_sigma) else 1e300
        return (self.feasible, self.passed if not self.feasible else 1.0, bs,
                -self.precision if math.isfinite(self.precision) else -1e300)


def _key(controller: str, gains: dict[str, float], objective: str = "sigma") -> str:
    items: list = [controller, sorted((k, float(f"{v:.12g}")) for k, v in gains.items())]
    if objective != "sigma":                # the sigma objective keeps the keys of its shipped result files
        items.append(objective)
    text = json.dumps(items)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def evaluate(controller: str, gains: dict[str, float], seeds: int = 10, t_end: float = 10.0,
             axis: Sequence[float] = TUNE_AXIS, tau_max: Any = DEFAULT_TAU_MAX, stage: int = 0,
             threads: int | None = 1, objective: str = "sigma", protocol: Any = None) -> Candidate:
    """Evaluate one gain set under the protocol of the module docstring.

    With ``objective="robust"`` the protocol is `flexctl.tune_robust`'s
    (`protocol`, default `flexctl.tune_robust.robust_protocol()`; `seeds` and
    `t_end` are then those of the protocol).

    Examples
    --------
    >>> from flexctl.tune import evaluate, UNTUNED
    >>> c = evaluate("pd", {"lam": 20.0, "K": 50.0}, seeds=2, t_end=4.5, axis=(10.0, 100.0, 1000.0))
    >>> c.feasible, c.breaking_sigma > 0
    (True, True)
    >>> evaluate("pd", UNTUNED["pd"], seeds=2, t_end=4.5).why
    'precision 0.00125 rad > 0.001'
    """
    from ..sim.loops import simulate_batch
    from ..sim.metrics import Trajectory, compute_metrics
    from .comparison import SigmaRunner
    from .paper import PaperSetup

    if objective not in OBJECTIVES:
        raise ValueError(f"objective must be one of {OBJECTIVES}, got {objective!r}")
    if objective == "robust":
        return _evaluate_robust(controller, gains, axis, tau_max, stage, threads, protocol)
    setup = PaperSetup(t_end=t_end)
    T = setup.T
    ctrl = make_tuned_controller(controller, gains, setup.Ts, tau_max)
    nominal = simulate_batch(ctrl, T, np.zeros((2, T.size)), threads=threads)
    m = compute_metrics(Trajectory.from_batch(nominal, 0), setup.theta0, setup.thetaF, setup.tf)
    runs = 1
    key = _key(controller, gains)
    if m.diverged or not m.precision <= PRECISION_LIMIT or max(m.saturation_fraction) > 0:
        why = ("diverged at sigma = 0" if m.diverged else
               f"precision {m.precision:.3g} rad > {PRECISION_LIMIT:g}" if not m.precision <= PRECISION_LIMIT
               else f"saturates on the nominal move ({max(m.saturation_fraction):.1%} of samples)")
        return Candidate(key, stage, dict(gains), False, 0.0, float(m.precision), max(m.saturation_fraction),
                         runs, why, passed=0.0)

    run = SigmaRunner(ctrl, seeds, t_end, threads)
    _, hi = bisect_first(len(axis), lambda j: 2 * run.count(axis[j]) >= seeds)
    bs = axis[hi] if hi < len(axis) else math.inf
    return Candidate(key, stage, dict(gains), True, bs, float(m.precision), 0.0, runs + seeds * len(run.counts))


def _evaluate_robust(controller: str, gains: dict[str, float], axis: Sequence[float], tau_max: Any, stage: int,
                     threads: int | None, protocol: Any) -> Candidate:
    """`evaluate` under the robust objective (`flexctl.tune_robust`)."""
    from .tune_robust import check_plants, robust_protocol, worst_corner_count

    protocol = protocol if protocol is not None else robust_protocol()
    ctrl = make_tuned_controller(controller, gains, 1e-3, tau_max, **ROBUST_OPTIONS.get(controller, {}))
    v = check_plants(controller, ctrl, protocol, threads)
    key = _key(controller, gains, "robust")
    residual = None if math.isnan(v.residual) else float(v.residual)
    if not v.feasible:
        return Candidate(key, stage, dict(gains), False, 0.0, float(v.precision), float(v.saturation), v.runs,
                         v.why, passed=v.passed, residual=residual)
    counts: dict[int, int] = {}

    def broken(j: int) -> bool:
        counts[j] = worst_corner_count(controller, ctrl, protocol, axis[j], threads)
        return 2 * counts[j] >= protocol.seeds

    _, hi = bisect_first(len(axis), broken)
    bs = axis[hi] if hi < len(axis) else math.inf
    runs = v.runs + len(counts) * protocol.seeds * len(protocol.corners)
    return Candidate(key, stage, dict(gains), True, bs, float(v.precision), 0.0, runs, "", 1.0, residual)


def _sobol(space: dict[str, tuple[float, float]], n: int, seed: int) -> list[dict[str, float]]:
    from scipy.stats import qmc

    names = list(space)
    lo = np.log([space[k][0] for k in names])
    hi = np.log([space[k][1] for k in names])
    m = max(1, math.ceil(math.log2(max(n, 1))))
    u = qmc.Sobol(len(names), scramble=True, seed=seed).random_base2(m)[:n]
    x = np.exp(lo + u * (hi - lo))
    return [{k: float(f"{v:.4g}") for k, v in zip(names, row)} for row in x]


def _shrink(space: dict[str, tuple[float, float]], centre: dict[str, float], factor: float = 4.0
            ) -> dict[str, tuple[float, float]]:
    out = {}
    for k, (a, b) in space.items():
        half = (math.log(b) - math.log(a)) / (2 * factor)
        c = min(max(math.log(max(centre[k], a)), math.log(a) + half), math.log(b) - half)
        out[k] = (math.exp(c - half), math.exp(c + half))
    return out


@dataclass
class TuneResult:
    """Outcome of `tune`: the best candidate, every candidate, and the provenance of the run."""

    controller: str
    best: Candidate
    untuned: Candidate
    candidates: list = field(repr=False)
    runs: int = 0
    provenance: dict = field(default_factory=dict)
    objective: str = "sigma"

    def gain_set(self) -> dict[str, Any]:
        """The tuned gain set with its provenance, as stored in ``flexctl/gain_sets.json``.

        A robust set also records the worst residual tip vibration and the
        fixed factory options (the law variant) it was tuned with.
        """
        g = _block_gains(self.controller, self.best.gains)
        if self.objective == "robust":
            g.update(ROBUST_OPTIONS.get(self.controller, {}))
        out = {"gains": g, "search_point": self.best.gains, "breaking_sigma": self.best.breaking_sigma,
               "precision": self.best.precision, "provenance": self.provenance}
        if self.objective == "robust":
            out.update(feasible=self.best.feasible, why=self.best.why, residual=self.best.residual)
        return out


def _evaluate_job(args: tuple) -> dict[str, Any]:
    controller, gains, seeds, t_end, axis, tau_max, stage, objective, protocol = args
    c = evaluate(controller, gains, seeds, t_end, axis, tau_max, stage, objective=objective, protocol=protocol)
    return c.__dict__


def _run_stage(controller: str, points: list[dict], stage: int, seeds: int, t_end: float, axis: Sequence[float],
               tau_max: Any, done: dict[str, Candidate], fh, pool, bar, objective: str = "sigma",
               protocol: Any = None) -> None:
    from .sweep import append_row

    todo, keys = [], set()
    for g in points:
        k = _key(controller, g, objective)
        if k not in done and k not in keys:
            todo.append(g)
            keys.add(k)
    bar.advance(len(points) - len(todo), note="resumed" if len(todo) < len(points) else "")
    jobs = [(controller, g, seeds, t_end, tuple(axis), tau_max, stage, objective, protocol) for g in todo]
    results = pool.map(_evaluate_job, jobs) if pool is not None else map(_evaluate_job, jobs)
    for row in results:
        append_row(fh, row)
        done[row["key"]] = Candidate(**row)
        bar.advance(note=f"stage {stage}: sigma_break {row['breaking_sigma']:g}" if row["feasible"]
                    else f"stage {stage}: infeasible ({row['passed']:.0%} of plants pass)")


@renamed_keywords(max_workers="workers")
def tune(controller: str, candidates: int = 64, refine: int = 32, seeds: int | None = None, t_end: float = 10.0,
         seed: int = 0, out: str | os.PathLike = "tune.jsonl", workers: int | None = None,
         progress: bool = True, axis: Sequence[float] = TUNE_AXIS, tau_max: Any = DEFAULT_TAU_MAX,
         command: str | None = None, objective: str = "sigma", protocol: Any = None) -> TuneResult:
    """Tune `controller` under the module's protocol; resumable through `out`.

    Parameters
    ----------
    controller : str
        What to tune: a key of `flexctl.laws.registry` (``"sta"``, ``"nfsmc"``,
        ``"smc"``, ``"pd"``, ``"composite"``); `SPACES` holds the searched gains.
    candidates, refine : int
        Sobol points of the first stage (the untuned gains are added) and of the refinement.
    seeds : int, optional
        Seeds per sigma in the breaking-sigma bisection (default 10; 5 per
        corner for the robust objective).
    t_end : float
        Run length [s] (> 4.5: precision is taken over t >= tf + 1 s; > 6 for
        the robust objective, whose precision is taken over t >= 6 s).
    seed : int
        Seed of the Sobol scrambling.
    out : path
        JSON-lines file of the evaluated candidates; a rerun resumes from it.
    workers : int, optional
        Worker processes (default: all cores; 1 runs in this process);
        ``max_workers=``, its old name, is a deprecated alias.
    progress : bool
        Show a progress bar on standard error.
    axis, tau_max
        The sigma axis of the objective and the torque limit.
    command : str, optional
        The command line recorded in the provenance (default: ``sys.argv``).
    objective : {"sigma", "robust"}
        The breaking sigma on the nominal plant, or at the worst plant of an
        uncertainty box under constraints on every sampled plant
        (`flexctl.tune_robust`).
    protocol : flexctl.tune_robust.RobustProtocol, optional
        The robust objective's plants and limits (default `robust_protocol()`);
        it then sets the seeds and the run length.

    Returns
    -------
    TuneResult

    Raises
    ------
    ValueError
        For an unknown controller or a bad count (named).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from flexctl.tune import tune
    >>> r = tune("pd", candidates=2, refine=1, seeds=2, t_end=4.5, out=pathlib.Path(tempfile.mkdtemp()) / "t.jsonl",
    ...          workers=1, progress=False, axis=(10.0, 100.0, 1000.0))
    >>> r.best.feasible, r.best.score() >= r.untuned.score()
    (True, True)
    """
    from ..progress import Progress
    from .sweep import read_rows, truncate_partial_line

    if objective not in OBJECTIVES:
        raise ValueError(f"objective must be one of {OBJECTIVES}, got {objective!r}")
    spaces, untuned = (SPACES, UNTUNED) if objective == "sigma" else (ROBUST_SPACES, ROBUST_UNTUNED)
    if controller not in spaces:
        raise ValueError(f"controller must be one of {sorted(spaces)} for objective {objective!r}, got {controller!r}")
    if seeds is None:
        seeds = 10 if objective == "sigma" else 5
    for name, v, low in (("candidates", candidates, 1), ("refine", refine, 0), ("seeds", seeds, 1),
                         ("seed", seed, 0)):
        if isinstance(v, bool) or not isinstance(v, int) or v < low:
            raise ValueError(f"{name} must be an int >= {low}, got {v!r}")
    if not (isinstance(t_end, (int, float)) and math.isfinite(t_end) and t_end > 4.0):
        raise ValueError(f"t_end must be > 4 s (the move lasts 3 s, precision is taken after 4 s), got {t_end!r}")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)
                                or workers < 1):
        raise ValueError(f"workers must be an int >= 1, got {workers!r}")
    if objective == "robust" and protocol is None:
        from .tune_robust import robust_protocol

        protocol = robust_protocol(seeds=seeds, t_end=t_end)
    path = Path(out)
    path.parent.mkdir(parents=True, exist_ok=True)
    truncate_partial_line(path)
    done = {r["key"]: Candidate(**r) for r in read_rows(path) if "stage" in r}
    space = spaces[controller]
    first = [untuned[controller]] + _sobol(space, candidates, seed)
    total = len(first) + refine
    n_workers = workers or os.cpu_count() or 1
    pool = ProcessPoolExecutor(max_workers=n_workers) if n_workers > 1 else None
    try:
        with open(path, "a", encoding="utf-8") as fh, Progress(total, f"tune {controller}", enabled=progress) as bar:
            _run_stage(controller, first, 1, seeds, t_end, axis, tau_max, done, fh, pool, bar, objective, protocol)
            stage1 = [done[_key(controller, g, objective)] for g in first]
            best = sorted(stage1, key=Candidate.score, reverse=True)[:4]
            second = []
            if refine:
                per = math.ceil(refine / len(best))
                for i, b in enumerate(best):
                    second += _sobol(_shrink(space, b.gains), per, seed + 1 + i)
                second = second[:refine]
            _run_stage(controller, second, 2, seeds, t_end, axis, tau_max, done, fh, pool, bar, objective, protocol)
    finally:
        if pool is not None:
            pool.shutdown()
    evaluated = [done[_key(controller, g, objective)] for g in first + second]
    best_c = max(evaluated, key=Candidate.score)
    runs = sum(c.runs for c in evaluated)
    limit = f"tau_max = {[float(v) for v in np.broadcast_to(tau_max, (2,))]} N m"
    if objective == "sigma":
        text = ("max breaking sigma (half of seeds diverge, rad/s^2, ratio-1.5 axis) s.t. sigma=0 "
                f"precision <= {PRECISION_LIMIT:g} rad and no torque-limit sample at sigma=0, {limit}")
    else:
        text = f"robust: max breaking sigma (rad/s^2, ratio-1.5 axis) at the worst of {protocol.describe()}, {limit}"
        seeds, t_end = protocol.seeds, protocol.t_end
    prov = {"command": command or " ".join(sys.argv), "objective": text,
            "search": f"Sobol {candidates} + untuned, refine {refine} (seed {seed})",
            "seeds": seeds, "t_end": t_end, "runs": runs,
            "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")}
    if objective == "robust" and ROBUST_OPTIONS.get(controller):
        prov["options"] = dict(ROBUST_OPTIONS[controller])
    return TuneResult(controller, best_c, done[_key(controller, untuned[controller], objective)], evaluated, runs,
                      prov, objective)


def write_gain_sets(results: Sequence[TuneResult], path: str | os.PathLike) -> Path:
    """Write the gain-sets JSON: the shipped sets, with `results` as ``tuned`` or ``robust`` (by their objective).

    Controllers and sets not in `results` keep what they had. The file is
    written to a temporary name and renamed, so an interrupted write leaves
    the old file.
    """
    from ..laws.gain_sets import load_gain_sets

    sets = json.loads(json.dumps(load_gain_sets(stored=True)))
    for r in results:
        sets.setdefault(r.controller, {})["tuned" if r.objective == "sigma" else "robust"] = r.gain_set()
    out = Path(path)
    tmp = out.with_name(out.name + ".tmp")
    tmp.write_text(json.dumps(sets, indent=2) + "\n")
    os.replace(tmp, out)
    return out
