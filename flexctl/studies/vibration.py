"""The vibration study of ``flexctl demo``: which controller keeps the *tip* still.

Controllers (sigma = 0, the 0 -> 0.5 rad move in t_f = 3 s, 1 kHz, the
factories' torque limit (2.0, 0.8) N m): the joint STA and NF-SMC, the
elastic surface (STA, kappa = 2, lambda = 1), the STA on input-shaped
references (ZV, ZVD and EI for the two lowest locked-joint modes, designed at
the nominal arm's theta[1] = 0), and the composite SMC. Plants: nominal,
payload +-20 % and EI +-10 % (both links); every controller keeps its nominal
model. Metrics (`flexctl.metrics`): residual tip vibration max |w_i| over
[t_end + 1, t_end + 5] s, with t_end the end of the commanded move (t_f, or
t_f plus the shaper's length), tip settling to +-1 mm, RMS tip deflection,
the tip's distance from the rigid path of the reference, and at joint level
the precision max |theta - theta_F| over t >= t_end + 1 s and the peak torque.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Any, Callable

import numpy as np

from .._deprecate import renamed_keywords
from ..model.params import ArmParameters

__all__ = ["CONTROLLERS", "PLANTS", "run_study", "write_study", "study_rows", "index_section"]

#: Plants of the study: label -> the true ArmParameters.
PLANTS: dict[str, ArmParameters] = {
    "nominal": ArmParameters(),
    "payload -20 %": ArmParameters(mp=0.08),
    "payload +20 %": ArmParameters(mp=0.12),
    "EI -10 %": ArmParameters(EI1=0.9, EI2=0.9),
    "EI +10 %": ArmParameters(EI1=1.1, EI2=1.1),
}


def _controllers() -> dict[str, tuple[Callable[[], Any], str | None]]:
    from ..controllers import composite_smc, nf_smc, super_twisting

    return {
        "joint STA": (lambda: super_twisting(dt=1e-3), None),
        "joint NF-SMC": (lambda: nf_smc(dt=1e-3), None),
        "elastic STA (kappa 2, lambda 1)": (lambda: super_twisting(dt=1e-3, kappa=2.0, lam=1.0), None),
        "STA + ZV": (lambda: super_twisting(dt=1e-3), "ZV"),
        "STA + ZVD": (lambda: super_twisting(dt=1e-3), "ZVD"),
        "STA + EI": (lambda: super_twisting(dt=1e-3), "EI"),
        "composite SMC": (lambda: composite_smc(dt=1e-3), None),
    }


#: Controller labels of the study, in table order.
CONTROLLERS = ("joint STA", "joint NF-SMC", "elastic STA (kappa 2, lambda 1)", "STA + ZV", "STA + ZVD", "STA + EI",
               "composite SMC")


@renamed_keywords(horizon="t_end")
def run_study(t_end: float = 12.0, tf: float = 3.0, thetaF: float = 0.5) -> dict[str, Any]:
    """Run every controller on every plant (one engine batch per controller), `t_end` seconds each.

    ``horizon=``, the old name of `t_end`, is a deprecated alias.

    Returns
    -------
    dict
        ``{controller: (BatchResult, t_end)}`` with the runs in `PLANTS` order.
    """
    from ..sim.loops import simulate_batch
    from ..analysis.shaping import modal_shaper, simulate_shaped

    T = np.arange(0.0, t_end, 1e-3)
    D = np.zeros((len(PLANTS), 2, T.size))
    plants = list(PLANTS.values())
    out = {}
    for name, (make, kind) in _controllers().items():
        if kind is None:
            out[name] = (simulate_batch(make(), T, D, arm=plants, thetaF=thetaF, tf=tf), tf)
        else:
            s = modal_shaper(kind, modes=(0, 1))
            if tf + s.duration + 5.0 > t_end:
                raise ValueError(f"t_end must cover the shaped move and its window: > {tf + s.duration + 5:g} s")
            out[name] = (simulate_shaped(make(), s, T, D, arm=plants, thetaF=thetaF, tf=tf), tf + s.duration)
    return out


def study_rows(results: dict[str, Any], thetaF: float = 0.5) -> list[dict[str, Any]]:
    """One table row per controller and plant (metrics in mm, rad, s, N m)."""
    from ..sim.metrics import tip_metrics

    rows = []
    for name, (b, t_end) in results.items():
        for i, (plant, params) in enumerate(PLANTS.items()):
            row: dict[str, Any] = {"controller": name, "plant": plant}
            if b.diverged[i]:
                row.update(status=f"diverged at {b.t_diverged[i]:.2f} s")
                rows.append(row)
                continue
            m = tip_metrics(b.t, b.theta[i], b.delta[i], b.theta_d, params, t_end=t_end)
            after = b.t >= t_end + 1.0
            row.update(status="ok",
                       **{f"residual_mm[{k}]": 1e3 * m.residual_vibration[k] for k in range(2)},
                       **{f"tip_settling_s[{k}]": m.tip_settling_time[k] for k in range(2)},
                       **{f"rms_tip_mm[{k}]": 1e3 * m.rms_tip_deflection[k] for k in range(2)},
                       path_error_max_mm=1e3 * m.path_error_max,
                       precision_rad=float(np.max(np.abs(b.theta[i][after] - thetaF))),
                       **{f"peak_torque_Nm[{k}]": float(np.max(np.abs(b.tau[i][:, k]))) for k in range(2)})
            rows.append(row)
    return rows


_COLUMNS = ("controller", "plant", "status", "residual_mm[0]", "residual_mm[1]", "tip_settling_s[0]",
            "tip_settling_s[1]", "rms_tip_mm[0]", "rms_tip_mm[1]", "path_error_max_mm", "precision_rad",
            "peak_torque_Nm[0]", "peak_torque_Nm[1]")


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        if math.isinf(v):
            return "not within run"
        return f"{v:.3g}" if abs(v) >= 1e-3 or v == 0 else f"{v:.2e}"
    return "" if v is None else str(v)


def write_study(out_dir: str | Path, results: dict[str, Any] | None = None, gifs: bool = True) -> dict[str, Path]:
    """Write the table (``vibration.md``, ``.csv``), the tip-deflection figure, the shaper sensitivity
    figure and the GIFs of the best and the worst controller on the nominal arm.

    Best and worst: the smallest and largest residual tip vibration of link 0 on the nominal plant.

    Returns
    -------
    dict
        What was written: ``table``, ``csv``, ``figure``, ``sensitivity``, ``best_gif``, ``worst_gif``.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    from .animate import animate_run
    from ..analysis.modal import modal_analysis
    from ..analysis.shaping import ei, plot_sensitivity, zv, zvd

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    results = run_study() if results is None else results
    rows = study_rows(results)
    written: dict[str, Path] = {"table": out / "vibration.md", "csv": out / "vibration.csv"}
    with open(written["csv"], "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=_COLUMNS)
        w.writeheader()
        for r in rows:
            w.writerow({k: r.get(k, "") for k in _COLUMNS})
    lines = ["# Vibration study", "",
             "sigma = 0, 0 -> 0.5 rad in t_f = 3 s, 1 kHz, torque limit (2.0, 0.8) N m; the controller keeps its "
             "nominal model. residual_mm[i]: max |w_i| over [t_end + 1, t_end + 5] s (t_end: end of the commanded "
             "move); tip_settling_s[i]: time after t_end from which |w_i| <= 1 mm; rms_tip_mm[i]: RMS tip "
             "deflection; path_error_max_mm: largest distance of the tip from the rigid path of the reference; "
             "precision_rad: max |theta - theta_F| over t >= t_end + 1 s. Targets: nominal <= 1 mm on both links "
             "with precision <= 1e-3 rad; payload +-20 % or EI +-10 %: <= 3 mm.", "",
             "| " + " | ".join(_COLUMNS) + " |", "|" + "---|" * len(_COLUMNS)]
    lines += ["| " + " | ".join(_fmt(r.get(k)) for k in _COLUMNS) + " |" for r in rows]
    written["table"].write_text("\n".join(lines) + "\n")

    fig = _tip_figure(results)
    written["figure"] = out / "tip_deflection.png"
    fig.savefig(written["figure"], dpi=110)
    plt.close(fig)

    res = modal_analysis(theta2=0.0, joints="locked")
    w0, z0 = 2 * np.pi * res.frequencies_hz[0], float(res.damping_ratios[0])
    fig = plot_sensitivity({"ZV": zv(w0, z0), "ZVD": zvd(w0, z0), "EI": ei(w0, z0)}, w0, z0)
    written["sensitivity"] = out / "shaper_sensitivity.png"
    fig.savefig(written["sensitivity"], dpi=110)
    plt.close(fig)

    if gifs:
        nominal = [r for r in rows if r["plant"] == "nominal" and r["status"] == "ok"]
        key = lambda r: max(r["residual_mm[0]"], r["residual_mm[1]"])  # noqa: E731
        best, worst = min(nominal, key=key), max(nominal, key=key)
        for tag, r in (("best", best), ("worst", worst)):
            b, _ = results[r["controller"]]
            slug = "".join(c if c.isalnum() else "_" for c in r["controller"]).strip("_")
            written[f"{tag}_gif"] = out / f"arm_{tag}_{slug}.gif"
            animate_run(written[f"{tag}_gif"], b.t, b.theta[0], b.delta[0], PLANTS["nominal"], fps=10, speed=1.0,
                        title=f"{tag}: {r['controller']}")
    return written


def _tip_figure(results: dict[str, Any]) -> Any:
    """Tip deflection against time on the nominal arm: left, w_i [mm]; right, |w_i| on a log axis, where
    the controllers that suppress the vibration (sub-millimetre curves) are told apart. One colour and
    line style per controller; the legend below the panels, off every curve."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(11, 7), sharex=True, layout="constrained",
                             gridspec_kw={"width_ratios": [1, 1]})
    styles = ["-", "--", "-.", ":"]
    for k, (name, (b, _)) in enumerate(results.items()):
        st = dict(color=f"C{k % 10}", ls=styles[k % 4], lw=max(0.9, 2.2 - 0.2 * k))
        for i in range(2):
            w = 1e3 * b.tip_deflection[0][:, i]
            axes[i, 0].plot(b.t, w, label=name, **st)
            axes[i, 1].plot(b.t, np.abs(w), label=f"_{name}", **st)
    for i in range(2):
        axes[i, 0].set_ylabel(f"tip_deflection[{i}] $w_{i}$ [mm]")
        axes[i, 1].set_ylabel(f"$|w_{i}|$ [mm] (log)")
        axes[i, 1].set_yscale("log")
        axes[i, 1].set_ylim(1e-3, None)
        axes[i, 1].axhline(1.0, color="0.4", lw=0.8, ls=":")          # the 1 mm target of the study
        for ax in axes[i]:
            ax.grid(True, alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("$t$ [s]")
    fig.legend(*axes[0, 0].get_legend_handles_labels(), loc="outside lower center", ncol=4, fontsize=8)
    fig.suptitle("Tip deflection, nominal arm, $\\sigma$ = 0 (links numbered from 0); right: |w| on a log "
                 "axis, dotted: the 1 mm target", fontsize=10)
    return fig


_WHAT = {"table": "joint and tip metrics per controller and plant (column meanings in the file)",
         "csv": "the same table as CSV", "figure": "tip deflection against time, nominal arm, every controller",
         "sensitivity": "residual vibration of ZV, ZVD and EI against the frequency error",
         "best_gif": "animation of the best controller (nominal arm)",
         "worst_gif": "animation of the worst controller (nominal arm)"}


def index_section(written: dict[str, Path], root: str | Path) -> str:
    """The vibration study's section of the demo's ``index.md`` (paths relative to `root`).

    Examples
    --------
    >>> from pathlib import Path
    >>> from flexctl.vibration import index_section
    >>> print(index_section({"csv": Path("out/vibration/vibration.csv")}, "out").splitlines()[-1])
    - `vibration/vibration.csv`: the same table as CSV
    """
    lines = ["", "## Vibration study (flexctl.vibration)", ""]
    for key, path in written.items():
        lines.append(f"- `{Path(path).relative_to(root).as_posix()}`: {_WHAT.get(key, key)}")
    return "\n".join(lines) + "\n"
