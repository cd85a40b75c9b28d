"""The result of an atlas: its rows, a per-controller summary, CSV, and the files of `AtlasResult.write`."""

from __future__ import annotations

import csv
import io
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .heatmap import WHO_FAILED

__all__ = ["AtlasResult"]

_SUMMARY_COLUMNS = ("controller", "runs", "diverged", "controller_failed", "actuator_failed", "model_failed",
                    "meets_targets", "precision_median", "precision_max", "residual_tip_max_mm", "peak_torque_max")


@dataclass(repr=False)
class AtlasResult:
    """Rows of an atlas (one dict per run) and where they live.

    Examples
    --------
    >>> from pathlib import Path
    >>> from flexctl.robustness import AtlasResult
    >>> AtlasResult([], Path("runs.jsonl"), 0, 0)
    AtlasResult(0 runs, 0 diverged, 0 meet the targets; rows in runs.jsonl)
    """

    rows: list
    path: Path
    ran: int
    skipped: int
    axes: tuple = ()

    def __repr__(self) -> str:
        div = [r for r in self.rows if r["diverged"]]
        who = {w: sum(r["who_failed"] == w for r in div) for w in WHO_FAILED}
        by = ", ".join(f"{w} {n}" for w, n in who.items() if n)
        ctrls = len({r["controller"] for r in self.rows})
        return (f"AtlasResult({len(self.rows)} runs" + (f" of {ctrls} controllers" if ctrls else "")
                + f", {len(div)} diverged" + (f" ({by})" if by else "")
                + f", {sum(bool(r['meets_targets']) for r in self.rows)} meet the targets; rows in {self.path})")

    def summary(self) -> list[dict[str, Any]]:
        """Per controller: runs, diverged (by who failed), runs meeting the targets, precision and residual tip
        (over the runs that did not diverge) and peak torque."""
        out = []
        for c in dict.fromkeys(r["controller"] for r in self.rows):
            rs = [r for r in self.rows if r["controller"] == c]
            ok = [r for r in rs if not r["diverged"]]
            prec = [r["precision"] for r in ok]
            out.append({"controller": rs[0]["label"], "runs": len(rs), "diverged": len(rs) - len(ok),
                        **{f"{w}_failed": sum(r["who_failed"] == w for r in rs) for w in WHO_FAILED},
                        "meets_targets": sum(bool(r["meets_targets"]) for r in rs),
                        "precision_median": float(np.median(prec)) if prec else None,
                        "precision_max": max(prec) if prec else None,
                        "residual_tip_max_mm": 1e3 * max(r["residual_tip"] for r in ok) if ok else None,
                        "peak_torque_max": max((r["peak_torque"] for r in rs if r["peak_torque"] is not None),
                                               default=None)})
        return out

    def table(self) -> str:
        """The per-controller summary as a Markdown table."""
        rows = self.summary()
        lines = ["| " + " | ".join(_SUMMARY_COLUMNS) + " |", "|" + "---|" * len(_SUMMARY_COLUMNS)]
        lines += ["| " + " | ".join(_fmt(r[k]) for k in _SUMMARY_COLUMNS) + " |" for r in rows]
        return "\n".join(lines)

    def columns(self) -> list[str]:
        """The CSV columns: the row fields in a fixed order."""
        head = ["controller", "label", "gain_set", "plant", *self.axes, "sigma", "seed", "sensors", "t_end"]
        tail = ["diverged", "who_failed", "t_diverged", "precision", "residual_tip", "peak_tip", "peak_torque",
                "saturation", "meets_targets", "stop", "key"]
        extra = [k for r in self.rows[:1] for k in r if k not in head and k not in tail]
        return head + extra + tail

    def to_csv(self, path: str | os.PathLike | None = None) -> str:
        """Every row as CSV (written to `path` if given); returns the text."""
        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=self.columns(), extrasaction="ignore", lineterminator="\n")
        w.writeheader()
        for r in self.rows:
            w.writerow({k: ("" if v is None else v) for k, v in r.items()})
        text = buf.getvalue()
        if path is not None:
            Path(path).write_text(text)
        return text

    def plot_heatmaps(self, path: str | os.PathLike, sigma: float | None = None) -> Path:
        """Heat maps payload x EI per controller (precision and residual tip); see `flexctl.robustness.heatmap`."""
        from .heatmap import plot_heatmaps

        return plot_heatmaps(self.rows, path, sigma=sigma)

    def write(self, outdir: str | os.PathLike) -> dict[str, Path]:
        """Write ``atlas.csv`` (every row), ``summary.md``, ``summary.csv`` and ``heatmaps.png`` (one per sigma,
        ``heatmaps_sigma<S>.png``, when there are several)."""
        out = Path(outdir)
        out.mkdir(parents=True, exist_ok=True)
        paths = {"csv": out / "atlas.csv", "summary": out / "summary.md", "summary_csv": out / "summary.csv"}
        self.to_csv(paths["csv"])
        paths["summary"].write_text(_summary_page(self) + "\n")
        s = self.summary()
        paths["summary_csv"].write_text(",".join(_SUMMARY_COLUMNS) + "\n" + "".join(
            ",".join(_fmt(r[k]) for k in _SUMMARY_COLUMNS) + "\n" for r in s))
        sigmas = sorted({r["sigma"] for r in self.rows})
        if len(sigmas) <= 1:
            paths["heatmaps"] = self.plot_heatmaps(out / "heatmaps.png")
        else:
            for sg in sigmas:
                paths[f"heatmaps_sigma{sg:g}"] = self.plot_heatmaps(out / f"heatmaps_sigma{sg:g}.png", sigma=sg)
        return paths


def _summary_page(res: AtlasResult) -> str:
    rows = res.rows
    sets = sorted({r["gain_set"] for r in rows})
    return "\n".join([
        "# Robustness atlas", "",
        f"{len(rows)} runs: gain set {', '.join(sets)}; sigma {sorted({r['sigma'] for r in rows})} rad/s^2 "
        f"(acceleration scaling); {len({r['seed'] for r in rows})} seed(s); {len({r['plant'] for r in rows})} "
        f"true plants; sensors {', '.join(sorted({r['sensors'] for r in rows}))}. The controller keeps its "
        "nominal model. precision: max |theta - theta_F| over t >= 6 s [rad]; residual tip: max |w_i| over "
        "[t_move + 1, t_move + 5] s (cut at the run's end) [mm]; meets_targets: not diverged, precision <= 1e-3 "
        "rad and residual tip <= 3 mm. Who failed: controller (its nominal model refused the state or its torque "
        "was not finite), actuator (torque at its limit for most of the last 0.5 s before the stop), model (the "
        "true plant left the model's validity range without that saturation).", "",
        res.table()])


def _fmt(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return f"{v:.3g}"
    return str(v)
