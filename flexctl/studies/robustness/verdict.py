"""The verdict on both axes: disturbance (sigma) and model error (the uncertainty box).

For each controller and gain set, with the default torque limit and the
controller's nominal model:

- the **breaking sigma at the nominal plant**: the first sigma of the
  ratio-1.5 axis at which half of the seeds diverge, with its interval
  (`flexctl.comparison.bracket`, as the comparison measures it);
- the **breaking sigma at the worst box plant**: the same at each of the four
  payload x EI corners of the box (EI of both links together, hubs and
  friction at factor 1), the smallest of them;
- the **fraction of the box that meets the targets** at sigma = 0: over a
  Sobol sample of the box plus its corners (an atlas run, `flexctl.robustness.atlas`),
  the share of plants with no divergence and precision ``max |theta -
  theta_F|`` over t >= 6 s <= 1e-3 rad, and for the vibration controllers
  (composite SMC) also residual tip vibration <= 3 mm; and who failed where
  a run diverged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence


from ..._deprecate import renamed_keywords
from .runs import CONTROLLERS, TARGETS, atlas, make_controller
from .box import DEFAULT_BOX, Plants, UncertaintyBox
from .heatmap import WHO_FAILED

__all__ = ["VerdictRow", "VIBRATION_KEYS", "box_sample", "two_axis_rows", "two_axis_markdown", "two_axis_summary",
           "write_two_axes"]

#: Controllers whose residual tip vibration is part of their targets.
VIBRATION_KEYS = ("composite", "sta+ei", "sta+zvd")


@dataclass(frozen=True)
class VerdictRow:
    """One controller and gain set on both axes (see the module docstring)."""

    controller: str
    gain_set: str
    nominal: Any              # BreakingSigma at the nominal plant
    worst: Any                # BreakingSigma at the worst payload x EI corner
    worst_plant: str
    box_fraction: float
    box_runs: int
    failed: dict = field(default_factory=dict)    # who_failed -> count at sigma = 0 over the box sample
    missing: str = ""         # why the gain set could not be run ("" if it ran)

    @property
    def label(self) -> str:
        """The controller's table label."""
        return CONTROLLERS[self.controller][0]


def box_sample(box: UncertaintyBox = DEFAULT_BOX, sobol: int = 64, seed: int = 0) -> Plants:
    """`sobol` Sobol plants of `box` and all its corners (the plants of the box fraction).

    Examples
    --------
    >>> from flexctl.robustness.verdict import box_sample
    >>> len(box_sample(sobol=16).params)
    48
    """
    s, c = box.sobol(sobol, seed=seed), box.corners()
    return Plants(list(s.params) + list(c.params), list(s.coords) + list(c.coords))


def _meets(row: dict[str, Any], key: str) -> bool:
    if row["diverged"] or row["precision"] is None or not row["precision"] <= TARGETS["precision"]:
        return False
    return key not in VIBRATION_KEYS or (row["residual_tip"] is not None
                                          and row["residual_tip"] <= TARGETS["residual_tip"])


def _corner_label(p: Any) -> str:
    c = DEFAULT_BOX.coordinates(p)
    return f"payload x{c['payload']:g}, EI x{c['EI0']:g}"


def _row(args: tuple) -> VerdictRow:
    """One (controller, gain set): the three measurements."""
    from ..comparison import SigmaRunner, breaking

    key, gain_set, seeds, t_end, axis, plants, box = args
    try:
        block = make_controller(key, gain_set)
    except ValueError:
        return VerdictRow(key, gain_set, None, None, "", math.nan, 0, {}, f"no {gain_set!r} gain set shipped")
    res = atlas([key], gain_set, plants=plants, t_end=t_end, progress=False)
    n = len(res.rows)
    counts = res.summary()[0]
    failed = {w: counts[f"{w}_failed"] for w in WHO_FAILED if counts[f"{w}_failed"]}
    fraction = sum(_meets(r, key) for r in res.rows) / n
    nominal = breaking(SigmaRunner(block, seeds, t_end, threads=1), axis)
    worst, where = None, ""
    for corner in box.corners(["payload", "EI"]).params:
        b = breaking(SigmaRunner(block, seeds, t_end, threads=1, arm=corner), axis)
        if worst is None or b.value < worst.value:
            worst, where = b, _corner_label(corner)
    return VerdictRow(key, gain_set, nominal, worst, where, fraction, n, failed)


