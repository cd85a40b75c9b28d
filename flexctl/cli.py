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
import json
import math
import os
import sys
from pathlib import Path
from typing import Callable, NoReturn, Sequence

from ._deprecate import add_flag_alias

__all__ = ["main", "build_parser", "UserError"]

#: Figure formats accepted by ``modes --plot``.
_FIGURE_SUFFIXES = (".png", ".pdf", ".svg")


class UserError(Exception):
    """A mistake in the command line or its inputs: reported in one line, status 2."""


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line on standard error, status 2."""

    def error(self, message: str) -> NoReturn:  # noqa: D401 - argparse API
        first = message.splitlines()[0] if message else "bad command line"
        self.exit(2, f"flexctl: error: {first} (see '{self.prog} --help')\n")


class _Help(argparse.ArgumentDefaultsHelpFormatter):
    """Shows defaults, but not the ``(default: None)`` of options without one."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if action.default in (None, False, argparse.SUPPRESS) or "default" in text:
            return text
        return super()._get_help_string(action)


# ------------------------------------------------------------- value checkers
def _number(text: str, rule: str = "", integer: bool = False) -> float | int:
    """Parse one number and check ``rule`` (``""`` or ``"<op> <bound>"``: ``">= 0"``, ``"> 4"``, ...);
    for argparse types."""
    kind = "an integer" if integer else "a finite number"
    try:
        value: float | int = int(text) if integer else float(text)
    except (TypeError, ValueError):
        raise argparse.ArgumentTypeError(f"must be {kind}{' ' + rule if rule else ''}, got {text!r}") from None
    op, _, bound = rule.partition(" ")
    compare = {"": lambda a, b: True, ">=": lambda a, b: a >= b, ">": lambda a, b: a > b}[op]
    ok = math.isfinite(value) and compare(value, float(bound) if bound else 0.0)
    if not ok:
        raise argparse.ArgumentTypeError(f"must be {kind}{' ' + rule if rule else ''}, got {text!r}")
    return value


def _type(rule: str = "", integer: bool = False, many: bool = False, unique: bool = False) -> Callable[[str], object]:
    """An argparse ``type``: one checked number, or (``many``) a comma-separated list of them (``unique``:
    without repeats, which would run and count one grid point twice)."""

    def parse(text: str):
        if not many:
            return _number(text, rule, integer)
        items = [x.strip() for x in text.split(",")]
        if not text.strip() or any(not x for x in items):
            raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}")
        try:
            values = [_number(x, rule, integer) for x in items]
        except argparse.ArgumentTypeError as exc:
            raise argparse.ArgumentTypeError(f"expected comma-separated numbers; {exc} in {text!r}") from None
        if unique and len({f"{v:g}" for v in values}) != len(values):
            raise argparse.ArgumentTypeError(f"values must not repeat, got {text!r}")
        return values

    parse.__name__ = "integer" if integer else "number"
    return parse


def _seeds(text: str) -> list[int]:
    """``"10"`` means seeds 0..9; ``"0,3,7"`` lists them."""
    if "," not in text:
        return list(range(int(_number(text, ">= 1", integer=True))))
    values = _type(">= 0", integer=True, many=True)(text)
    if len(set(values)) != len(values):
        raise argparse.ArgumentTypeError(f"seeds must not repeat, got {text!r}")
    return values


def _key_list(text: str, known: Sequence[str], also: str = "") -> list[str]:
    """Comma-separated controller keys of `known`, each at most once (``also``: a named extra choice)."""
    names = [x.strip() for x in text.split(",")]
    bad = [n for n in names if n not in known]
    if not text.strip() or bad:
        raise argparse.ArgumentTypeError(f"unknown controller {(bad or [text])[0]!r} "
                                         f"(choose from {', '.join(known)}{also})")
    if len(set(names)) != len(names):
        raise argparse.ArgumentTypeError(f"controllers must not repeat, got {text!r}")
    return names


