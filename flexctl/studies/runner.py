"""The demo behind ``flexctl demo``: the paper's tables and figures, the comparison, the atlas, the FMU.

The single runs it and the command line share (one case, one sweep point)
are in `flexctl.studies.cases`; their names stay importable from here.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from ..fmi.plant import build as build_fmu
from ..native.toolchain import require_compiler
from .cases import (CONTROLLERS, MAX_T_END, MIN_T_END, arm_option, check_case, run_point,  # noqa: F401
                    run_points, simulate_case, true_arm)

__all__ = ["CONTROLLERS", "MIN_T_END", "MAX_T_END", "check_case", "true_arm", "arm_option", "run_point", "run_points",
           "simulate_case",
           "demo", "DEMO_STAGES", "DEMO_STAGE_SECONDS", "demo_weights", "write_timings"]

def demo(out: str | Path = "flexctl-out", quick: bool = False, progress: bool = True) -> Path:
    """The main job: the paper comparison, Table 1, its figures, and the plant FMU.

    Writes ``<out>/paper/`` (Figures 2-11, ``table1.md``/``.csv``, the
    breaking-sigma study; see `flexctl.paper.reproduce`), ``<out>/modal/``
    (modal analysis plots), ``<out>/arm.fmu`` (FMI 2.0 co-simulation and
    model exchange) and ``<out>/index.md``, one page listing every table and
    figure with what each column means. ``quick=True`` shrinks the
    experiment (2 seeds, a 4.5 s horizon, a short breaking study) for smoke
    tests.

    Raises
    ------
    ValueError
        If `out` is a file.
    flexctl.fmu.BuildError
        If there is no C compiler; checked before any computation.
    """
    from .paper import PaperSetup, reproduce
    from ..progress import Progress

    outdir = Path(out)
    if outdir.exists() and not outdir.is_dir():
        raise ValueError(f"out {str(outdir)!r} is a file, not a folder")
    require_compiler()
    outdir.mkdir(parents=True, exist_ok=True)
    weights = demo_weights(outdir, quick)
    with Progress(len(DEMO_STAGES), "demo", enabled=progress, weights=weights) as bar:
        def step(stage: str) -> None:
            k = bar.done + 1
            bar.advance(note=f"{stage} done" + (f"; next: {DEMO_STAGES[k]}" if k < len(DEMO_STAGES) else ""))
        if quick:
            setup = PaperSetup(t_end=4.5, seeds=2)
            rep = reproduce(outdir / "paper", setup, workers=2, break_sigmas=(20.0, 120.0),
                            break_sigmas_torque=(0.01, 1.0), break_seeds=1, rigid_sample_times=(1e-3,),
                            progress=step)
        else:
            rep = reproduce(outdir / "paper", workers=2, progress=step)
        _modal_outputs(outdir / "modal")
        step("modal analysis")
        build_fmu(outdir / "arm.fmu")
        step("plant FMU")
        from .vibration import write_study      # tip-level study: shaping, composite SMC, GIFs

        vibration = write_study(outdir / "vibration", gifs=not quick)
        step("vibration study")
        comparison = _comparison(outdir / "comparison", quick)
        step("controller comparison")
        atlas = _atlas(outdir / "atlas", quick)
        step("robustness atlas")
        comparison.update(_two_axes(outdir / "comparison", quick))
        step("verdict on both axes")
    write_timings(outdir, quick, bar.durations)
    from .paper import write_index

    write_index(outdir, rep, modal_dir=outdir / "modal", fmu_path=outdir / "arm.fmu")
    from .vibration import index_section

    with open(outdir / "index.md", "a") as fh:
        fh.write(index_section(vibration, outdir))
        fh.write(_comparison_index(comparison, outdir))
        fh.write(_atlas_index(atlas, outdir))
        fh.write(f"\n## Timings\n\n- [{TIMINGS_FILE}]({TIMINGS_FILE}): the measured duration [s] of each stage of "
                 "this run and the machine it ran on (cores, load); the next demo in this folder estimates "
                 "its time left from it\n")
    table = outdir / "paper" / "table1.md"
    if table.exists():
        print(table.read_text())
    return outdir


#: Stages of `demo`, in order: those of `flexctl.paper.reproduce`, then the demo's own.
DEMO_STAGES = ("Table 1 grid", "breaking sigma (acceleration)", "breaking sigma (torque)", "vibration surfaces",
               "decoupling variants", "figures", "modal analysis", "plant FMU", "vibration study",
               "controller comparison", "robustness atlas", "verdict on both axes")

#: Seconds per stage of `demo` (full, quick), measured on 2 cores at load average 1-2 (2026-12-17:
#: full 160 s, quick 17 s) and used until a run has left its own ``timings.json``; the ETA uses
#: only their ratios.
DEMO_STAGE_SECONDS = {
    False: (1.4, 1.2, 0.8, 0.4, 0.2, 5.2, 0.8, 2.7, 27.7, 64.8, 11.2, 43.5),
    True: (0.23, 0.13, 0.13, 0.31, 0.06, 6.1, 0.72, 2.6, 1.8, 0.46, 2.2, 1.9),
}

#: The file in the demo's output folder holding the measured duration of each stage.
TIMINGS_FILE = "timings.json"


def demo_weights(out: str | Path, quick: bool) -> list[float]:
    """Expected seconds of each stage of `demo` (`DEMO_STAGES`), for its progress ETA.

    The durations measured by the last demo of the same kind (full or
    ``quick``) in `out` (its ``timings.json``), else `DEMO_STAGE_SECONDS`.
    `flexctl.progress.Progress` scales them by the speed measured so far.

    Examples
    --------
    >>> import tempfile
    >>> from flexctl.runner import DEMO_STAGES, DEMO_STAGE_SECONDS, demo_weights, write_timings
    >>> d = tempfile.mkdtemp()
    >>> demo_weights(d, quick=True)[-1] == DEMO_STAGE_SECONDS[True][-1]    # nothing measured here yet
    True
    >>> _ = write_timings(d, True, [float(k + 1) for k in range(len(DEMO_STAGES))])
    >>> demo_weights(d, quick=True)[-1], demo_weights(d, quick=False) == list(DEMO_STAGE_SECONDS[False])
    (12.0, True)
    """
    default = list(DEMO_STAGE_SECONDS[bool(quick)])
    try:
        rec = json.loads((Path(out) / TIMINGS_FILE).read_text())
        stages = rec["stages"]
        if rec.get("quick") != bool(quick) or [n for n, _ in stages] != list(DEMO_STAGES):
            return default
        w = [float(v) for _, v in stages]
    except (OSError, ValueError, KeyError, TypeError):
        return default
    return w if all(math.isfinite(v) and v > 0 for v in w) else default


def write_timings(out: str | Path, quick: bool, durations: list[float]) -> Path:
    """Write ``<out>/timings.json``: each stage's measured duration [s] and the machine it ran on."""
    import os
    import platform

    if len(durations) != len(DEMO_STAGES):
        raise ValueError(f"durations must hold {len(DEMO_STAGES)} stage times, got {len(durations)}")
    try:
        load = f"{os.getloadavg()[0]:.1f}"
    except (OSError, AttributeError):
        load = "unknown"
    rec = {"quick": bool(quick), "stages": [[n, round(float(d), 3)] for n, d in zip(DEMO_STAGES, durations)],
           "total_s": round(float(sum(durations)), 1),
           "machine": f"{os.cpu_count()} cores, load {load} at the end, {platform.machine()}, "
                      f"Python {platform.python_version()}"}
    from .comparison import write_texts        # atomic: an interrupted write leaves the last timings

    return write_texts(out, {TIMINGS_FILE: json.dumps(rec, indent=1) + "\n"})[TIMINGS_FILE]


