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

from ..model.params import ArmParameters

__all__ = ["CONTROLLERS", "MIN_T_END", "MAX_T_END", "check_case", "true_arm", "arm_option", "run_point", "run_points",
           "simulate_case",
           "demo", "DEMO_STAGES", "DEMO_STAGE_SECONDS", "demo_weights", "write_timings"]

#: Command-line names of the controllers -> names used by `flexctl.paper`.
CONTROLLERS = {"sta": "STA", "nfsmc": "NF-SMC", "smc": "SMC"}

#: Shortest run [s]: the move lasts t_f = 3 s and precision is measured over t >= t_f + 1 s.
MIN_T_END = 4.0
#: Longest run [s] (a 1 kHz run of this length holds 3.6 million samples per signal).
MAX_T_END = 3600.0

_SCALINGS = ("acceleration", "torque")


def _controller_name(name: str) -> str:
    if name not in CONTROLLERS:
        raise ValueError(f"controller must be one of {sorted(CONTROLLERS)}, got {name!r}")
    return CONTROLLERS[name]


def _real(x: Any) -> bool:
    return isinstance(x, (int, float, np.integer, np.floating)) and not isinstance(x, (bool, np.bool_))


def check_case(controller: str, sigma: float = 0.0, seed: int = 0, t_end: float = 10.0,
               scaling: str = "acceleration", mp: float | None = None, ei_scale: float = 1.0,
               names: dict[str, str] | None = None) -> None:
    """Refuse a bad run before any work: `ValueError` naming the input and its value.

    The arguments are those of `simulate_case`; `names` maps an argument to the
    name used in the message (the command line passes its option names).

    Examples
    --------
    >>> from flexctl.runner import check_case
    >>> check_case("sta", sigma=6.0, seed=1)
    >>> check_case("sta", t_end=2.0)
    Traceback (most recent call last):
    ...
    ValueError: t_end must be > 4 s (the move lasts tf = 3 s and precision is measured over t >= tf + 1 s), got 2.0
    >>> check_case("pid", names={"controller": "--controller"})
    Traceback (most recent call last):
    ...
    ValueError: --controller must be one of sta, nfsmc, smc, got 'pid'
    """
    n = {k: k for k in ("controller", "sigma", "seed", "t_end", "scaling", "mp", "ei_scale")}
    n.update(names or {})
    if controller not in CONTROLLERS:
        raise ValueError(f"{n['controller']} must be one of {', '.join(CONTROLLERS)}, got {controller!r}")
    if not (_real(sigma) and math.isfinite(sigma) and sigma >= 0):
        raise ValueError(f"{n['sigma']} must be a finite number >= 0, got {sigma!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"{n['seed']} must be an integer >= 0, got {seed!r}")
    if not (_real(t_end) and math.isfinite(t_end)):
        raise ValueError(f"{n['t_end']} must be a finite number [s], got {t_end!r}")
    if not t_end > MIN_T_END:
        raise ValueError(f"{n['t_end']} must be > {MIN_T_END:g} s (the move lasts tf = 3 s and precision "
                         f"is measured over t >= tf + 1 s), got {t_end!r}")
    if t_end > MAX_T_END:
        raise ValueError(f"{n['t_end']} must be <= {MAX_T_END:g} s, got {t_end!r}")
    if scaling not in _SCALINGS:
        raise ValueError(f"{n['scaling']} must be one of {', '.join(_SCALINGS)}, got {scaling!r}")
    if mp is not None and not (_real(mp) and math.isfinite(mp) and mp >= 0):
        raise ValueError(f"{n['mp']} must be a finite number >= 0 [kg], got {mp!r}")
    if not (_real(ei_scale) and math.isfinite(ei_scale) and ei_scale > 0):
        raise ValueError(f"{n['ei_scale']} must be a finite number > 0, got {ei_scale!r}")


def true_arm(mp: float | None = None, ei_scale: float = 1.0,
             nominal: ArmParameters | None = None) -> ArmParameters:
    """The simulated plant: `nominal` with payload mass `mp` and every link's EI scaled by `ei_scale`.

    Examples
    --------
    >>> from flexctl.runner import true_arm
    >>> p = true_arm(mp=0.2, ei_scale=0.8)
    >>> p.mp, p.EI1, p.EI2
    (0.2, 0.8, 0.8)
    >>> from flexctl import ArmParameters
    >>> true_arm(ei_scale=2.0, nominal=ArmParameters.uniform(3, model="exact")).EI3
    2.0
    """
    nominal = nominal or ArmParameters()
    if not (isinstance(ei_scale, (int, float)) and math.isfinite(ei_scale) and ei_scale > 0):
        raise ValueError(f"ei_scale must be a finite number > 0, got {ei_scale!r}")
    scaled = {f"EI{i + 1}": link.EI * ei_scale for i, link in enumerate(nominal.links)}
    return nominal.replace(mp=nominal.mp if mp is None else mp, **scaled)


def arm_option(options: dict[str, Any]) -> ArmParameters | None:
    """The nominal arm of a sweep point's ``options["arm"]`` (`ArmParameters.to_dict`), None if absent.

    Examples
    --------
    >>> from flexctl import ArmParameters
    >>> from flexctl.runner import arm_option
    >>> arm_option({"arm": ArmParameters.uniform(3, model="exact").to_dict()}).n_links
    3
    >>> arm_option({"scaling": "torque"}) is None
    True
    """
    raw = options.get("arm")
    if raw is None:
        return None
    return raw if isinstance(raw, ArmParameters) else ArmParameters.from_dict(raw)


def _check_arm(controller: str, arm: ArmParameters | None, setup: Any) -> None:
    """Raise `ValueError` if `controller` or the disturbance cannot be built for `arm` (before any run)."""
    if arm is None or arm.n_links == 2:
        return
    from .paper import make_controller
    from ..signals.reference import disturbance

    try:
        make_controller(_controller_name(controller), setup, nominal=arm)
        d = disturbance(setup.T[:2], 0.0, seed=0, Tw=setup.Tw, scaling=setup.scaling, nominal=arm)
        if np.shape(d)[0] != arm.n_links:
            raise ValueError(f"the disturbance has {np.shape(d)[0]} joints")
    except (ValueError, IndexError, TypeError) as exc:
        raise ValueError(f"arm: controller {controller!r} cannot run a {arm.n_links}-link arm in this build "
                         f"({type(exc).__name__}: {exc})") from None


def _simulate(controller: str, t_end: float, scaling: str, cases: list[tuple], threads: int | None = None,
              arm: ArmParameters | None = None):
    """Cases ``(sigma, seed, mp, ei_scale)`` of one controller as one engine batch: (setup, batch, metrics).

    `arm`: the nominal arm (the controller's model, and the true plant before `true_arm`'s
    changes); None: the default arm, ``ArmParameters()`` (the exact model). The move, the
    gains and the sampling are the paper's (`flexctl.paper.PaperSetup`).
    """
    for sigma, seed, mp, ei in cases:
        check_case(controller, sigma, seed, t_end, scaling, mp, ei)
    from ..sim.loops import simulate_batch
    from ..sim.metrics import Trajectory, compute_metrics
    from .paper import PaperSetup, make_controller
    from ..signals.reference import disturbance

    arm = ArmParameters() if arm is None else arm
    setup = PaperSetup(horizon=t_end, scaling=scaling, arm=arm)
    _check_arm(controller, arm, setup)
    ctrl = make_controller(_controller_name(controller), setup)
    T = setup.T
    d = np.stack([disturbance(T, sigma, seed=seed, Tw=setup.Tw, scaling=scaling, nominal=arm)
                  for sigma, seed, _, _ in cases])
    arms = [true_arm(mp, ei, arm) for _, _, mp, ei in cases]
    batch = simulate_batch(ctrl, T, d, arm=arms, theta0=setup.theta0, thetaF=setup.thetaF, tf=setup.tf,
                           threads=threads)
    metrics = [compute_metrics(Trajectory.from_batch(batch, b), setup.theta0, setup.thetaF, setup.tf)
               for b in range(len(cases))]
    return setup, batch, metrics


def _run(controller: str, sigma: float, seed: int, t_end: float, scaling: str,
         mp: float | None, ei_scale: float, arm: ArmParameters | None = None):
    """One run through the fast path: (setup, batch result, metrics)."""
    setup, batch, metrics = _simulate(controller, t_end, scaling, [(sigma, seed, mp, ei_scale)], arm=arm)
    return setup, batch, metrics[0]


def run_point(point: dict[str, Any]) -> dict[str, Any]:
    """Sweep runner: metrics of one grid point (see `flexctl.sweep.sweep`).

    `point` has ``controller`` (``"sta"``, ``"nfsmc"``, ``"smc"``), ``sigma``,
    ``seed``, ``mp``, ``ei_scale``, ``t_end`` and ``options`` (``scaling``).
    The result holds ``status`` and the flat metrics of
    `flexctl.metrics.Metrics.as_dict`, plus the worst-joint values
    ``peak_tip_deflection`` and ``peak_torque``.
    """
    return run_points([point])[0]


def simulate_case(controller: str, sigma: float = 0.0, seed: int = 0, t_end: float = 10.0,
                  out: str | Path = "flexctl-out/simulate", scaling: str = "acceleration",
                  mp: float | None = None, ei_scale: float = 1.0,
                  arm: ArmParameters | None = None) -> dict[str, Any]:
    """One closed-loop run of the paper's experiment, written into `out`.

    Files, named ``<controller>_sigma<sigma>_seed<seed>``: ``.csv`` (the
    trajectory, columns ``t``, ``theta[0]``, ..., ``s[1]``), ``.json`` (the
    metrics of `flexctl.metrics`, per-joint values as ``name[0]``,
    ``name[1]``, plus ``t_diverged`` and ``message``, when and why a
    diverged run stopped; a metric that does not exist is null),
    ``.npz`` (the whole `flexctl.loops.BatchResult`, reload with
    `flexctl.results.load_result`) and ``.png`` (its plot).

    Parameters
    ----------
    controller : {"sta", "nfsmc", "smc"}
        The controller (gains of `flexctl.paper.PaperSetup`).
    sigma : float
        Disturbance level, >= 0 (see `scaling`).
    seed : int
        Disturbance seed, >= 0.
    t_end : float
        Simulated time [s], > `MIN_T_END`.
    out : path
        Output folder (created).
    scaling : {"acceleration", "torque"}
        What sigma measures (`flexctl.reference.disturbance_gain`).
    mp : float, optional
        True payload mass [kg] (model mismatch).
    ei_scale : float
        True EI as a multiple of nominal.
    arm : ArmParameters, optional
        The nominal arm (the controller's model; the true plant is it with
        `mp` and `ei_scale`). None: the paper's arm.

    Returns
    -------
    dict
        Status, ``why`` (for a diverged run: when and why it stopped), the
        main metrics and the paths written.

    Raises
    ------
    ValueError
        For a bad input (before any work; see `check_case`).

    Examples
    --------
    >>> import tempfile
    >>> from flexctl.runner import simulate_case
    >>> s = simulate_case("sta", sigma=6.0, t_end=4.5, out=tempfile.mkdtemp())
    >>> s["status"], s["precision [rad]"] < 1e-2
    ('ok', True)
    """
    from ..sim.results import save_result

    check_case(controller, sigma, seed, t_end, scaling, mp, ei_scale)
    setup, b, m = _run(controller, sigma, seed, t_end, scaling, mp, ei_scale, arm)
    outdir = Path(out)
    outdir.mkdir(parents=True, exist_ok=True)
    stem = f"{controller}_sigma{sigma:g}_seed{seed}"
    paths = [outdir / f"{stem}{ext}" for ext in (".csv", ".json", ".npz", ".png")]
    csv_path, json_path, npz_path, png_path = paths
    meta = {"controller": CONTROLLERS[controller], "gains": setup.gains[CONTROLLERS[controller]],
            "sigma": sigma, "seed": seed, "scaling": scaling, "t_end": t_end,
            "mp": mp, "ei_scale": ei_scale, "theta0": setup.theta0, "thetaF": setup.thetaF, "tf": setup.tf,
            **({} if arm is None else {"arm": arm.to_dict()})}
    why = _why(b, 0)
    _write_trajectory(csv_path, b)
    record = {**m.as_dict(), "t_diverged": float(b.t_diverged[0]), "message": b.message[0] if why else ""}
    json_path.write_text(json.dumps({k: _plain(v) for k, v in record.items()}, indent=2, allow_nan=False) + "\n")
    save_result(b, npz_path, metadata=meta)
    _plot_run(png_path, b, f"{CONTROLLERS[controller]}, $\\sigma$ = {sigma:g} ({scaling}), seed {seed}", meta)
    return {"status": m.status, **({"why": why} if why else {}), "precision [rad]": m.precision,
            "rms position error [rad]": m.rms_position_error,
            "peak tip deflection [m]": float(np.max(m.peak_tip_deflection)),
            "peak torque [N m]": float(np.max(m.peak_torque)),
            "written": ", ".join(str(p) for p in paths)}


def _plain(v: Any) -> Any:
    """A JSON value: a non-finite float (a metric of a diverged run) is null."""
    if isinstance(v, (float, np.floating)):
        return float(v) if math.isfinite(v) else None
    return v


def _why(batch: Any, b: int) -> str:
    """``"diverged at t = ... s: <message>"`` for a diverged run `b` of a batch, else ``""``."""
    if not batch.diverged[b]:
        return ""
    return f"diverged at t = {batch.t_diverged[b]:.3f} s: {batch.message[b]}"


def _write_trajectory(path: Path, b) -> None:
    n = b.theta.shape[-1]
    cols = ["t"] + [f"{name}[{i}]" for name in ("theta", "theta_d", "tau", "tip_deflection", "s") for i in range(n)]
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        for k, t in enumerate(b.t):
            w.writerow([f"{t:.6g}", *(f"{v:.9g}" for v in (*b.theta[0, k], *b.theta_d[k], *b.tau[0, k],
                                                           *b.tip_deflection[0, k], *b.s[0, k]))])


def _plot_run(path: Path, b, title: str, meta: dict[str, Any]) -> None:
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    from ..sim.results import plot_result

    fig = plot_result(b, title=title)
    fig.savefig(path, dpi=110)
    plt.close(fig)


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
    from .. import fmu
    from .paper import PaperSetup, reproduce
    from ..progress import Progress

    outdir = Path(out)
    if outdir.exists() and not outdir.is_dir():
        raise ValueError(f"out {str(outdir)!r} is a file, not a folder")
    fmu.require_compiler()
    outdir.mkdir(parents=True, exist_ok=True)
    weights = demo_weights(outdir, quick)
    with Progress(len(DEMO_STAGES), "demo", enabled=progress, weights=weights) as bar:
        def step(stage: str) -> None:
            k = bar.done + 1
            bar.advance(note=f"{stage} done" + (f"; next: {DEMO_STAGES[k]}" if k < len(DEMO_STAGES) else ""))
        if quick:
            setup = PaperSetup(horizon=4.5, seeds=2)
            rep = reproduce(outdir / "paper", setup, processes=2, break_sigmas=(20.0, 120.0),
                            break_sigmas_torque=(0.01, 1.0), break_seeds=1, rigid_sample_times=(1e-3,),
                            progress=step)
        else:
            rep = reproduce(outdir / "paper", processes=2, progress=step)
        _modal_outputs(outdir / "modal")
        step("modal analysis")
        fmu.build(outdir / "arm.fmu")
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
                                    sigmas=(0.0, 20.0), processes=1)
    else:
        breaks, t1 = run_comparison(processes=2)
    return write_comparison(out, breaks, t1)