def _controllers(text: str) -> list[str]:
    from .laws.registry import controller_keys

    return _key_list(text, controller_keys())


# ------------------------------------------------------------- path checkers
def _nearest_existing(p: Path) -> Path:
    p = p.absolute()
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def _out_dir(path: str | os.PathLike, option: str) -> Path:
    """Check that folder `path` exists or can be created; nothing is created here."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise UserError(f"{option} {str(path)!r} is a file, not a folder")
    base = _nearest_existing(p)
    if not base.is_dir():
        raise UserError(f"{option} {str(path)!r}: {str(base)!r} is a file, not a folder")
    if not os.access(base, os.W_OK | os.X_OK):
        raise UserError(f"{option} {str(path)!r}: {str(base)!r} is not writable")
    return p


def _out_file(path: str, option: str, suffixes: Sequence[str]) -> Path:
    """Check that file `path` (with one of `suffixes`) can be written; nothing is created here."""
    p = Path(path)
    if p.suffix.lower() not in suffixes:
        raise UserError(f"{option} must end in {' or '.join(suffixes)}, got {path!r}")
    if p.is_dir():
        raise UserError(f"{option} {path!r} is a folder, not a file")
    base = _nearest_existing(p.parent)
    if not base.is_dir():
        raise UserError(f"{option} {path!r}: {str(base)!r} is a file, not a folder")
    if not os.access(base, os.W_OK | os.X_OK):
        raise UserError(f"{option} {path!r}: {str(base)!r} is not writable")
    return p


def _params_file(path: str | None):
    from .model.params import ArmParameters

    if path is None:
        return ArmParameters()
    try:
        text = Path(path).read_text()
    except OSError as exc:
        raise UserError(f"cannot read --params file {path!r}: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise UserError(f"--params file {path!r} is not a text (JSON) file") from None
    try:
        return ArmParameters.from_json(text)
    except ValueError as exc:
        raise UserError(f"--params file {path!r}: {exc}") from None


def _add_arm_options(p: argparse.ArgumentParser, params_help: str | None = None) -> None:
    """``--links``, ``--params`` and ``--model``: the (nominal) arm of a command."""
    p.add_argument("--links", type=_type(">= 1", integer=True), default=None, metavar="N",
                   help="a uniform arm of N paper links (exact model unless --model says otherwise)")
    p.add_argument("--params", metavar="FILE.json",
                   help=params_help or "ArmParameters as JSON, ArmParameters.to_json() format "
                   "(default: the De Luca & Siciliano arm)")
    p.add_argument("--model", choices=("exact", "first_order"), default=None,
                   help="kinetic energy: exact assumed modes (any links) or the paper's first-order "
                   "closed form (2 links); default: that of the arm")


def _arm_options(args: argparse.Namespace):
    """The arm of ``--links``/``--params``/``--model``; None when none is given (the default arm, as before)."""
    from .model.params import MAX_LINKS, ArmParameters

    links, path, model = getattr(args, "links", None), getattr(args, "params", None), getattr(args, "model", None)
    if links is None and path is None and model is None:
        return None
    if links is not None and path is not None:
        raise UserError(f"--links {links} and --params {path!r}: give one (the JSON file sets its links)")
    if links is not None:
        if links > MAX_LINKS:
            raise UserError(f"--links must be from 1 to {MAX_LINKS}, got {links}")
        try:
            return ArmParameters.uniform(links, model=model or "exact")
        except ValueError as exc:
            raise UserError(f"--model {model} with --links {links}: {exc}") from None
    arm = _params_file(path)
    if model is not None and model != arm.model:
        try:
            arm = arm.replace(model=model)
        except ValueError as exc:
            raise UserError(f"--model {model}: {exc}") from None
    return arm


def _check_arm_runs(controllers: Sequence[str], arm, t_end: float, scaling: str) -> None:
    """Refuse, before any run, an arm the controllers cannot drive, naming the arm's options."""
    if arm is None:
        return
    _check_engine(arm)
    from .studies.paper import PaperSetup
    from .studies.cases import check_arm

    for c in controllers:
        try:
            check_arm(c, arm, PaperSetup(t_end=max(t_end, 4.5), scaling=scaling))
        except ValueError as exc:
            raise UserError(f"--links/--params: {str(exc).removeprefix('arm: ')}") from None


