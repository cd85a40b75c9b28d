"""The ``flexctl`` command line: a thin layer that parses arguments and calls the library.

Commands: ``demo``, ``simulate``, ``modes``, ``fmu build``, ``sweep``, ``bench``.
A user error prints one line (``flexctl: error: ...``) and exits with status
2, without a traceback.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Callable, Sequence

__all__ = ["main", "build_parser"]


class UserError(Exception):
    """A mistake in the command line or its inputs: reported in one line."""


# --------------------------------------------------------------------- helpers
def _params_file(path: str | None):
    from .params import ArmParameters

    if path is None:
        return ArmParameters()
    try:
        text = Path(path).read_text()
    except OSError as exc:
        raise UserError(f"cannot read --params file {path!r}: {exc.strerror}") from None
    return ArmParameters.from_json(text)


def _floats(text: str) -> list[float]:
    try:
        return [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from None


def _ints(text: str) -> list[int]:
    try:
        values = [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated integers, got {text!r}") from None
    return values


def _seeds(text: str) -> list[int]:
    """``"10"`` means seeds 0..9; ``"0,3,7"`` lists them."""
    values = _ints(text)
    return list(range(values[0])) if len(values) == 1 and "," not in text else values


# -------------------------------------------------------------------- commands
def _cmd_modes(args: argparse.Namespace) -> int:
    from .modal import modal_analysis

    res = modal_analysis(_params_file(args.params), args.theta2, args.joints)
    print(f"Natural frequencies, joints {res.joints}, theta2 = {res.theta2:g} rad")
    print("| mode | frequency [Hz] | damping ratio |")
    print("|---|---|---|")
    for k, (f, z) in enumerate(zip(res.frequencies_hz, res.damping_ratios)):
        print(f"| {k + 1} | {f:.4f} | {z:.4f} |")
    if args.plot:
        out = Path(args.plot)
        out.parent.mkdir(parents=True, exist_ok=True)
        res.plot().savefig(out, dpi=120)
        print(f"mode shapes written to {out}")
    return 0


def _cmd_bench(args: argparse.Namespace) -> int:
    from .bench import format_table, run_suites

    rows = run_suites(args.suite, args.repeats, progress=lambda n: print(f"running suite {n} ...",
                                                                          file=sys.stderr, flush=True))
    print(format_table(rows))
    return 0


def _cmd_fmu_build(args: argparse.Namespace) -> int:
    from . import fmu

    path = fmu.build(args.output, params=_params_file(args.params), fmi_version=args.fmi_version)
    print(f"FMU written to {path}")
    return 0


def _cmd_simulate(args: argparse.Namespace) -> int:
    from .runner import simulate_case

    summary = simulate_case(args.controller, sigma=args.sigma, seed=args.seed, t_end=args.t_end,
                            out=args.out, scaling=args.scaling, mp=args.mp, ei_scale=args.ei_scale)
    for key, value in summary.items():
        print(f"{key}: {value}")
    return 0


def _cmd_sweep(args: argparse.Namespace) -> int:
    from .sweep import SweepGrid, sweep

    grid = SweepGrid(controllers=tuple(args.controllers), sigma=tuple(args.sigma), seeds=tuple(args.seeds),
                     mp=tuple(args.mp), ei_scale=tuple(args.ei_scale), t_end=args.t_end,
                     options={"scaling": args.scaling})
    out = Path(args.out)
    res = sweep(grid, out=out / "runs.jsonl", max_workers=args.workers, progress=not args.quiet)
    paths = res.write_summary(out)
    print(res.summary_markdown(["rms_position_error", "peak_tip_deflection", "precision"]))
    print(f"{res.ran} runs made, {res.skipped} found in {out / 'runs.jsonl'}; summary in {paths['md']}")
    return 0


def _cmd_demo(args: argparse.Namespace) -> int:
    from .runner import demo

    out = demo(args.out, quick=args.quick, progress=not args.quiet)
    print(f"figures, Table 1 and the plant FMU written to {out}")
    return 0


# ---------------------------------------------------------------------- parser
def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``flexctl`` command."""
    ap = argparse.ArgumentParser(prog="flexctl", description="Flexible two-link robot: models, controllers, "
                                 "FMU, sweeps and benchmarks.")
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("demo", help="run the paper comparison; write figures, Table 1 and the FMU")
    p.add_argument("--out", default="flexctl-out", help="output folder (default ./flexctl-out)")
    p.add_argument("--quick", action="store_true", help="small settings (2 seeds, 4 s) for a smoke test")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_demo)

    p = sub.add_parser("simulate", help="one closed-loop run; writes a CSV and a PNG")
    p.add_argument("--controller", choices=("sta", "nfsmc", "smc"), required=True)
    p.add_argument("--sigma", type=float, default=0.0, help="disturbance level (paper's axis)")
    p.add_argument("--seed", type=int, default=0, help="disturbance seed")
    p.add_argument("--t-end", type=float, default=10.0, help="simulated time [s]")
    p.add_argument("--scaling", choices=("acceleration", "torque"), default="acceleration",
                   help="what sigma measures (see docs/controllers.md)")
    p.add_argument("--mp", type=float, default=None, help="true payload mass [kg] (model mismatch)")
    p.add_argument("--ei-scale", type=float, default=1.0, help="true EI as a multiple of nominal")
    p.add_argument("--out", default="flexctl-out/simulate", help="output folder")
    p.set_defaults(func=_cmd_simulate)

    p = sub.add_parser("modes", help="natural frequencies and mode shapes at an elbow angle")
    p.add_argument("--theta2", type=float, default=0.0, help="elbow angle [rad]")
    p.add_argument("--joints", choices=("free", "locked"), default="free")
    p.add_argument("--params", help="ArmParameters as JSON")
    p.add_argument("--plot", help="write the mode shapes to this PNG")
    p.set_defaults(func=_cmd_modes)

    p = sub.add_parser("fmu", help="the plant as an FMU")
    fsub = p.add_subparsers(dest="fmu_command", required=True, metavar="SUBCOMMAND")
    b = fsub.add_parser("build", help="build a co-simulation FMU of the plant")
    b.add_argument("--fmi-version", type=int, choices=(2, 3), default=2)
    b.add_argument("--params", help="ArmParameters as JSON")
    b.add_argument("-o", "--output", required=True, help="the .fmu file to write")
    b.set_defaults(func=_cmd_fmu_build)

    p = sub.add_parser("sweep", help="Monte Carlo robustness sweep (resumable, parallel)")
    p.add_argument("--controllers", type=lambda s: [x for x in s.split(",") if x], default=["sta", "nfsmc"],
                   help="comma-separated: sta,nfsmc,smc")
    p.add_argument("--sigma", type=_floats, default=[0.0, 6.0, 20.0, 120.0, 180.0], help="e.g. 0,6,20")
    p.add_argument("--seeds", type=_seeds, default=list(range(10)), help="a count (10) or a list (0,3,7)")
    p.add_argument("--mp", type=_floats, default=[0.1], help="true payload masses [kg]")
    p.add_argument("--ei-scale", type=_floats, default=[1.0], help="true EI multiples, e.g. 0.8,1,1.2")
    p.add_argument("--t-end", type=float, default=10.0, help="simulated time per run [s]")
    p.add_argument("--scaling", choices=("acceleration", "torque"), default="acceleration")
    p.add_argument("--workers", type=int, default=None, help="local processes (default: all cores)")
    p.add_argument("--out", default="flexctl-out/sweep", help="output folder (runs.jsonl is resumed)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_sweep)

    p = sub.add_parser("bench", help="benchmark table: medians and ratios to the targets")
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--suite", action="append", help="only this suite (repeatable)")
    p.set_defaults(func=_cmd_bench)
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``flexctl`` command."""
    ap = build_parser()
    args = ap.parse_args(argv)
    handler: Callable[[argparse.Namespace], int] = args.func
    try:
        return handler(args)
    except (UserError, ValueError, FileNotFoundError) as exc:
        message = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        print(f"flexctl: error: {message}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("flexctl: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())