def _comparison(out: Path, quick: bool) -> dict[str, Path]:
    """The comparison that survives tuning (`flexctl.comparison`); a small subset when `quick`."""
    from .comparison import run_comparison, write_comparison

    if quick:
        breaks, t1 = run_comparison(("tuned",), ["STA", "NF-SMC"], seeds=2, t_end=4.5, axis=(20.0, 120.0, 720.0),
                                    sigmas=(0.0, 20.0), workers=1)
    else:
        breaks, t1 = run_comparison(workers=2)
    return write_comparison(out, breaks, t1)


def _two_axes(out: Path, quick: bool) -> dict[str, Path]:
    """The verdict on both axes (`flexctl.robustness.verdict`): breaking sigma at the nominal and the worst
    box plant, and the fraction of the box meeting the targets; ``quick``: STA and CT-PD, tuned, 2 seeds."""
    from .robustness.verdict import box_sample, two_axis_rows, write_two_axes

    if quick:
        rows = two_axis_rows(["sta", "pd"], ["tuned"], seeds=2, t_end=7.0, axis=(20.0, 120.0, 720.0),
                             plants=box_sample(sobol=4), workers=1)
    else:
        rows = two_axis_rows(plants=box_sample(sobol=32), workers=2)
    return write_two_axes(out, rows)


def _atlas(out: Path, quick: bool) -> dict[str, Any]:
    """The demo's quick robustness atlas (`flexctl.robustness.atlas`): sigma = 0, payload x EI of both links.

    Full demo: every controller with the untuned and the tuned gain sets on the 5 x 5 grid (a controller
    without that gain set is left out and named in the index); ``quick``: STA, CT-PD and STA + ZVD, tuned, 3 x 3.
    The full atlas (sigma, seeds, the whole box) is ``flexctl atlas``.
    """
    from .robustness import default_plants
    from .robustness.runs import CONTROLLERS, atlas, available

    sets = {"tuned": ["sta", "pd", "sta+zvd"]} if quick else {g: list(CONTROLLERS) for g in ("untuned", "tuned")}
    written: dict[str, Any] = {}
    for gain_set, keys in sets.items():
        keys, missing = available(gain_set, keys)
        res = atlas(keys, gain_set, plants=default_plants(3 if quick else 5), sigmas=(0.0,), seeds=1,
                    out=out / gain_set / "runs.jsonl", progress=False)
        written[gain_set] = {"paths": {"runs": res.path, **res.write(out / gain_set)}, "missing": missing,
                             "result": res}
    return written


