"""The ``flexctl`` command line: a thin layer that parses arguments and calls the library.

Commands: ``demo``, ``simulate``, ``modes``, ``fmu build``, ``fmu build-controller``,
``fmu build-ssp``, ``sweep``, ``atlas``, ``bench``.

Every input is checked before any work starts: a user error prints one line
(``flexctl: error: ...``, naming the option and the value) on standard error
and exits with status 2, without a traceback and without writing anything.
A command that ends by building an FMU (``demo``, ``fmu build*``) checks for
the C compiler first.

Examples
--------
>>> import contextlib, io
>>> from flexctl.cli import main
>>> err = io.StringIO()
>>> with contextlib.redirect_stderr(err):
...     status = main(["simulate", "--controller", "sta", "--seed", "-1"])
>>> status, err.getvalue().splitlines()
(2, ["flexctl: error: argument --seed: must be an integer >= 0, got '-1' (see 'flexctl simulate --help')"])
"""

from __future__ import annotations

import argparse
import sys
from typing import Callable, Sequence

from .._deprecate import add_flag_alias

from .args import (HelpFormatter, Parser, UserError, add_arm_options, controller_list, gain_pair, seed_list,
                   typed)
from .commands import (atlas_controllers, atlas_plants, cmd_animate, cmd_atlas, cmd_bench, cmd_demo, cmd_fmu_build,
                       cmd_fmu_build_controller, cmd_fmu_build_ssp, cmd_modes, cmd_simulate, cmd_sweep, cmd_tune)

