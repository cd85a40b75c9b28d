"""The commands of the ``flexctl`` command line: each checks its inputs, then calls the library."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Sequence

from .args import (FIGURE_SUFFIXES, UserError, arm_options, check_arm_runs, check_engine, gain_dict, key_list, output_dir,
                   output_file, params_file, require_compiler_for)

__all__ = ["cmd_animate", "cmd_atlas", "cmd_bench", "cmd_demo", "cmd_fmu_build", "cmd_fmu_build_controller",
           "cmd_fmu_build_ssp", "cmd_modes", "cmd_simulate", "cmd_sweep", "cmd_tune"]

def cmd_modes(args: argparse.Namespace) -> int:
    from ..analysis.modal import modal_analysis
    from ..model.params import ArmParameters

    params = arm_options(args) or ArmParameters()
    out = None
    if args.plot:
        plot = args.plot if Path(args.plot).suffix else args.plot + ".png"
        out = output_file(plot, "--plot", FIGURE_SUFFIXES)
    res = modal_analysis(params, args.theta2, args.joints)
    print(f"Natural frequencies, joints {res.joints}, theta[1] = {res.theta2:g} rad")
    print("| mode | frequency [Hz] | damping ratio |")
    print("|---|---|---|")
    for k, (f, z) in enumerate(zip(res.frequencies_hz, res.damping_ratios)):
        print(f"| {k} | {f:.4f} | {z:.4f} |")
    if out is not None:
        import matplotlib.pyplot as plt

        out.parent.mkdir(parents=True, exist_ok=True)
        fig = res.plot()
        fig.savefig(out, dpi=120)
        plt.close(fig)
        print(f"mode shapes written to {out}")
    return 0


def cmd_bench(args: argparse.Namespace) -> int:
    from ..bench import available_suites, format_table, run_suites

    if "fmu" in (args.suite or available_suites()):
        require_compiler_for("bench --suite fmu")
    rows = run_suites(args.suite, args.repeats, progress=lambda n: print(f"running suite {n} ...",
                                                                          file=sys.stderr, flush=True))
    print(format_table(rows))
    return 0


def cmd_fmu_build(args: argparse.Namespace) -> int:
    from ..fmi.plant import build

    out = output_file(args.output, "-o/--output", (".fmu",))
    params = params_file(args.params)
    require_compiler_for("fmu build")
    path = build(out, params=params, fmi_version=args.fmi_version)
    print(f"FMU written to {path}")
    return 0


def cmd_fmu_build_controller(args: argparse.Namespace) -> int:
    from ..fmi.controller import build_controller

    out = output_file(args.output, "-o/--output", (".fmu",))
    nominal = params_file(args.params)
    gains = gain_dict(args.gain)
    require_compiler_for("fmu build-controller")
    path = build_controller(out, args.controller, gains=gains, nominal=nominal,
                            fmi_version=args.fmi_version, Ts=args.ts)
    print(f"FMU written to {path}")
    return 0


def cmd_fmu_build_ssp(args: argparse.Namespace) -> int:
    from ..fmi.ssp import build_ssp

    out = output_file(args.output, "-o/--output", (".ssp",))
    params = params_file(args.params)
    gains = gain_dict(args.gain)
    if args.t_end < args.ts:
        raise UserError(f"--t-end {args.t_end!r} is shorter than one step --ts {args.ts!r} "
                        "(t_end must be >= Ts)")
    require_compiler_for("fmu build-ssp")
    path = build_ssp(out, args.controller, gains=gains, params=params, Ts=args.ts, t_end=args.t_end)
    print(f"SSP written to {path}")
    return 0


_CASE_OPTIONS = {"controller": "--controller", "sigma": "--sigma", "seed": "--seed", "t_end": "--t-end",
                 "scaling": "--scaling", "mp": "--mp", "ei_scale": "--ei-scale"}


def cmd_simulate(args: argparse.Namespace) -> int:
    from ..studies.cases import check_case, simulate_case

    check_case(args.controller, args.sigma, args.seed, args.t_end, args.scaling, args.mp, args.ei_scale,
               names=_CASE_OPTIONS)
    arm = arm_options(args)
    check_arm_runs([args.controller], arm, args.t_end, args.scaling)
    output_dir(args.out, "--out")
    summary = simulate_case(args.controller, sigma=args.sigma, seed=args.seed, t_end=args.t_end,
                            out=args.out, scaling=args.scaling, mp=args.mp, ei_scale=args.ei_scale,
                            **({} if arm is None else {"arm": arm}))
    for key, value in summary.items():
        undefined = isinstance(value, float) and not math.isfinite(value) and summary["status"] != "ok"
        print(f"{key}: {'n/a (the run diverged)' if undefined else value}")
    return 0


def cmd_sweep(args: argparse.Namespace) -> int:
    from ..studies.cases import check_case
    from ..studies.sweep import SweepGrid, sweep

    for c in args.controllers:
        for mp in args.mp:
            for ei in args.ei_scale:
                check_case(c, 0.0, 0, args.t_end, args.scaling, mp, ei, names=_CASE_OPTIONS)
    arm = arm_options(args)
    check_arm_runs(args.controllers, arm, args.t_end, args.scaling)
    out = output_dir(args.out, "--out")
    runs = out / "runs.jsonl"
    if runs.exists() and not runs.is_file():
        raise UserError(f"--out {args.out!r}: {str(runs)!r} is not a file")
    grid = SweepGrid(controllers=tuple(args.controllers), sigma=tuple(args.sigma), seeds=tuple(args.seeds),
                     mp=tuple(args.mp), ei_scale=tuple(args.ei_scale), t_end=args.t_end,
                     options={"scaling": args.scaling, **({} if arm is None else {"arm": arm.to_dict()})})
    try:
        res = sweep(grid, out=runs, workers=args.workers, progress=not args.quiet)
    except KeyboardInterrupt:
        from ..studies.sweep import read_rows

        wanted = {p["key"] for p in grid.points()}
        saved = sum(1 for r in read_rows(runs) if r.get("key") in wanted) if runs.is_file() else 0
        print(f"\nflexctl: interrupted; {saved} of {len(wanted)} runs are saved in {runs}. "
              f"Resume (only the missing runs are made) with:\n  {_resume_command(args)}", file=sys.stderr)
        return 130
    paths = res.write_summary(out)
    print(res.summary_markdown(["rms_position_error", "peak_tip_deflection", "precision"]))
    print(f"{res.ran} runs made, {res.skipped} found in {runs}; summary in {paths['md']}")
    return 0


# ---------------------------------------------------------------- atlas command
#: ``atlas`` without and with ``--quick`` (the demo's quick atlas): what it runs unless told otherwise.
_ATLAS_DEFAULTS = {"controller": "all", "plants": "grid", "sigma": [0.0], "seeds": [0]}
_ATLAS_QUICK = {"controller": ["sta", "pd", "sta+zvd"], "plants": "grid:3", "sigma": [0.0], "seeds": [0]}


def atlas_controllers(text: str) -> list[str]:
    from ..studies.robustness.runs import CONTROLLERS

    if text.strip() == "all":
        return "all"
    return key_list(text, list(CONTROLLERS), ", or all")


def atlas_plants(text: str) -> str:
    """``grid`` (5 x 5), ``grid:N``, ``sobol:N`` or ``corners``; checked here, built by `_plants_of`."""
    kind, _, n = text.partition(":")
    if kind == "corners" and not n:
        return text
    if kind == "grid" and not n or kind in ("grid", "sobol") and n.isdigit() and int(n) >= (kind == "grid") + 1:
        return text
    raise argparse.ArgumentTypeError(f"expected grid, grid:N (N >= 2), sobol:N (N >= 1) or corners, got {text!r}")


def _plants_of(spec: str, nominal=None):
    from ..studies.robustness import default_plants
    from ..studies.robustness.box import default_box

    box = default_box(nominal)
    kind, _, n = spec.partition(":")
    if kind == "corners":
        return box.corners()
    if kind == "sobol":
        return box.sobol(int(n))
    if nominal is None:
        return default_plants(int(n) if n else 5)
    return box.grid(int(n) if n else 5, fields=["payload", "EI"])


def _check_atlas_arm(controllers: Sequence[str], gain_set: str, arm) -> None:
    """Refuse, before any run, an arm the atlas's controllers cannot drive, naming the arm's options."""
    if arm is None:
        return
    check_engine(arm)
    if arm.n_links == 2:
        return
    import numpy as np

    from ..signals.reference import disturbance
    from ..studies.robustness.runs import make_controller

    for c in controllers:
        try:
            make_controller(c, gain_set, arm)
            d = disturbance(np.arange(0.0, 2e-3, 1e-3), 0.0, seed=0, Tw=1e-3, scaling="acceleration", nominal=arm)
            if np.shape(d)[0] != arm.n_links:
                raise ValueError(f"the disturbance has {np.shape(d)[0]} joints")
        except (ValueError, IndexError, TypeError) as exc:
            raise UserError(f"--links/--params: controller {c!r} cannot run a {arm.n_links}-link arm in this "
                            f"build ({type(exc).__name__}: {exc})") from None


def _atlas_workers(workers: int | None) -> int | None:
    """``--workers``: one process per core by default (measured 1.6x the in-process threads on 2 cores:
    the metrics run in parallel too); 1 runs in this process."""
    if workers is None:
        from ..native.engine import default_threads

        workers = default_threads()
    return None if workers == 1 else workers


def cmd_atlas(args: argparse.Namespace) -> int:
    from ..studies.robustness.runs import atlas, available, check_atlas

    given = {k: getattr(args, k) for k in _ATLAS_QUICK}
    opts = {k: (v if v is not None else (_ATLAS_QUICK[k] if args.quick else _ATLAS_DEFAULTS[k]))
            for k, v in given.items()}
    if opts["controller"] == "all":             # every controller that has the gain set; say who is left out
        opts["controller"], missing = available(args.gain_set)
        if not opts["controller"]:
            raise UserError(f"--gain-set {args.gain_set!r}: no controller has it ({next(iter(missing.values()))})")
        for key, why in missing.items():
            print(f"flexctl: note: --controller all leaves out {key}: {why}", file=sys.stderr)
    names = {"controllers": "--controller", "sigmas": "--sigma", "seeds": "--seeds", "t_end": "--t-end",
             "sensors": "--sensors"}
    try:
        controllers, sigmas, seeds, _ = check_atlas(opts["controller"], args.gain_set, opts["sigma"], opts["seeds"],
                                                    None if args.sensors == "ideal" else args.sensors, args.t_end)
    except ValueError as exc:
        text = str(exc)
        for k, v in names.items():
            if text.startswith(k + " "):
                text = v + text[len(k):]
        raise UserError(f"--gain-set {args.gain_set!r}: {text}" if "gain set" in text else text) from None
    arm = arm_options(args)
    _check_atlas_arm(controllers, args.gain_set, arm)
    out = output_dir(args.out, "--out")
    runs = out / "runs.jsonl"
    if runs.exists() and not runs.is_file():
        raise UserError(f"--out {args.out!r}: {str(runs)!r} is not a file")
    plants = _plants_of(opts["plants"], arm)
    try:
        res = atlas(controllers, args.gain_set, plants=plants, sigmas=sigmas, seeds=seeds, sensors=args.sensors,
                    t_end=args.t_end, out=runs, workers=_atlas_workers(args.workers), progress=not args.quiet,
                    **({} if arm is None else {"nominal": arm}))
    except KeyboardInterrupt:
        from ..studies.sweep import read_rows

        print(f"\nflexctl: interrupted; {len(read_rows(runs))} finished runs are kept in {runs}. "
              f"Resume with: {_resume_command(args)}", file=sys.stderr)
        return 130
    paths = res.write(out)
    print(res.table())
    print(f"{res.ran} runs made, {res.skipped} found in {runs}; every row in {paths['csv']}, summary in "
          f"{paths['summary']}, heat maps in {', '.join(str(p) for k, p in paths.items() if k.startswith('heat'))}")
    return 0


def _resume_command(args: argparse.Namespace) -> str:
    """The command line that was run (``args.argv``, set by `main`): rerun as is, it resumes from its --out."""
    import shlex

    return shlex.join(["flexctl", *args.argv])


def cmd_demo(args: argparse.Namespace) -> int:
    from ..studies.runner import demo

    output_dir(args.out, "--out")
    require_compiler_for("demo")
    if args.update_docs and not (Path("docs").is_dir() and Path("README.md").is_file()):
        raise UserError("--update-docs rewrites README.md and docs/*.md: run it from the root of a flexctl checkout")
    if args.update_docs and args.quick:
        raise UserError("--update-docs needs the full demo (the docs hold the full tables), not --quick")
    out = demo(args.out, quick=args.quick, progress=not args.quiet)
    print(f"figures, tables, the plant FMU and an index (index.md) written to {out}")
    if args.update_docs:
        from ..studies.comparison import update_docs

        changed = update_docs(Path("."), out / "comparison")
        print("generated tables updated in: " + (", ".join(str(p) for p in changed) or "nothing (already current)"))
    return 0


def cmd_tune(args: argparse.Namespace) -> int:
    from ..laws.registry import controller_keys
    from ..studies.tune import tune, write_gain_sets

    if args.objective == "robust" and args.t_end <= 6.0:
        raise UserError(f"--t-end must be > 6 s with --objective robust (precision is taken over t >= 6 s), "
                        f"got {args.t_end:g}")
    names = list(controller_keys()) if args.controller == "all" else [args.controller]
    out = output_dir(args.out, "--out")
    target = output_file(args.write_gain_sets, "--write-gain-sets", (".json",)) if args.write_gain_sets else None
    command = "flexctl " + " ".join(sys.argv[1:]) if sys.argv and sys.argv[0].endswith(("flexctl", "__main__.py")) else None
    results = []
    for name in names:
        tag = "" if args.objective == "sigma" else "_robust"
        r = tune(name, candidates=args.candidates, refine=args.refine, seeds=args.seeds, t_end=args.t_end,
                 seed=args.seed, out=out / f"tune_{name}{tag}.jsonl", workers=args.workers,
                 progress=not args.quiet, command=command, objective=args.objective)
        (out / f"tuned_{name}{tag}.json").write_text(json.dumps(r.gain_set(), indent=2) + "\n")
        results.append(r)
        where = "" if args.objective == "sigma" else " at the worst box corner"
        status = "" if r.best.feasible else f" -- INFEASIBLE: {r.best.why}"
        print(f"{name}: breaking sigma{where} {r.untuned.breaking_sigma:g} -> {r.best.breaking_sigma:g} rad/s^2, "
              f"sigma=0 precision {r.best.precision:.2e} rad, gains {r.best.gains} ({r.runs} runs){status}")
    if target is not None:
        write_gain_sets(results, target)
        print(f"tuned gain sets written to {target}")
    return 0


def cmd_animate(args: argparse.Namespace) -> int:
    from ..studies.animate import animate_result

    run = Path(args.run)
    if not run.exists():
        raise UserError(f"RUN {args.run!r} does not exist")
    if run.is_file() and run.suffix.lower() != ".npz":
        raise UserError(f"RUN must be a .npz written by 'flexctl simulate' (or its folder), got {args.run!r}")
    if run.is_dir() and not any(run.glob("*.npz")):
        raise UserError(f"RUN {args.run!r} is a folder without a saved run (.npz)")
    out = output_file(args.out, "--out", (".gif",)) if args.out else None
    try:
        gif, frames = animate_result(run, out, fps=args.fps, scale=args.scale)
    except ValueError as exc:
        raise UserError(str(exc)) from None
    print(f"{frames} frames written to {gif}")
    return 0


# ---------------------------------------------------------------------- parser