def _require_compiler(command: str) -> None:
    from .native.toolchain import BuildError, require_compiler

    try:
        require_compiler()
    except BuildError as exc:
        raise UserError(f"{command} builds an FMU and needs a C compiler: {exc}".replace("flexctl.fmu: ", "")
                        ) from None


# -------------------------------------------------------------------- commands
def _cmd_modes(args: argparse.Namespace) -> int:
    from .analysis.modal import modal_analysis
    from .model.params import ArmParameters

    params = _arm_options(args) or ArmParameters()
    out = None
    if args.plot:
        plot = args.plot if Path(args.plot).suffix else args.plot + ".png"
        out = _out_file(plot, "--plot", _FIGURE_SUFFIXES)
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


def _cmd_bench(args: argparse.Namespace) -> int:
    from .bench import available_suites, format_table, run_suites

    if "fmu" in (args.suite or available_suites()):
        _require_compiler("bench --suite fmu")
    rows = run_suites(args.suite, args.repeats, progress=lambda n: print(f"running suite {n} ...",
                                                                          file=sys.stderr, flush=True))
    print(format_table(rows))
    return 0


def _cmd_fmu_build(args: argparse.Namespace) -> int:
    from .fmi.plant import build

    out = _out_file(args.output, "-o/--output", (".fmu",))
    params = _params_file(args.params)
    _require_compiler("fmu build")
    path = build(out, params=params, fmi_version=args.fmi_version)
    print(f"FMU written to {path}")
    return 0


def _gain(text: str) -> tuple[str, float | list[float]]:
    """``--gain NAME=VALUE`` or ``NAME=VALUE0,VALUE1`` (per joint)."""
    name, sep, value = text.partition("=")
    if not sep or not name.strip():
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE or NAME=VALUE0,VALUE1, got {text!r}")
    values = _type(many=True)(value)
    if len(values) > 2:
        raise argparse.ArgumentTypeError(f"a gain has one value or two (per joint), got {text!r}")
    return name.strip(), values[0] if len(values) == 1 else values


def _gains(pairs: list[tuple[str, object]] | None) -> dict[str, object]:
    """The ``--gain`` options as a dict; a gain given twice is refused (which one was meant?)."""
    gains: dict[str, object] = {}
    for name, value in pairs or []:
        if name in gains:
            raise UserError(f"--gain {name} is given twice ({gains[name]!r} and {value!r})")
        gains[name] = value
    return gains


def _cmd_fmu_build_controller(args: argparse.Namespace) -> int:
    from .fmi.controller import build_controller

    out = _out_file(args.output, "-o/--output", (".fmu",))
    nominal = _params_file(args.params)
    gains = _gains(args.gain)
    _require_compiler("fmu build-controller")
    path = build_controller(out, args.controller, gains=gains, nominal=nominal,
                            fmi_version=args.fmi_version, Ts=args.ts)
    print(f"FMU written to {path}")
    return 0


def _cmd_fmu_build_ssp(args: argparse.Namespace) -> int:
    from .fmi.ssp import build_ssp

    out = _out_file(args.output, "-o/--output", (".ssp",))
    params = _params_file(args.params)
    gains = _gains(args.gain)
    if args.t_end < args.ts:
        raise UserError(f"--t-end {args.t_end!r} is shorter than one step --ts {args.ts!r} "
                        "(t_end must be >= Ts)")
    _require_compiler("fmu build-ssp")
    path = build_ssp(out, args.controller, gains=gains, params=params, Ts=args.ts, t_end=args.t_end)
    print(f"SSP written to {path}")
    return 0