def _atlas_index(atlas: dict[str, Any], outdir: Path) -> str:
    rel = lambda p: p.relative_to(outdir).as_posix()  # noqa: E731
    what = {"summary": "per controller: runs, diverged and who failed (controller / actuator / model), runs "
                       "meeting the targets (precision <= 1e-3 rad, residual tip <= 3 mm), precision [rad], "
                       "residual tip [mm], peak torque [N m]",
            "summary_csv": "the same summary as CSV",
            "heatmaps": "heat maps payload x EI (both links) per controller: precision and residual tip, "
                        "diverged cells hatched with the letter of who failed",
            "csv": "every run: plant coordinates (payload, EI0, EI1, hubs, friction factors), sigma, seed, "
                   "diverged, who_failed, stop (the engine's message), t_diverged, precision [rad], "
                   "residual_tip [m], peak_tip [m], peak_torque [N m], saturation, meets_targets",
            "runs": "the resumable JSON-lines file of the runs (one line per run)"}
    lines = ["", "## Robustness atlas (flexctl.robustness; the full atlas: flexctl atlas)", "",
             "sigma = 0, 10 s at 1 kHz, payload x EI of both links over the uncertainty box (hub inertias at "
             "nominal, joint friction at its reference: see docs/robustness.md); the controller keeps its "
             "nominal model.", ""]
    for gain_set, entry in atlas.items():
        lines.append(f"Gain set `{gain_set}`: {entry['result']!r}".replace(str(entry["result"].path), "runs.jsonl"))
        lines.append("")
        lines += [f"- [{rel(p)}]({rel(p)}): {what[k]}" for k, p in entry["paths"].items() if k in what]
        lines += [f"- left out: `{k}` ({why})" for k, why in entry["missing"].items()]
        lines.append("")
    return "\n".join(lines)


def _comparison_index(paths: dict[str, Path], outdir: Path) -> str:
    rel = lambda p: p.relative_to(outdir).as_posix()  # noqa: E731
    what = {
        "verdict.md": "which conclusions hold for every gain set and which depend on one, read off the tables",
        "breaking_sigma.md": "breaking sigma [rad/s^2] per variant and gain set, 20 seeds, 95 % Wilson interval; "
                             "columns: variant, gains (untuned / tuned / tuned+limit), breaking sigma [interval], "
                             "diverged seeds at the sigmas around it, sigma = 0 precision [rad] and peak torque [N m]",
        "table1.md": "Table 1 for every variant and gain set: (a) precision [rad] over t in [4, 10] s, (b) diverged "
                     "seeds with the Wilson interval, (c) peak torque [N m] and time at the torque limit",
        "gain_sets.md": "the gain sets (paper, untuned, tuned) of every controller with their provenance",
        "summary.md": "the short summary of the README's honest-summary section, with its numbers",
        "breaking_sigma.png": "the breaking-sigma table as a figure (log axis, interval bars)",
        "two_axes.md": "robustness on both axes: per controller and gain set, the breaking sigma [rad/s^2] at the "
                       "nominal plant and at the worst payload x EI corner of the box, the fraction of a box sample "
                       "meeting the targets at sigma = 0, and who failed where runs diverged",
        "two_axes_summary.md": "what holds on both axes, the README's reading",
    }
    lines = ["", "## Controller comparison (gain sets, baselines, ablations)", ""]
    lines += [f"- [{rel(paths[k])}]({rel(paths[k])}): {v}" for k, v in what.items() if k in paths]
    lines += [f"- {rel(paths[k])}: the same numbers as CSV" for k in ("breaking_sigma.csv", "table1.csv",
                                                                   "two_axes.csv") if k in paths]
    return "\n".join(lines) + "\n"


def _modal_outputs(out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    from ..analysis.modal import modal_analysis

    out.mkdir(parents=True, exist_ok=True)
    res = modal_analysis(theta2=0.0, joints="free")
    fig = res.plot()
    fig.savefig(out / "mode_shapes.png", dpi=110)
    plt.close(fig)
    with open(out / "modes.csv", "w") as fh:
        fh.write("mode,frequency_hz,damping_ratio\n")
        for k, (f, z) in enumerate(zip(res.frequencies_hz, res.damping_ratios)):
            fh.write(f"{k},{f:.6f},{z:.6f}\n")


