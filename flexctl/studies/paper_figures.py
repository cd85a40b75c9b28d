"""The figures of the paper's reproduction (Figs. 3-8): joint errors, tip deflections, torques, surfaces.

`paper_figures` draws them from the grid that `flexctl.paper.reproduce` ran.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Sequence

import numpy as np

__all__ = ["paper_figures"]


_STYLE = {"STA": dict(color="C0", ls="-", lw=2.4), "NF-SMC": dict(color="C1", ls="--", lw=1.4),
          "SMC": dict(color="C2", ls=":", lw=1.4)}


def _style(name: str, k: int) -> dict[str, Any]:
    return dict(_STYLE.get(name, dict(color=f"C{k + 3}", ls="-.", lw=1.2)))


def _unit(ylabel: str) -> str:
    """The unit of an axis label ``"... [unit]"`` (``""`` without one)."""
    import re

    m = re.search(r"\[([^\]]+)\]\s*$", ylabel)
    return m.group(1) if m else ""


def _compare(fig, rows: int, t: np.ndarray, curves: dict[str, list[np.ndarray]], ylabels: list[str],
             reasons: dict[str, str] | None = None, chatter_ok: bool = False) -> None:
    """Row r: left, every controller's curve r (distinct colour, line style and width, so that coinciding
    curves both show; a chattering one as its min-max band and window mean, one legend entry per
    controller); right, each controller's difference from the first, in the same unit, over the time
    where both exist. A diverged controller is marked where it stops, with the reason."""
    from ..sim.results import draw_signal, mark_divergence

    names = list(curves)
    axes = fig.subplots(rows, 2, sharex="col", squeeze=False, gridspec_kw={"width_ratios": [3, 2]})
    span = [math.inf, -math.inf]
    for r in range(rows):
        ax, dax = axes[r]
        for k, n in enumerate(names):
            st = _style(n, k)
            if chatter_ok:
                color = st.pop("color")
                draw_signal(ax, t, curves[n][r], color, n, compact=True, **st)
            else:
                ax.plot(t, curves[n][r], label=n, **st)
            if reasons and reasons.get(n):
                mark_divergence(ax, t, curves[n][r], reasons[n], color=_style(n, k)["color"], label=r == 0,
                                slot=k, who=n)
        unit = _unit(ylabels[r])
        for k, n in enumerate(names[1:], start=1):
            diff = curves[n][r] - curves[names[0]][r]
            if chatter_ok:
                draw_signal(dax, t, diff, "C3", f"{n} - {names[0]}", compact=True, lw=1.0)
            else:
                dax.plot(t, diff, color="C3", lw=1.0, label=f"{n} - {names[0]}")
            ok = np.flatnonzero(np.isfinite(diff))
            if ok.size:
                span = [min(span[0], t[ok[0]]), max(span[1], t[ok[-1]])]
        ax.set_ylabel(ylabels[r])
        dax.set_ylabel(" - ".join(names[1:2] + names[:1]) + (f" [{unit}]" if unit else "") if len(names) > 1
                       else "difference")
        for a in (ax, dax):
            a.grid(True, alpha=0.3)
    if span[1] > span[0]:
        axes[0, 1].set_xlim(*span)                  # shared by the column: where the difference exists
        if span[1] < t[-1] - 1e-9:
            axes[0, 1].set_title(f"until the first run stops (t = {span[1]:.3g} s)", fontsize=8)
    axes[-1, 0].set_xlabel("$t$ [s]")
    axes[-1, 1].set_xlabel("$t$ [s]")
    handles = {}
    for a in axes.ravel():
        for h, lab in zip(*a.get_legend_handles_labels()):
            handles.setdefault(lab, h)
    if handles:
        fig.legend(list(handles.values()), list(handles), loc="outside lower center", ncol=min(4, len(handles)),
                   fontsize=8)


def paper_figures(out: Path, grid: dict[str, tuple], setup: Any, sigmas: Sequence[float],
                  vib: dict[str, tuple]) -> list[Path]:
    """Draw the reproduction's figures into `out` from its grid runs; the paths written.

    `setup` is the run's `flexctl.paper.PaperSetup` (its arm, move and
    horizon); `grid` and `vib` are what `flexctl.paper.reproduce` ran.
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..model.arm import FlexibleArm

    paths: list[Path] = []

    def figure(height: float = 5.5):
        return plt.figure(figsize=(9, height), layout="constrained")

    def save(fig, name):
        p = out / name
        fig.savefig(p, dpi=110)
        plt.close(fig)
        paths.append(p)

    names = list(grid)
    tr = {n: grid[n][1] for n in names}
    t = tr[names[0]]["t"]
    i0 = list(sigmas).index(0.0)
    arm = FlexibleArm(setup.arm)
    nm = arm.n_modes
    tip_phi = np.concatenate([arm.phi1, arm.phi2])      # tip value of each mode shape
    for fig_no, link in ((2, 0), (3, 1)):
        fig = figure()
        ks = [link * nm + m for m in range(nm)]
        curves = {n: [1e3 * tip_phi[k] * tr[n]["delta"][i0, :, k] for k in ks] for n in names}
        _compare(fig, nm, t, curves, [f"$\\phi_{{{link}{m}}}(l_{link})\\,\\delta_{{{link}{m}}}$\n"
                                      f"delta[{k}] at the tip [mm]" for m, k in enumerate(ks)])
        fig.suptitle(f"Fig. {fig_no}: link {link}'s modal coordinates delta[{ks[0]}..{ks[-1]}] "
                     f"(sigma = 0), each as the tip deflection it causes", fontsize=10)
        save(fig, f"fig0{fig_no}_link{link}_modes.png")
    fig = figure()
    _compare(fig, 2, t, {n: [tr[n]["tau"][i0, :, j] for j in range(2)] for n in names},
             [f"$\\tau_{j}$ = tau[{j}] [N m]" for j in range(2)], chatter_ok=True)
    fig.suptitle("Fig. 4: control torques (sigma = 0); where a torque chatters, its min-max band over 400 "
                 "windows and the window mean", fontsize=10)
    save(fig, "fig04_torques.png")

    def error_figure(sigma, fig_name, title, velocity=False, only=None):
        j = list(sigmas).index(sigma)
        sel = only or names
        x, xd = ("dtheta", "dtheta_d") if velocity else ("theta", "theta_d")
        curves = {n: [tr[n][x][j, :, i] - tr[n][xd][:, i] for i in range(2)] for n in sel}
        reasons = {n: tr[n]["message"][j] for n in sel if tr[n]["diverged"][j]}
        fig = figure()
        if len(sel) == 1:        # one controller: envelope of the chattering signal, no difference panel
            from ..sim.results import draw_signal, mark_divergence

            axes = fig.subplots(2, 1, sharex=True)
            for i, ax in enumerate(axes):
                draw_signal(ax, t, curves[sel[0]][i], f"C{i}", f"{x}[{i}] - {xd}[{i}]")
                if sel[0] in reasons:
                    mark_divergence(ax, t, curves[sel[0]][i], reasons[sel[0]], label=i == 0)
                ax.set_ylabel(f"$\\dot e_{i}$ [rad/s]" if velocity else f"$e_{i}$ [rad]")
                ax.grid(True, alpha=0.3)
                ax.legend(fontsize=8, loc="lower left", bbox_to_anchor=(0.0, 1.0), ncol=2, frameon=False)
            axes[-1].set_xlabel("$t$ [s]")
        else:
            unit = "rad/s" if velocity else "rad"
            sym = "\\dot e" if velocity else "e"
            _compare(fig, 2, t, curves, [f"${sym}_{i}$ = {x}[{i}] - {xd}[{i}] [{unit}]" for i in range(2)],
                     reasons)
        fig.suptitle(title, fontsize=10)
        save(fig, fig_name)

    error_figure(0.0, "fig05_position_error_sigma0.png", "Fig. 5: position error, sigma = 0")
    error_figure(0.0, "fig06_velocity_error_sta.png", "Fig. 6: velocity error, STA (sigma = 0; min-max band "
                 "where it chatters)", True, ["STA"])
    error_figure(0.0, "fig07_velocity_error_nfsmc.png", "Fig. 7: velocity error, NF-SMC (sigma = 0)", True,
                 ["NF-SMC"])
    for fig_no, sigma in zip((8, 9, 10, 11), (6.0, 20.0, 120.0, 180.0)):
        if sigma in sigmas:
            error_figure(sigma, f"fig{fig_no:02d}_position_error_sigma{int(sigma)}.png",
                         f"Fig. {fig_no}: position error, sigma = {sigma:g} rad/s$^2$ (seed 0); a run that "
                         f"leaves the model's validity range stops there")
    fig = figure(6.5)
    axes = fig.subplots(2, 2, sharex=True, sharey="row", squeeze=False)
    surf_styles = [dict(ls="-", lw=2.2), dict(ls="--", lw=1.6), dict(ls="-.", lw=1.2)]
    for c, ctrl in enumerate(("STA", "NF-SMC")):
        labels = [lab for lab in vib if lab.startswith(ctrl + ", ")]
        for k, label in enumerate(labels):
            traces = vib[label][1]
            for i in range(2):
                axes[i, c].plot(t, traces["tip_deflection"][0, :, i] * 1e3, color=f"C{k}",
                                label=label.split(", ", 1)[1], **surf_styles[k % 3])
        axes[0, c].set_title(ctrl, fontsize=10)
        for i in range(2):
            axes[i, 0].set_ylabel(f"$w_{i}$ = tip_deflection[{i}] [mm]")
            axes[i, c].grid(True, alpha=0.3)
        axes[-1, c].set_xlabel("$t$ [s]")
    h, lab = axes[0, 0].get_legend_handles_labels()
    if h:
        fig.legend(h, lab, loc="outside lower center", ncol=len(h), fontsize=8, title="sliding surface")
    fig.suptitle("Tip deflection: joint vs elastic sliding surface (sigma = 0)", fontsize=10)
    save(fig, "fig_vibration_surfaces.png")
    return paths