_CASE_OPTIONS = {"controller": "--controller", "sigma": "--sigma", "seed": "--seed", "t_end": "--t-end",
                 "scaling": "--scaling", "mp": "--mp", "ei_scale": "--ei-scale"}


def _cmd_simulate(args: argparse.Namespace) -> int:
    from .studies.cases import check_case, simulate_case

    check_case(args.controller, args.sigma, args.seed, args.t_end, args.scaling, args.mp, args.ei_scale,
               names=_CASE_OPTIONS)
    arm = _arm_options(args)
    _check_arm_runs([args.controller], arm, args.t_end, args.scaling)
    _out_dir(args.out, "--out")
    summary = simulate_case(args.controller, sigma=args.sigma, seed=args.seed, t_end=args.t_end,
                            out=args.out, scaling=args.scaling, mp=args.mp, ei_scale=args.ei_scale,
                            **({} if arm is None else {"arm": arm}))
    for key, value in summary.items():
        undefined = isinstance(value, float) and not math.isfinite(value) and summary["status"] != "ok"
        print(f"{key}: {'n/a (the run diverged)' if undefined else value}")
    return 0


def _cmd_sweep(args: argparse.Namespace) -> int:
    from .studies.cases import check_case
    from .studies.sweep import SweepGrid, sweep

    for c in args.controllers:
        for mp in args.mp:
            for ei in args.ei_scale:
                check_case(c, 0.0, 0, args.t_end, args.scaling, mp, ei, names=_CASE_OPTIONS)
    arm = _arm_options(args)
    _check_arm_runs(args.controllers, arm, args.t_end, args.scaling)
    out = _out_dir(args.out, "--out")
    runs = out / "runs.jsonl"
    if runs.exists() and not runs.is_file():
        raise UserError(f"--out {args.out!r}: {str(runs)!r} is not a file")
    grid = SweepGrid(controllers=tuple(args.controllers), sigma=tuple(args.sigma), seeds=tuple(args.seeds),
                     mp=tuple(args.mp), ei_scale=tuple(args.ei_scale), t_end=args.t_end,
                     options={"scaling": args.scaling, **({} if arm is None else {"arm": arm.to_dict()})})
    try:
        res = sweep(grid, out=runs, workers=args.workers, progress=not args.quiet)
    except KeyboardInterrupt:
        from .studies.sweep import read_rows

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


def _atlas_controllers(text: str) -> list[str]:
    from .studies.robustness.runs import CONTROLLERS

    if text.strip() == "all":
        return "all"
    return _key_list(text, list(CONTROLLERS), ", or all")


def _atlas_plants(text: str) -> str:
    """``grid`` (5 x 5), ``grid:N``, ``sobol:N`` or ``corners``; checked here, built by `_plants_of`."""
    kind, _, n = text.partition(":")
    if kind == "corners" and not n:
        return text
    if kind == "grid" and not n or kind in ("grid", "sobol") and n.isdigit() and int(n) >= (kind == "grid") + 1:
        return text
    raise argparse.ArgumentTypeError(f"expected grid, grid:N (N >= 2), sobol:N (N >= 1) or corners, got {text!r}")


def _plants_of(spec: str, nominal=None):
    from .studies.robustness import default_plants
    from .studies.robustness.box import default_box

    box = default_box(nominal)
    kind, _, n = spec.partition(":")
    if kind == "corners":
        return box.corners()
    if kind == "sobol":
        return box.sobol(int(n))
    if nominal is None:
        return default_plants(int(n) if n else 5)
    return box.grid(int(n) if n else 5, fields=["payload", "EI"])


def _check_engine(arm) -> None:
    """The runs go through the compiled engine: refuse an arm it does not run, naming the options."""
    from .sim.loops import check_engine_supports

    try:
        check_engine_supports([arm])
    except ValueError as exc:
        raise UserError(f"--links/--params/--model: {exc}".replace("; use backend='python' (the batched Python "
                                                                   "model)", "")) from None


