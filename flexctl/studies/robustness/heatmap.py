"""Heat maps of the atlas: payload factor x EI factor (both links) per controller.

One column per controller, two rows: precision (log colour scale, rad) and
residual tip vibration (mm). A cell aggregates every run at its plant (all
seeds, and all sigmas unless one is chosen): its colour is the worst
(largest) value over the runs that did not diverge. A cell where a run
diverged is hatched and carries the letter of who failed (C controller,
A actuator, M model; the most frequent one) and, when only some of its runs
diverged, their count. A cell whose worst run is within the target
(1e-3 rad, 3 mm) carries a check mark; the colour bars mark the targets. Plants off the
payload x EI plane (EI of the two links not equal, e.g. a Sobol sample) are
drawn as points at the mean EI factor (a star: within the target).
"""

from __future__ import annotations

import os
from collections import Counter
from pathlib import Path
from typing import Any, Sequence

import numpy as np

__all__ = ["plot_heatmaps", "heatmap_cells", "WHO_FAILED"]

#: Who can fail a run (`flexctl.robustness.runs.who_failed`) and the letter that marks it in tables and maps.
WHO_FAILED = {"controller": "C", "actuator": "A", "model": "M"}


def heatmap_cells(rows: Sequence[dict[str, Any]], controller: str, metric: str) -> dict[tuple, dict[str, Any]]:
    """Per (payload, EI) cell of one controller: the worst `metric`, runs, diverged runs and who failed.

    Examples
    --------
    >>> from flexctl.robustness.heatmap import heatmap_cells
    >>> rows = [{"controller": "sta", "payload": 1.0, "EI0": 0.8, "EI1": 0.8, "diverged": d, "precision": p,
    ...          "who_failed": w} for d, p, w in ((False, 1e-4, ""), (True, None, "model"))]
    >>> heatmap_cells(rows, "sta", "precision")[(1.0, 0.8)]
    {'value': 0.0001, 'runs': 2, 'diverged': 1, 'who': 'M'}
    """
    cells: dict[tuple, dict[str, Any]] = {}
    groups: dict[tuple, list] = {}
    for r in rows:
        if r["controller"] == controller:
            groups.setdefault((float(r["payload"]), 0.5 * (float(r["EI0"]) + float(r["EI1"]))), []).append(r)
    for xy, rs in groups.items():
        vals = [r[metric] for r in rs if not r["diverged"] and r.get(metric) is not None]
        div = [r for r in rs if r["diverged"]]
        who = Counter(WHO_FAILED.get(r["who_failed"], "?") for r in div).most_common(1)
        cells[xy] = {"value": max(vals) if vals else None, "runs": len(rs), "diverged": len(div),
                     "who": who[0][0] if who else ""}
    return cells


def _on_plane(rows: Sequence[dict[str, Any]]) -> bool:
    return all(abs(float(r["EI0"]) - float(r["EI1"])) < 1e-12 for r in rows)


