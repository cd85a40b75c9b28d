"""Runs behind the command line: one case, one sweep point, and the demo.

Each run is the paper's experiment (`flexctl.paper.PaperSetup`: the move
0 -> 0.5 rad on both joints, eq. 41 with t_f = 3 s, the controller sampled
at 1 kHz, eq. 42 disturbance held per 1 ms) through the fast path
`flexctl.loops.simulate_batch`, which runs the same equations as the
interconnect. Model mismatch: the controllers keep their nominal
`ArmParameters`; the true plant gets payload mass ``mp`` and rigidities
``EI * ei_scale``.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from .params import ArmParameters

__all__ = ["CONTROLLERS", "true_arm", "run_point", "simulate_case", "demo"]

#: Command-line names of the controllers -> names used by `flexctl.paper`.
CONTROLLERS = {"sta": "STA", "nfsmc": "NF-SMC", "smc": "SMC"}


def _controller_name(name: str) -> str:
    if name not in CONTROLLERS:
        raise ValueError(f"controller must be one of {sorted(CONTROLLERS)}, got {name!r}")
    return CONTROLLERS[name]


def true_arm(mp: float | None = None, ei_scale: float = 1.0,
             nominal: ArmParameters | None = None) -> ArmParameters:
    """The simulated plant: `nominal` with payload mass `mp` and EI scaled by `ei_scale`.

    Examples
    --------
    >>> from flexctl.runner import true_arm
    >>> p = true_arm(mp=0.2, ei_scale=0.8)
    >>> p.mp, p.EI1, p.EI2
    (0.2, 0.8, 0.8)
    """
    nominal = nominal or ArmParameters()
    if not (isinstance(ei_scale, (int, float)) and math.isfinite(ei_scale) and ei_scale > 0):
        raise ValueError(f"ei_scale must be a finite number > 0, got {ei_scale!r}")
    return nominal.replace(mp=nominal.mp if mp is None else mp,
                           EI1=nominal.EI1 * ei_scale, EI2=nominal.EI2 * ei_scale)


def _run(controller: str, sigma: float, seed: int, t_end: float, scaling: str,
         mp: float | None, ei_scale: float):
    """One run through the fast path: (setup, batch result, metrics)."""
    from .loops import simulate_batch
    from .metrics import Trajectory, compute_metrics
    from .paper import PaperSetup, make_controller
    from .reference import disturbance

    setup = PaperSetup(horizon=t_end, scaling=scaling)
    ctrl = make_controller(_controller_name(controller), setup)
    T = setup.T
    d = disturbance(T, sigma, seed=seed, Tw=setup.Tw, scaling=scaling)
    batch = simulate_batch(ctrl, T, d, arm=true_arm(mp, ei_scale), theta0=setup.theta0,
                           thetaF=setup.thetaF, tf=setup.tf)
    metrics = compute_metrics(Trajectory.from_batch(batch, 0), setup.theta0, setup.thetaF, setup.tf)
    return setup, batch, metrics


def run_point(point: dict[str, Any]) -> dict[str, Any]:
    """Sweep runner: metrics of one grid point (see `flexctl.sweep.sweep`).

    `point` has ``controller`` (``"sta"``, ``"nfsmc"``, ``"smc"``), ``sigma``,
    ``seed``, ``mp``, ``ei_scale``, ``t_end`` and ``options`` (``scaling``).
    The result holds ``status`` and the flat metrics of
    `flexctl.metrics.Metrics.as_dict`, plus the worst-joint values
    ``peak_tip_deflection`` and ``peak_torque``.
    """
    opts = point.get("options", {})
    _, _, m = _run(point["controller"], point["sigma"], point["seed"], point["t_end"],
                   opts.get("scaling", "acceleration"), point["mp"], point["ei_scale"])
    row = m.as_dict()
    row["peak_tip_deflection"] = float(np.max(m.peak_tip_deflection))
    row["peak_torque"] = float(np.max(m.peak_torque))
    return row


def simulate_case(controller: str, sigma: float = 0.0, seed: int = 0, t_end: float = 10.0,
                  out: str | Path = "flexctl-out/simulate", scaling: str = "acceleration",
                  mp: float | None = None, ei_scale: float = 1.0) -> dict[str, Any]:
    """One closed-loop run; writes ``trajectory.csv``, ``metrics.json`` and ``run.png`` into `out`.

    Returns
    -------
    dict
        Status, the main metrics and the paths written.
    """
    setup, b, m = _run(controller, sigma, seed, t_end, scaling, mp, ei_scale)
    outdir = Path(out)
    outdir.mkdir(parents=True, exist_ok=True)
    stem = f"{controller}_sigma{sigma:g}_seed{seed}"
    csv_path, json_path, png_path = (outdir / f"{stem}.csv", outdir / f"{stem}.json", outdir / f"{stem}.png")
    _write_trajectory(csv_path, b)
    json_path.write_text(json.dumps({k: _plain(v) for k, v in m.as_dict().items()}, indent=2) + "\n")
    _plot_run(png_path, b, f"{CONTROLLERS[controller]}, sigma = {sigma:g} ({scaling}), seed {seed}")
    return {"status": m.status, "precision [rad]": m.precision, "rms position error [rad]": m.rms_position_error,
            "peak tip deflection [m]": float(np.max(m.peak_tip_deflection)),
            "peak torque [N m]": float(np.max(m.peak_torque)),
            "written": ", ".join(str(p) for p in (csv_path, json_path, png_path))}


def _plain(v: Any) -> Any:
    if isinstance(v, (float, np.floating)):
        return float(v) if math.isfinite(v) else str(float(v))
    return v


def _write_trajectory(path: Path, b) -> None:
    cols = ["t", "theta_0", "theta_1", "theta_d_0", "theta_d_1", "tau_0", "tau_1",
            "tip_deflection_0", "tip_deflection_1", "s_0", "s_1"]
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        for k, t in enumerate(b.t):
            w.writerow([f"{t:.6g}", *(f"{v:.9g}" for v in (*b.theta[0, k], *b.theta_d[k], *b.tau[0, k],
                                                           *b.tip_deflection[0, k], *b.s[0, k]))])


def _plot_run(path: Path, b, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    e = b.theta[0] - b.theta_d
    for i in range(2):
        axes[0].plot(b.t, e[:, i], label=f"e[{i}] = theta[{i}] - theta_d[{i}]")
        axes[1].plot(b.t, 1e3 * b.tip_deflection[0][:, i], label=f"tip_deflection[{i}]")
        axes[2].plot(b.t, b.tau[0][:, i], label=f"tau[{i}]")
    axes[0].set_ylabel("position error [rad]")
    axes[1].set_ylabel("tip deflection [mm]")
    axes[2].set_ylabel("torque [N m]")
    axes[2].set_xlabel("t [s]")
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(title + ("  (DIVERGED)" if b.diverged[0] else ""))
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def demo(out: str | Path = "flexctl-out", quick: bool = False, progress: bool = True) -> Path:
    """The main job: the paper comparison, Table 1, its figures, and the plant FMU.

    Writes ``<out>/paper/`` (Figures 2-11, ``table1.md``/``.csv``, the
    breaking-sigma study; see `flexctl.paper.reproduce`), ``<out>/modal/``
    (modal analysis plots) and ``<out>/arm.fmu`` (FMI 2.0 co-simulation and
    model exchange). ``quick=True`` shrinks the experiment (2 seeds, a 4.5 s
    horizon, a short breaking study) for smoke tests.
    """
    from . import fmu
    from .paper import REPRODUCE_STAGES, PaperSetup, reproduce
    from .progress import Progress

    outdir = Path(out)
    outdir.mkdir(parents=True, exist_ok=True)
    with Progress(len(REPRODUCE_STAGES) + 2, "demo", enabled=progress) as bar:
        step = lambda stage: bar.advance(note=stage)  # noqa: E731
        if quick:
            setup = PaperSetup(horizon=4.5, seeds=2)
            reproduce(outdir / "paper", setup, processes=2, break_sigmas=(20.0, 120.0),
                      break_sigmas_torque=(0.01, 1.0), break_seeds=1, rigid_sample_times=(1e-3,), progress=step)
        else:
            reproduce(outdir / "paper", processes=2, progress=step)
        _modal_outputs(outdir / "modal")
        step("modal analysis")
        fmu.build(outdir / "arm.fmu")
        step("plant FMU")
    table = outdir / "paper" / "table1.md"
    if table.exists():
        print(table.read_text())
    return outdir


def _modal_outputs(out: Path) -> None:
    from .modal import modal_analysis

    out.mkdir(parents=True, exist_ok=True)
    res = modal_analysis(theta2=0.0, joints="free")
    res.plot().savefig(out / "mode_shapes.png", dpi=110)
    import matplotlib.pyplot as plt

    plt.close("all")
    with open(out / "modes.csv", "w") as fh:
        fh.write("mode,frequency_hz,damping_ratio\n")
        for k, (f, z) in enumerate(zip(res.frequencies_hz, res.damping_ratios)):
            fh.write(f"{k + 1},{f:.6f},{z:.6f}\n")