def _check_atlas_arm(controllers: Sequence[str], gain_set: str, arm) -> None:
    """Refuse, before any run, an arm the atlas's controllers cannot drive, naming the arm's options."""
    if arm is None:
        return
    _check_engine(arm)
    if arm.n_links == 2:
        return
    import numpy as np

    from .signals.reference import disturbance
    from .studies.robustness.runs import make_controller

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
        from .native.engine import default_threads

        workers = default_threads()
    return None if workers == 1 else workers


def _cmd_atlas(args: argparse.Namespace) -> int:
    from .studies.robustness.runs import atlas, available, check_atlas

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
    arm = _arm_options(args)
    _check_atlas_arm(controllers, args.gain_set, arm)
    out = _out_dir(args.out, "--out")
    runs = out / "runs.jsonl"
    if runs.exists() and not runs.is_file():
        raise UserError(f"--out {args.out!r}: {str(runs)!r} is not a file")
    plants = _plants_of(opts["plants"], arm)
    try:
        res = atlas(controllers, args.gain_set, plants=plants, sigmas=sigmas, seeds=seeds, sensors=args.sensors,
                    t_end=args.t_end, out=runs, workers=_atlas_workers(args.workers), progress=not args.quiet,
                    **({} if arm is None else {"nominal": arm}))
    except KeyboardInterrupt:
        from .studies.sweep import read_rows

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


def _cmd_demo(args: argparse.Namespace) -> int:
    from .studies.runner import demo

    _out_dir(args.out, "--out")
    _require_compiler("demo")
    if args.update_docs and not (Path("docs").is_dir() and Path("README.md").is_file()):
        raise UserError("--update-docs rewrites README.md and docs/*.md: run it from the root of a flexctl checkout")
    if args.update_docs and args.quick:
        raise UserError("--update-docs needs the full demo (the docs hold the full tables), not --quick")
    out = demo(args.out, quick=args.quick, progress=not args.quiet)
    print(f"figures, tables, the plant FMU and an index (index.md) written to {out}")
    if args.update_docs:
        from .studies.comparison import update_docs

        changed = update_docs(Path("."), out / "comparison")
        print("generated tables updated in: " + (", ".join(str(p) for p in changed) or "nothing (already current)"))
    return 0


def _cmd_tune(args: argparse.Namespace) -> int:
    from .laws.registry import controller_keys
    from .studies.tune import tune, write_gain_sets

    if args.objective == "robust" and args.t_end <= 6.0:
        raise UserError(f"--t-end must be > 6 s with --objective robust (precision is taken over t >= 6 s), "
                        f"got {args.t_end:g}")
    names = list(controller_keys()) if args.controller == "all" else [args.controller]
    out = _out_dir(args.out, "--out")
    target = _out_file(args.write_gain_sets, "--write-gain-sets", (".json",)) if args.write_gain_sets else None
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


def _cmd_animate(args: argparse.Namespace) -> int:
    from .studies.animate import animate_result

    run = Path(args.run)
    if not run.exists():
        raise UserError(f"RUN {args.run!r} does not exist")
    if run.is_file() and run.suffix.lower() != ".npz":
        raise UserError(f"RUN must be a .npz written by 'flexctl simulate' (or its folder), got {args.run!r}")
    if run.is_dir() and not any(run.glob("*.npz")):
        raise UserError(f"RUN {args.run!r} is a folder without a saved run (.npz)")
    out = _out_file(args.out, "--out", (".gif",)) if args.out else None
    try:
        gif, frames = animate_result(run, out, fps=args.fps, scale=args.scale)
    except ValueError as exc:
        raise UserError(str(exc)) from None
    print(f"{frames} frames written to {gif}")
    return 0