__all__ = ["main", "build_parser", "UserError"]


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``flexctl`` command.

    Examples
    --------
    >>> from flexctl.cli import build_parser
    >>> args = build_parser().parse_args(["simulate", "--controller", "nfsmc", "--sigma", "6"])
    >>> args.controller, args.sigma, args.t_end
    ('nfsmc', 6.0, 10.0)
    """
    from ..bench import available_suites
    from ..laws.registry import controller_keys

    def parser(sub, name: str, help: str, description: str | None = None) -> argparse.ArgumentParser:
        return sub.add_parser(name, help=help, description=description or help[0].upper() + help[1:] + ".",
                              formatter_class=HelpFormatter)

    ap = Parser(prog="flexctl", formatter_class=HelpFormatter,
                 description="Flexible two-link robot: models, controllers, FMU, sweeps and benchmarks. "
                 "A user error prints one line and exits with status 2.")
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = parser(sub, "demo", "run the paper comparison; write figures, tables, the FMU and index.md",
               "The paper's STA vs NF-SMC comparison (Figures 2-11, Table 1, the breaking sigma), the "
               "modal analysis, the plant FMU, the vibration study and the controller comparison over the "
               "untuned, tuned and torque-limited gain sets, with an index.md listing every file. Needs a C "
               "compiler (checked first).")
    p.add_argument("--out", default="flexctl-out", help="output folder")
    p.add_argument("--quick", action="store_true", help="small settings (2 seeds, 4.5 s) for a smoke test")
    p.add_argument("--update-docs", action="store_true",
                   help="also write the comparison tables into README.md and docs/ of this checkout")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_demo)

    p = parser(sub, "simulate", "one closed-loop run: trajectory CSV, metrics JSON, PNG",
               "One run of the paper's experiment; writes <ctrl>_sigma<S>_seed<N>.csv (trajectory), "
               ".json (metrics, see flexctl.metrics) and .png (plot) into --out.")
    p.add_argument("--controller", choices=controller_keys(), required=True, help="the controller")
    p.add_argument("--sigma", type=typed(">= 0"), default=0.0,
                   help="disturbance level on the paper's axis (see --scaling)")
    p.add_argument("--seed", type=typed(">= 0", integer=True), default=0, help="disturbance seed")
    p.add_argument("--t-end", type=typed("> 0"), default=10.0,
                   help="simulated time [s], > 4 (the move takes 3 s, precision is measured after 4 s)")
    p.add_argument("--scaling", choices=("acceleration", "torque"), default="acceleration",
                   help="what sigma measures: rad/s^2 (paper's axis) or N m (see docs/controllers.md)")
    p.add_argument("--mp", type=typed(">= 0"), default=None,
                   help="true payload mass [kg] (model mismatch); default: nominal 0.1")
    p.add_argument("--ei-scale", type=typed("> 0"), default=1.0, help="true EI as a multiple of nominal")
    add_arm_options(p, "the nominal arm as JSON, ArmParameters.to_json() format (default: the De Luca & "
                     "Siciliano arm); the true plant is it with --mp and --ei-scale")
    p.add_argument("--out", default="flexctl-out/simulate", help="output folder")
    p.set_defaults(func=cmd_simulate)

    p = parser(sub, "modes", "natural frequencies and mode shapes at an elbow angle")
    p.add_argument("--theta2", type=typed(), default=0.0, help="elbow angle theta[1] [rad]")
    p.add_argument("--joints", choices=("free", "locked"), default="free",
                   help="joints free (zero torque) or locked")
    add_arm_options(p)
    p.add_argument("--plot", help="write the mode shapes to this figure (.png, .pdf or .svg; .png is "
                   "added when there is no suffix)")
    p.set_defaults(func=cmd_modes)

    p = parser(sub, "fmu", "the plant as an FMU")
    fsub = p.add_subparsers(dest="fmu_command", required=True, metavar="SUBCOMMAND")
    b = parser(fsub, "build", "build a co-simulation FMU of the plant (needs a C compiler)")
    b.add_argument("--fmi-version", type=int, choices=(2, 3), default=2, help="FMI version")
    b.add_argument("--params", help="ArmParameters as JSON (default: the De Luca & Siciliano arm)")
    b.add_argument("-o", "--output", required=True, help="the .fmu file to write")
    b.set_defaults(func=cmd_fmu_build)
    for name, what in (("build-controller", "a sampled-data controller as a co-simulation FMU"),
                       ("build-ssp", "the closed loop (plant + controller FMUs) as an SSP package")):
        b = parser(fsub, name, f"build {what} (needs a C compiler)")
        b.add_argument("--controller", choices=controller_keys(), default="sta", help="the law")
        b.add_argument("--gain", type=gain_pair, action="append", metavar="NAME=VALUE[,VALUE]",
                       help="a gain of the law, for both joints or per joint (repeatable)")
        b.add_argument("--ts", type=typed("> 0"), default=1e-3, help="sample period [s]")
        if name == "build-controller":
            b.add_argument("--fmi-version", type=int, choices=(2, 3), default=2, help="FMI version")
            b.add_argument("--params", help="the controller's nominal ArmParameters as JSON (default arm)")
            b.add_argument("-o", "--output", required=True, help="the .fmu file to write")
            b.set_defaults(func=cmd_fmu_build_controller)
        else:
            b.add_argument("--params", help="the plant's ArmParameters as JSON, also the controller's nominal "
                           "model (default arm)")
            b.add_argument("--t-end", type=typed("> 0"), default=10.0, help="default experiment's stop time [s]")
            add_flag_alias(b, "--stop-time", "--t-end")
            b.add_argument("-o", "--output", required=True, help="the .ssp file to write")
            b.set_defaults(func=cmd_fmu_build_ssp)

    p = parser(sub, "sweep", "Monte Carlo robustness sweep (resumable, parallel)",
               "Monte Carlo robustness sweep over controller x sigma x seed x (mp, EI). Runs are appended "
               "to --out/runs.jsonl (a rerun resumes); summary.md, summary.csv and robustness.png are "
               "written at the end.")
    p.add_argument("--controllers", type=controller_list, default=["sta", "nfsmc"],
                   help=f"comma-separated, from {', '.join(controller_keys())}")
    p.add_argument("--sigma", type=typed(">= 0", many=True, unique=True), default=[0.0, 6.0, 20.0, 120.0, 180.0],
                   help="comma-separated disturbance levels (see --scaling)")
    p.add_argument("--seeds", type=seed_list, default=list(range(10)),
                   help="a count (10 means seeds 0..9) or a comma-separated list (0,3,7)")
    p.add_argument("--mp", type=typed(">= 0", many=True, unique=True), default=[0.1],
                   help="true payload masses [kg]")
    p.add_argument("--ei-scale", type=typed("> 0", many=True, unique=True), default=[1.0],
                   help="true EI multiples, e.g. 0.8,1,1.2")
    p.add_argument("--t-end", type=typed("> 0"), default=10.0, help="simulated time per run [s], > 4")
    p.add_argument("--scaling", choices=("acceleration", "torque"), default="acceleration",
                   help="what sigma measures: rad/s^2 (paper's axis) or N m")
    p.add_argument("--workers", type=typed(">= 1", integer=True), default=None,
                   help="local processes (default: all cores)")
    add_arm_options(p, "the nominal arm as JSON, ArmParameters.to_json() format (default: the De Luca & "
                     "Siciliano arm); the true plants are it with --mp and --ei-scale")
    p.add_argument("--out", default="flexctl-out/sweep", help="output folder (runs.jsonl in it is resumed)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_sweep)

    from ..studies.robustness.runs import CONTROLLERS as atlas_keys

    p = parser(sub, "atlas", "robustness atlas: controllers x plants of the uncertainty box x sigma x seeds",
               "Every controller (joint laws, shaped STA, composite SMC) on true plants of the uncertainty box "
               "(flexctl.robustness.DEFAULT_BOX: payload x [0.5, 1.5], EI of each link x [0.8, 1.2], hubs x "
               "[0.8, 1.2], friction x [0.5, 1.5] of a stated reference); the controller keeps its nominal model. "
               "Per run: divergence and who failed (controller, actuator, model), precision, residual tip "
               "vibration, peak torque. Runs are appended to --out/runs.jsonl (a rerun resumes); atlas.csv, "
               "summary.md and heat maps (payload x EI) are written at the end.")
    p.add_argument("--controller", type=atlas_controllers, default=None,
                   help=f"comma-separated from {', '.join(atlas_keys)}, or all (every "
                   "one that has the gain set; the others are named on standard error) (default: all; with "
                   "--quick: sta,pd,sta+zvd)")
    p.add_argument("--gain-set", default="tuned",
                   help="gain set of every controller: untuned, tuned, or robust once it exists "
                   "(the composite SMC: untuned only until its sets exist)")
    p.add_argument("--plants", type=atlas_plants, default=None,
                   help="grid (payload x EI of both links, 5 x 5; grid:N for N x N), sobol:N (N plants of the "
                   "whole box) or corners (its 32 corners) (default: grid; with --quick: grid:3)")
    p.add_argument("--sigma", type=typed(">= 0", many=True), default=None,
                   help="comma-separated disturbance levels [rad/s^2] (default: 0)")
    p.add_argument("--seeds", type=seed_list, default=None,
                   help="a count (5 means seeds 0..4) or a comma-separated list (default: 1)")
    p.add_argument("--sensors", choices=("ideal", "encoder", "noisy"), default="ideal",
                   help="what the controller measures: the true state; a 2^16-count encoder; the encoder, "
                   "noisy deflections (2 mm on the tip) and rates, and the torque one sample late")
    p.add_argument("--t-end", type=typed("> 0"), default=10.0,
                   help="simulated time per run [s] (>= 7; >= 8.79 with a shaped STA)")
    p.add_argument("--workers", type=typed(">= 1", integer=True), default=None,
                   help="local processes, one engine thread each (default: one per core; 1 runs in this "
                        "process on the engine's threads)")
    add_arm_options(p, "the controllers' nominal arm as JSON, ArmParameters.to_json() format (default: the De "
                     "Luca & Siciliano arm); --plants is its box (flexctl.robustness.box.default_box)")
    p.add_argument("--out", default="flexctl-out/atlas", help="output folder (runs.jsonl in it is resumed)")
    p.add_argument("--quick", action="store_true", help="a small atlas (sta, pd, sta+zvd on 3 x 3 plants, "
                   "sigma 0, one seed) unless the options say otherwise")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_atlas)

    p = parser(sub, "bench", "benchmark table: medians beside their targets")
    p.add_argument("--repeats", type=typed(">= 1", integer=True), default=5,
                   help="timing repeats per benchmark (the median is reported)")
    p.add_argument("--suite", action="append", choices=available_suites(),
                   help="run only this suite (repeatable; default: all)")
    p.set_defaults(func=cmd_bench)

    p = parser(sub, "tune", "tune controllers under one protocol (max breaking sigma s.t. precision, torque)",
               "Tune every controller under the same objective (see flexctl.tune): maximise the sigma at "
               "which half the seeds diverge, subject to sigma = 0 precision <= 1e-3 rad and no torque-limit "
               "sample on the nominal move, inside sampled-data gain bounds. Seeded Sobol search; "
               "resumable through --out/tune_<controller>.jsonl.")
    p.add_argument("--controller", choices=(*controller_keys(), "all"), default="all",
                   help="what to tune (all: every registered controller)")
    p.add_argument("--objective", choices=("sigma", "robust"), default="sigma",
                   help="sigma: breaking sigma on the nominal plant; robust: breaking sigma at the worst plant "
                        "of the uncertainty box, constrained on every sampled plant (flexctl.tune_robust)")
    p.add_argument("--candidates", type=typed(">= 1", integer=True), default=64, help="Sobol points, stage 1")
    p.add_argument("--refine", type=typed(">= 0", integer=True), default=32, help="Sobol points, refinement")
    p.add_argument("--seeds", type=typed(">= 1", integer=True), default=None,
                   help="seeds per sigma (default 10; 5 per corner with --objective robust)")
    p.add_argument("--t-end", type=typed("> 4"), default=10.0, help="simulated time per run [s]")
    p.add_argument("--seed", type=typed(">= 0", integer=True), default=0, help="seed of the Sobol scrambling")
    p.add_argument("--workers", type=typed(">= 1", integer=True), default=None,
                   help="local processes (default: all cores)")
    p.add_argument("--out", default="flexctl-out/tune", help="output folder (resumed)")
    p.add_argument("--write-gain-sets", default=None, metavar="FILE",
                   help="also write the gain-sets JSON with provenance (the tuned or robust set, by --objective)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_tune)

    p = parser(sub, "animate", "animate a run saved by 'flexctl simulate' as a GIF (links from their mode shapes)")
    p.add_argument("run", metavar="RUN", help="the .npz written by 'flexctl simulate', or its folder")
    p.add_argument("--out", default=None, help="GIF to write (default: next to RUN, same name)")
    p.add_argument("--fps", type=typed("> 0"), default=10.0,
                   help="frames per second (one per 1/fps s of the run), at most 50")
    p.add_argument("--scale", type=typed(">= 1"), default=3.0, help="magnification of the drawn deflections")
    p.set_defaults(func=cmd_animate)
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``flexctl`` command; returns the exit status.

    Examples
    --------
    >>> import contextlib, io
    >>> from flexctl.cli import main
    >>> err = io.StringIO()
    >>> with contextlib.redirect_stderr(err):
    ...     status = main(["bench", "--repeats", "0"])
    >>> status, len(err.getvalue().splitlines())
    (2, 1)
    """
    ap = build_parser()
    try:
        args = ap.parse_args(argv)
    except SystemExit as exc:      # --help (0) or a usage error (2, already printed)
        return int(exc.code or 0)
    handler: Callable[[argparse.Namespace], int] = args.func
    args.argv = list(sys.argv[1:] if argv is None else argv)      # for a resume hint
    from ..native.toolchain import BuildError

    try:
        return handler(args)
    except (UserError, ValueError, OSError, BuildError) as exc:
        text = str(exc).strip()
        message = text.splitlines()[0] if text else type(exc).__name__
        print(f"flexctl: error: {message}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("flexctl: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