@renamed_keywords(processes="workers")
def two_axis_rows(controllers: Sequence[str] = ("sta", "nfsmc", "smc", "pd", "composite"),
                  gain_sets: Sequence[str] = ("untuned", "tuned", "robust"), seeds: int = 10,
                  t_end: float = 10.0, axis: Sequence[float] | None = None, plants: Plants | None = None,
                  box: UncertaintyBox = DEFAULT_BOX, workers: int = 1,
                  progress: Callable[[str], None] | None = None) -> list[VerdictRow]:
    """Every controller and gain set on both axes.

    Parameters
    ----------
    controllers : sequence of str
        Unshaped keys of `flexctl.robustness.CONTROLLERS`.
    gain_sets : sequence of str
        A set a controller lacks gives a row whose ``missing`` says why.
    seeds : int
        Seeds per sigma level.
    t_end : float
        Run length [s].
    axis : sequence of float, optional
        The sigma axis (default `flexctl.comparison.COMPARISON_AXIS`).
    plants : Plants, optional
        The plants of the box fraction (default `box_sample`).
    box : UncertaintyBox
        Its payload x EI corners give the worst-plant breaking sigma.
    workers : int
        Worker processes, one (controller, gain set) each (``processes=``,
        its old name, is a deprecated alias).
    progress : callable, optional
        Called with a label after each row (serial runs).

    Examples
    --------
    >>> from flexctl.robustness.verdict import two_axis_rows, box_sample
    >>> rows = two_axis_rows(["pd"], ["tuned"], seeds=2, t_end=7.0, axis=(10.0, 1000.0),
    ...                      plants=box_sample(sobol=1))
    >>> r = rows[0]
    >>> r.box_runs, 0.0 <= r.box_fraction <= 1.0, r.worst.n
    (33, True, 2)
    """
    from ..comparison import COMPARISON_AXIS

    for c in controllers:
        if c not in CONTROLLERS or CONTROLLERS[c][2] is not None:
            raise ValueError(f"controller must be an unshaped key of {', '.join(CONTROLLERS)}, got {c!r}")
    if isinstance(seeds, bool) or not isinstance(seeds, int) or seeds < 1:
        raise ValueError(f"seeds must be an int >= 1, got {seeds!r}")
    plants = box_sample(box) if plants is None else plants
    jobs = [(c, g, seeds, t_end, tuple(COMPARISON_AXIS if axis is None else axis), plants, box)
            for g in gain_sets for c in controllers]
    if workers > 1:
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(max_workers=workers) as ex:
            return list(ex.map(_row, jobs))
    rows = []
    for j in jobs:
        rows.append(_row(j))
        if progress:
            progress(f"{j[0]} ({j[1]})")
    return rows


def _failed_text(failed: dict[str, int]) -> str:
    return ", ".join(f"{n} {who}" for who, n in sorted(failed.items())) or "none"


def two_axis_markdown(rows: Sequence[VerdictRow]) -> str:
    """The two-axis table (Markdown).

    Examples
    --------
    >>> from flexctl.robustness.verdict import two_axis_markdown
    >>> two_axis_markdown([]).splitlines()[0].startswith("| controller | gain set |")
    True
    """
    lines = ["| controller | gain set | breaking sigma, nominal plant [rad/s^2] | breaking sigma, worst corner "
             "[rad/s^2] (where) | box meeting the targets at sigma = 0 | diverged in the box (who failed) |",
             "|---|---|---|---|---|---|"]
    for r in rows:
        if r.missing:
            lines.append(f"| {r.label} | {r.gain_set} | – | – | – | not run: {r.missing} |")
            continue
        div = sum(r.failed.values())
        lines.append(f"| {r.label} | {r.gain_set} | {r.nominal.label()} | {r.worst.label()} ({r.worst_plant}) | "
                     f"{r.box_fraction:.0%} of {r.box_runs} | {div} ({_failed_text(r.failed)}) |")
    return "\n".join(lines)