# ---------------------------------------------------------------------- parser
def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``flexctl`` command.

    Examples
    --------
    >>> from flexctl.cli import build_parser
    >>> args = build_parser().parse_args(["simulate", "--controller", "nfsmc", "--sigma", "6"])
    >>> args.controller, args.sigma, args.t_end
    ('nfsmc', 6.0, 10.0)
    """
    from .bench import available_suites
    from .laws.registry import controller_keys

    def parser(sub, name: str, help: str, description: str | None = None) -> argparse.ArgumentParser:
        return sub.add_parser(name, help=help, description=description or help[0].upper() + help[1:] + ".",
                              formatter_class=_Help)

    ap = _Parser(prog="flexctl", formatter_class=_Help,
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
    p.set_defaults(func=_cmd_demo)

    p = parser(sub, "simulate", "one closed-loop run: trajectory CSV, metrics JSON, PNG",
               "One run of the paper's experiment; writes <ctrl>_sigma<S>_seed<N>.csv (trajectory), "
               ".json (metrics, see flexctl.metrics) and .png (plot) into --out.")
    p.add_argument("--controller", choices=controller_keys(), required=True, help="the controller")
    p.add_argument("--sigma", type=_type(">= 0"), default=0.0,
                   help="disturbance level on the paper's axis (see --scaling)")
    p.add_argument("--seed", type=_type(">= 0", integer=True), default=0, help="disturbance seed")
    p.add_argument("--t-end", type=_type("> 0"), default=10.0,
                   help="simulated time [s], > 4 (the move takes 3 s, precision is measured after 4 s)")
    p.add_argument("--scaling", choices=("acceleration", "torque"), default="acceleration",
                   help="what sigma measures: rad/s^2 (paper's axis) or N m (see docs/controllers.md)")
    p.add_argument("--mp", type=_type(">= 0"), default=None,
                   help="true payload mass [kg] (model mismatch); default: nominal 0.1")
    p.add_argument("--ei-scale", type=_type("> 0"), default=1.0, help="true EI as a multiple of nominal")
    _add_arm_options(p, "the nominal arm as JSON, ArmParameters.to_json() format (default: the De Luca & "
                     "Siciliano arm); the true plant is it with --mp and --ei-scale")
    p.add_argument("--out", default="flexctl-out/simulate", help="output folder")
    p.set_defaults(func=_cmd_simulate)

    p = parser(sub, "modes", "natural frequencies and mode shapes at an elbow angle")
    p.add_argument("--theta2", type=_type(), default=0.0, help="elbow angle theta[1] [rad]")
    p.add_argument("--joints", choices=("free", "locked"), default="free",
                   help="joints free (zero torque) or locked")
    _add_arm_options(p)
    p.add_argument("--plot", help="write the mode shapes to this figure (.png, .pdf or .svg; .png is "
                   "added when there is no suffix)")
    p.set_defaults(func=_cmd_modes)

    p = parser(sub, "fmu", "the plant as an FMU")
    fsub = p.add_subparsers(dest="fmu_command", required=True, metavar="SUBCOMMAND")
    b = parser(fsub, "build", "build a co-simulation FMU of the plant (needs a C compiler)")
    b.add_argument("--fmi-version", type=int, choices=(2, 3), default=2, help="FMI version")
    b.add_argument("--params", help="ArmParameters as JSON (default: the De Luca & Siciliano arm)")
    b.add_argument("-o", "--output", required=True, help="the .fmu file to write")
    b.set_defaults(func=_cmd_fmu_build)
    for name, what in (("build-controller", "a sampled-data controller as a co-simulation FMU"),
                       ("build-ssp", "the closed loop (plant + controller FMUs) as an SSP package")):
        b = parser(fsub, name, f"build {what} (needs a C compiler)")
        b.add_argument("--controller", choices=controller_keys(), default="sta", help="the law")
        b.add_argument("--gain", type=_gain, action="append", metavar="NAME=VALUE[,VALUE]",
                       help="a gain of the law, for both joints or per joint (repeatable)")
        b.add_argument("--ts", type=_type("> 0"), default=1e-3, help="sample period [s]")
        if name == "build-controller":
            b.add_argument("--fmi-version", type=int, choices=(2, 3), default=2, help="FMI version")
            b.add_argument("--params", help="the controller's nominal ArmParameters as JSON (default arm)")
            b.add_argument("-o", "--output", required=True, help="the .fmu file to write")
            b.set_defaults(func=_cmd_fmu_build_controller)
        else:
            b.add_argument("--params", help="the plant's ArmParameters as JSON, also the controller's nominal "
                           "model (default arm)")
            b.add_argument("--t-end", type=_type("> 0"), default=10.0, help="default experiment's stop time [s]")
            add_flag_alias(b, "--stop-time", "--t-end")
            b.add_argument("-o", "--output", required=True, help="the .ssp file to write")
            b.set_defaults(func=_cmd_fmu_build_ssp)

    p = parser(sub, "sweep", "Monte Carlo robustness sweep (resumable, parallel)",
               "Monte Carlo robustness sweep over controller x sigma x seed x (mp, EI). Runs are appended "
               "to --out/runs.jsonl (a rerun resumes); summary.md, summary.csv and robustness.png are "
               "written at the end.")
    p.add_argument("--controllers", type=_controllers, default=["sta", "nfsmc"],
                   help=f"comma-separated, from {', '.join(controller_keys())}")
    p.add_argument("--sigma", type=_type(">= 0", many=True, unique=True), default=[0.0, 6.0, 20.0, 120.0, 180.0],
                   help="comma-separated disturbance levels (see --scaling)")
    p.add_argument("--seeds", type=_seeds, default=list(range(10)),
                   help="a count (10 means seeds 0..9) or a comma-separated list (0,3,7)")
    p.add_argument("--mp", type=_type(">= 0", many=True, unique=True), default=[0.1],
                   help="true payload masses [kg]")
    p.add_argument("--ei-scale", type=_type("> 0", many=True, unique=True), default=[1.0],
                   help="true EI multiples, e.g. 0.8,1,1.2")
    p.add_argument("--t-end", type=_type("> 0"), default=10.0, help="simulated time per run [s], > 4")
    p.add_argument("--scaling", choices=("acceleration", "torque"), default="acceleration",
                   help="what sigma measures: rad/s^2 (paper's axis) or N m")
    p.add_argument("--workers", type=_type(">= 1", integer=True), default=None,
                   help="local processes (default: all cores)")
    _add_arm_options(p, "the nominal arm as JSON, ArmParameters.to_json() format (default: the De Luca & "
                     "Siciliano arm); the true plants are it with --mp and --ei-scale")
    p.add_argument("--out", default="flexctl-out/sweep", help="output folder (runs.jsonl in it is resumed)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_sweep)

    from .studies.robustness.runs import CONTROLLERS as atlas_keys

    p = parser(sub, "atlas", "robustness atlas: controllers x plants of the uncertainty box x sigma x seeds",
               "Every controller (joint laws, shaped STA, composite SMC) on true plants of the uncertainty box "
               "(flexctl.robustness.DEFAULT_BOX: payload x [0.5, 1.5], EI of each link x [0.8, 1.2], hubs x "
               "[0.8, 1.2], friction x [0.5, 1.5] of a stated reference); the controller keeps its nominal model. "
               "Per run: divergence and who failed (controller, actuator, model), precision, residual tip "
               "vibration, peak torque. Runs are appended to --out/runs.jsonl (a rerun resumes); atlas.csv, "
               "summary.md and heat maps (payload x EI) are written at the end.")
    p.add_argument("--controller", type=_atlas_controllers, default=None,
                   help=f"comma-separated from {', '.join(atlas_keys)}, or all (every "
                   "one that has the gain set; the others are named on standard error) (default: all; with "
                   "--quick: sta,pd,sta+zvd)")
    p.add_argument("--gain-set", default="tuned",
                   help="gain set of every controller: untuned, tuned, or robust once it exists "
                   "(the composite SMC: untuned only until its sets exist)")
    p.add_argument("--plants", type=_atlas_plants, default=None,
                   help="grid (payload x EI of both links, 5 x 5; grid:N for N x N), sobol:N (N plants of the "
                   "whole box) or corners (its 32 corners) (default: grid; with --quick: grid:3)")
    p.add_argument("--sigma", type=_type(">= 0", many=True), default=None,
                   help="comma-separated disturbance levels [rad/s^2] (default: 0)")
    p.add_argument("--seeds", type=_seeds, default=None,
                   help="a count (5 means seeds 0..4) or a comma-separated list (default: 1)")
    p.add_argument("--sensors", choices=("ideal", "encoder", "noisy"), default="ideal",
                   help="what the controller measures: the true state; a 2^16-count encoder; the encoder, "
                   "noisy deflections (2 mm on the tip) and rates, and the torque one sample late")
    p.add_argument("--t-end", type=_type("> 0"), default=10.0,
                   help="simulated time per run [s] (>= 7; >= 8.79 with a shaped STA)")
    p.add_argument("--workers", type=_type(">= 1", integer=True), default=None,
                   help="local processes, one engine thread each (default: one per core; 1 runs in this "
                        "process on the engine's threads)")
    _add_arm_options(p, "the controllers' nominal arm as JSON, ArmParameters.to_json() format (default: the De "
                     "Luca & Siciliano arm); --plants is its box (flexctl.robustness.box.default_box)")
    p.add_argument("--out", default="flexctl-out/atlas", help="output folder (runs.jsonl in it is resumed)")
    p.add_argument("--quick", action="store_true", help="a small atlas (sta, pd, sta+zvd on 3 x 3 plants, "
                   "sigma 0, one seed) unless the options say otherwise")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_atlas)

    p = parser(sub, "bench", "benchmark table: medians beside their targets")
    p.add_argument("--repeats", type=_type(">= 1", integer=True), default=5,
                   help="timing repeats per benchmark (the median is reported)")
    p.add_argument("--suite", action="append", choices=available_suites(),
                   help="run only this suite (repeatable; default: all)")
    p.set_defaults(func=_cmd_bench)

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
    p.add_argument("--candidates", type=_type(">= 1", integer=True), default=64, help="Sobol points, stage 1")
    p.add_argument("--refine", type=_type(">= 0", integer=True), default=32, help="Sobol points, refinement")
    p.add_argument("--seeds", type=_type(">= 1", integer=True), default=None,
                   help="seeds per sigma (default 10; 5 per corner with --objective robust)")
    p.add_argument("--t-end", type=_type("> 4"), default=10.0, help="simulated time per run [s]")
    p.add_argument("--seed", type=_type(">= 0", integer=True), default=0, help="seed of the Sobol scrambling")
    p.add_argument("--workers", type=_type(">= 1", integer=True), default=None,
                   help="local processes (default: all cores)")
    p.add_argument("--out", default="flexctl-out/tune", help="output folder (resumed)")
    p.add_argument("--write-gain-sets", default=None, metavar="FILE",
                   help="also write the gain-sets JSON with provenance (the tuned or robust set, by --objective)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_tune)

    p = parser(sub, "animate", "animate a run saved by 'flexctl simulate' as a GIF (links from their mode shapes)")
    p.add_argument("run", metavar="RUN", help="the .npz written by 'flexctl simulate', or its folder")
    p.add_argument("--out", default=None, help="GIF to write (default: next to RUN, same name)")
    p.add_argument("--fps", type=_type("> 0"), default=10.0,
                   help="frames per second (one per 1/fps s of the run), at most 50")
    p.add_argument("--scale", type=_type(">= 1"), default=3.0, help="magnification of the drawn deflections")
    p.set_defaults(func=_cmd_animate)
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
    from .native.toolchain import BuildError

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