def _two_axes(out: Path, quick: bool) -> dict[str, Path]:
    """The verdict on both axes (`flexctl.robustness.verdict`): breaking sigma at the nominal and the worst
    box plant, and the fraction of the box meeting the targets; ``quick``: STA and CT-PD, tuned, 2 seeds."""
    from .robustness.verdict import box_sample, two_axis_rows, write_two_axes

    if quick:
        rows = two_axis_rows(["sta", "pd"], ["tuned"], seeds=2, t_end=7.0, axis=(20.0, 120.0, 720.0),
                             plants=box_sample(sobol=4), processes=1)
    else:
        rows = two_axis_rows(plants=box_sample(sobol=32), processes=2)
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


def _group_key(point: dict[str, Any]) -> tuple:
    """Points with the same key share a controller, a horizon and options: one engine batch."""
    return (point["controller"], float(point["t_end"]), json.dumps(point.get("options", {}), sort_keys=True))


def run_points(points: list[dict[str, Any]], threads: int | None = None) -> list[dict[str, Any]]:
    """Sweep runner for a chunk of points: one engine batch per group, rows as `run_point`'s.

    Points that share a controller, ``t_end`` and ``options`` run as one call
    of the compiled engine (`flexctl.loops.simulate_batch` with per-run true
    plants and disturbances); each run is independent in the engine, so a
    row is the same whether its point ran alone or in a chunk. `threads` is
    passed to the engine (the sweep passes 1: its workers are processes).

    Examples
    --------
    >>> from flexctl.runner import run_points
    >>> pts = [{"controller": "smc", "sigma": s, "seed": 0, "mp": 0.1, "ei_scale": 1.0, "t_end": 4.5,
    ...         "options": {}} for s in (0.0, 6.0)]
    >>> [r["status"] for r in run_points(pts)]
    ['ok', 'ok']
    """
    rows: list[dict[str, Any] | None] = [None] * len(points)
    groups: dict[tuple, list[int]] = {}
    for i, p in enumerate(points):
        groups.setdefault(_group_key(p), []).append(i)
    for (controller, t_end, _), idx in groups.items():
        options = points[idx[0]].get("options", {})
        scaling = options.get("scaling", "acceleration")
        cases = [(points[i]["sigma"], points[i]["seed"], points[i]["mp"], points[i]["ei_scale"]) for i in idx]
        _, batch, metrics = _simulate(controller, t_end, scaling, cases, threads, arm=arm_option(options))
        for b, (i, m) in enumerate(zip(idx, metrics)):
            row = m.as_dict()
            row["peak_tip_deflection"] = float(np.max(m.peak_tip_deflection))
            row["peak_torque"] = float(np.max(m.peak_torque))
            if batch.diverged[b]:
                row["message"] = _why(batch, b)
            rows[i] = row
    return rows  # type: ignore[return-value]