def two_axis_summary(rows: Sequence[VerdictRow]) -> list[str]:
    """What holds on both axes, read off the rows (one sentence per finding).

    Examples
    --------
    >>> from flexctl.robustness.verdict import two_axis_summary
    >>> two_axis_summary([])
    []
    """
    ran = [r for r in rows if not r.missing]
    if not ran:
        return []
    name = lambda r: f"{r.label} ({r.gain_set})"  # noqa: E731
    out = []
    whole = [r for r in ran if r.box_fraction == 1.0]
    best = max(ran, key=lambda r: r.box_fraction)
    out.append(("Meet the targets on the whole box sample at sigma = 0: " + ", ".join(map(name, whole)) + ".")
               if whole else
               f"No controller and gain set meets the targets on the whole box sample at sigma = 0; the most, "
               f"{name(best)}, on {best.box_fraction:.0%} of its {best.box_runs} plants.")
    safe = [r for r in ran if not r.failed]
    out.append(("Never diverge in the box sample: " + ", ".join(map(name, safe)) + "; every other pair diverges "
                "on some plant without any disturbance.") if safe else
               "Every controller and gain set diverges on some plant of the box without any disturbance.")
    standing = [r for r in ran if r.worst.value > 0]
    if standing:
        out.append("Still reject a disturbance at the worst payload x EI corner: "
                   + ", ".join(f"{name(r)}, breaking sigma {r.worst.label()} rad/s^2 ({r.worst_plant})"
                               for r in standing) + ".")
    top_value = max(r.nominal.value for r in ran)
    top = [r for r in ran if r.nominal.value == top_value]
    out.append(f"On the nominal plant alone the highest breaking sigma, {top_value:.3g} rad/s^2, is reached by "
               + ", ".join(map(name, top)) + f"; on the box they meet the targets on at most "
               f"{max(r.box_fraction for r in top):.0%} of the plants, so the one-axis verdict does not carry over "
               f"to model error.")
    return out


def write_two_axes(out: Any, rows: Sequence[VerdictRow]) -> dict[str, Any]:
    """Write ``two_axes.md`` (the table and what holds), ``two_axes_summary.md`` (for the README) and ``.csv``.

    Each file is written through `flexctl.comparison.write_texts` (an
    interrupted write leaves the previous one).

    Examples
    --------
    >>> import tempfile
    >>> from flexctl.robustness.verdict import write_two_axes
    >>> sorted(write_two_axes(tempfile.mkdtemp(), []))
    ['two_axes.csv', 'two_axes.md', 'two_axes_summary.md']
    """
    import csv
    import io

    said = two_axis_summary(rows)
    page = ["Robustness on both axes, disturbance and model error. Default torque limit, the controller's nominal model; breaking sigma [rad/s^2] with its 95 % interval "
            "(half of the seeds diverge); the box: `flexctl.robustness.DEFAULT_BOX` (payload x [0.5, 1.5], EI of "
            "each link x [0.8, 1.2], hubs x [0.8, 1.2], friction x [0.5, 1.5] of the reference); targets at "
            "sigma = 0: no divergence, precision over t >= 6 s <= 1e-3 rad, residual tip <= 3 mm for the "
            "composite SMC.", "", two_axis_markdown(rows), "", *[f"- {s}" for s in said], ""]
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["controller", "gain_set", "breaking_sigma_nominal", "low", "high", "breaking_sigma_worst", "low",
                "high", "worst_plant", "box_fraction", "box_runs", "diverged_controller", "diverged_actuator",
                "diverged_model", "missing"])
    for r in rows:
        b = [(x.value, x.low, x.high) if x is not None else ("", "", "") for x in (r.nominal, r.worst)]
        w.writerow([r.controller, r.gain_set, *b[0], *b[1], r.worst_plant, r.box_fraction, r.box_runs,
                    *(r.failed.get(k, 0) for k in ("controller", "actuator", "model")), r.missing])
    from ..comparison import write_texts

    return write_texts(out, {"two_axes.md": "\n".join(page),
                             "two_axes_summary.md": "\n".join(f"- {s}" for s in said) + "\n",
                             "two_axes.csv": buf.getvalue()})