def plot_heatmaps(rows: Sequence[dict[str, Any]], path: str | os.PathLike, sigma: float | None = None) -> Path:
    """Draw the heat maps of atlas rows into `path` (PNG); `sigma`: only the runs at that level.

    Needs rows with ``payload``, ``EI0`` and ``EI1`` coordinates (the atlas's
    default plants, or any box with those axes).
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm
    from matplotlib.patches import Patch

    rows = [r for r in rows if sigma is None or r["sigma"] == sigma]
    if not rows or any(k not in rows[0] for k in ("payload", "EI0", "EI1")):
        raise ValueError("plot_heatmaps needs atlas rows with payload, EI0 and EI1 coordinates")
    controllers = list(dict.fromkeys(r["controller"] for r in rows))
    labels = {r["controller"]: r["label"] for r in rows}
    metrics = (("precision", "precision [rad]", 1.0, 1e-3), ("residual_tip", "residual tip [mm]", 1e3, 3.0))
    plane = _on_plane(rows)
    nc = len(controllers)
    fig, axes = plt.subplots(2, nc, figsize=(2.5 * nc + 1.6, 6.4), squeeze=False, constrained_layout=True)
    for m, (metric, title, scale, target) in enumerate(metrics):
        vals = [scale * r[metric] for r in rows if not r["diverged"] and r.get(metric) is not None]
        pos = [v for v in vals if v > 0]
        lo, hi = (min(pos), max(pos)) if pos else (target / 10, target * 10)
        norm = LogNorm(vmin=min(lo, target / 10), vmax=max(hi, target * 10))
        cmap = matplotlib.colormaps["viridis"]
        for k, c in enumerate(controllers):
            ax = axes[m, k]
            cells = heatmap_cells(rows, c, metric)
            _draw(ax, cells, cmap, norm, scale, target, plane)
            ax.set_title(f"{labels[c]}\n{title}", fontsize=9)
            ax.set_xlabel("payload factor (x 0.1 kg)", fontsize=8)
            if k == 0:
                ax.set_ylabel("EI factor, both links (x 1 N m$^2$)" if plane else
                              "EI factor, mean of the links (x 1 N m$^2$)", fontsize=8)
        sm = matplotlib.cm.ScalarMappable(norm=norm, cmap=cmap)
        cb = fig.colorbar(sm, ax=list(axes[m]), shrink=0.9, pad=0.01)
        cb.set_label(f"{title}, worst run", fontsize=8)
        cb.ax.axhline(target, color="red", lw=1.5)
    handles = [Patch(facecolor="0.85", hatch="///", edgecolor="0.4",
                     label="diverged; letter: who failed (C controller, A actuator, M model; n/N: n of N runs)"),
               Patch(facecolor="white", edgecolor="white", label=("\u2713" if plane else "star") +
                     ": worst run within the target (1e-3 rad, 3 mm; red line on the colour bars)")]
    fig.legend(handles=handles, loc="lower center", ncol=2, fontsize=8, frameon=False,
               bbox_to_anchor=(0.5, -0.06))
    sig = sorted({r["sigma"] for r in rows})
    gsets = ", ".join(sorted({r["gain_set"] for r in rows}))
    sensors = ", ".join(sorted({r["sensors"] for r in rows}))
    runs = len(rows) // max(1, len({(r["controller"], r["plant"]) for r in rows}))
    fig.suptitle(f"Robustness atlas, gain set {gsets}, sensors {sensors}, sigma = {', '.join(f'{s:g}' for s in sig)} rad/s$^2$, "
                 f"{runs} run(s) per cell; colour: worst run that did not diverge; the controller keeps its "
                 f"nominal model", fontsize=9)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return Path(path)


def _edges(v: list[float]) -> np.ndarray:
    v = np.asarray(sorted(v), dtype=float)
    if v.size == 1:
        return np.array([v[0] - 0.05, v[0] + 0.05])
    mid = (v[1:] + v[:-1]) / 2
    return np.concatenate(([v[0] - (mid[0] - v[0])], mid, [v[-1] + (v[-1] - mid[-1])]))


def _draw(ax, cells: dict[tuple, dict[str, Any]], cmap, norm, scale: float, target: float, plane: bool) -> None:
    from matplotlib.patches import Rectangle

    xs = sorted({x for x, _ in cells})
    ys = sorted({y for _, y in cells})
    full = plane and len(cells) == len(xs) * len(ys)
    if full:
        ex, ey = _edges(xs), _edges(ys)
        for (x, y), cell in cells.items():
            i, j = xs.index(x), ys.index(y)
            x0, w, y0, h = ex[i], ex[i + 1] - ex[i], ey[j], ey[j + 1] - ey[j]
            v = None if cell["value"] is None else scale * cell["value"]
            face = "0.85" if v is None else cmap(norm(max(v, norm.vmin)))
            ax.add_patch(Rectangle((x0, y0), w, h, facecolor=face, edgecolor="white", lw=0.8))
            if v is not None and v <= target and not cell["diverged"]:
                ax.text(x, y, "\u2713", ha="center", va="center", fontsize=11, color="white", fontweight="bold")
            if cell["diverged"]:
                ax.add_patch(Rectangle((x0, y0), w, h, fill=False, hatch="///", edgecolor="0.35", lw=0))
                text = cell["who"] + ("" if cell["diverged"] == cell["runs"] else
                                      f" {cell['diverged']}/{cell['runs']}")
                ax.text(x + 0, y, text, ha="center", va="center", fontsize=9, fontweight="bold",
                        color="black", bbox=dict(boxstyle="round,pad=0.15", fc="white", ec="none", alpha=0.8))
        ax.set_xlim(ex[0], ex[-1])
        ax.set_ylim(ey[0], ey[-1])
        ax.set_xticks(xs)
        ax.set_yticks(ys)
        ax.set_xticklabels([f"{x:g}" for x in xs], fontsize=7)
        ax.set_yticklabels([f"{y:g}" for y in ys], fontsize=7)
    else:                          # scattered plants (a Sobol sample): one marker per plant
        for (x, y), cell in cells.items():
            v = None if cell["value"] is None else scale * cell["value"]
            if v is not None:
                ax.scatter([x], [y], c=[cmap(norm(max(v, norm.vmin)))], s=60,
                           marker="o" if v > target else "*", edgecolors="none")
            if cell["diverged"]:
                ax.scatter([x], [y], s=110, marker="s", facecolor="0.85", edgecolor="0.35", hatch="///", lw=0.5)
                ax.text(x, y, cell["who"], ha="center", va="center", fontsize=7, fontweight="bold")
        pad_x, pad_y = 0.05 * (max(xs) - min(xs) or 1.0), 0.05 * (max(ys) - min(ys) or 1.0)
        ax.set_xlim(min(xs) - pad_x, max(xs) + pad_x)
        ax.set_ylim(min(ys) - pad_y, max(ys) + pad_y)
        ax.tick_params(labelsize=7)
        ax.grid(True, alpha=0.3)
