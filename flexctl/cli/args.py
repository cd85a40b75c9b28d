"""Argument types and checks of the ``flexctl`` command line: each names the option and the value it refuses."""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path
from typing import Callable, NoReturn, Sequence


__all__ = ["FIGURE_SUFFIXES", "HelpFormatter", "Parser", "UserError", "add_arm_options", "arm_options",
           "check_arm_runs", "check_engine", "controller_list", "gain_dict", "gain_pair", "key_list",
           "output_dir", "output_file", "params_file", "require_compiler_for", "seed_list", "typed"]

FIGURE_SUFFIXES = (".png", ".pdf", ".svg")


class UserError(Exception):
    """A mistake in the command line or its inputs: reported in one line, status 2."""


class Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line on standard error, status 2."""

    def error(self, message: str) -> NoReturn:  # noqa: D401 - argparse API
        first = message.splitlines()[0] if message else "bad command line"
        self.exit(2, f"flexctl: error: {first} (see '{self.prog} --help')\n")


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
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


def typed(rule: str = "", integer: bool = False, many: bool = False, unique: bool = False) -> Callable[[str], object]:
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


def seed_list(text: str) -> list[int]:
    """``"10"`` means seeds 0..9; ``"0,3,7"`` lists them."""
    if "," not in text:
        return list(range(int(_number(text, ">= 1", integer=True))))
    values = typed(">= 0", integer=True, many=True)(text)
    if len(set(values)) != len(values):
        raise argparse.ArgumentTypeError(f"seeds must not repeat, got {text!r}")
    return values


def key_list(text: str, known: Sequence[str], also: str = "") -> list[str]:
    """Comma-separated controller keys of `known`, each at most once (``also``: a named extra choice)."""
    names = [x.strip() for x in text.split(",")]
    bad = [n for n in names if n not in known]
    if not text.strip() or bad:
        raise argparse.ArgumentTypeError(f"unknown controller {(bad or [text])[0]!r} "
                                         f"(choose from {', '.join(known)}{also})")
    if len(set(names)) != len(names):
        raise argparse.ArgumentTypeError(f"controllers must not repeat, got {text!r}")
    return names


def controller_list(text: str) -> list[str]:
    from ..laws.registry import controller_keys

    return key_list(text, controller_keys())


# ------------------------------------------------------------- path checkers
def _nearest_existing(p: Path) -> Path:
    p = p.absolute()
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def output_dir(path: str | os.PathLike, option: str) -> Path:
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


def output_file(path: str, option: str, suffixes: Sequence[str]) -> Path:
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


def params_file(path: str | None):
    from ..model.params import ArmParameters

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


def add_arm_options(p: argparse.ArgumentParser, params_help: str | None = None) -> None:
    """``--links``, ``--params`` and ``--model``: the (nominal) arm of a command."""
    p.add_argument("--links", type=typed(">= 1", integer=True), default=None, metavar="N",
                   help="a uniform arm of N paper links (exact model unless --model says otherwise)")
    p.add_argument("--params", metavar="FILE.json",
                   help=params_help or "ArmParameters as JSON, ArmParameters.to_json() format "
                   "(default: the De Luca & Siciliano arm)")
    p.add_argument("--model", choices=("exact", "first_order"), default=None,
                   help="kinetic energy: exact assumed modes (any links) or the paper's first-order "
                   "closed form (2 links); default: that of the arm")


def arm_options(args: argparse.Namespace):
    """The arm of ``--links``/``--params``/``--model``; None when none is given (the default arm, as before)."""
    from ..model.params import MAX_LINKS, ArmParameters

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
    arm = params_file(path)
    if model is not None and model != arm.model:
        try:
            arm = arm.replace(model=model)
        except ValueError as exc:
            raise UserError(f"--model {model}: {exc}") from None
    return arm


def check_arm_runs(controllers: Sequence[str], arm, t_end: float, scaling: str) -> None:
    """Refuse, before any run, an arm the controllers cannot drive, naming the arm's options."""
    if arm is None:
        return
    check_engine(arm)
    from ..studies.paper import PaperSetup
    from ..studies.cases import check_arm

    for c in controllers:
        try:
            check_arm(c, arm, PaperSetup(t_end=max(t_end, 4.5), scaling=scaling))
        except ValueError as exc:
            raise UserError(f"--links/--params: {str(exc).removeprefix('arm: ')}") from None


def require_compiler_for(command: str) -> None:
    from ..native.toolchain import BuildError, require_compiler

    try:
        require_compiler()
    except BuildError as exc:
        raise UserError(f"{command} builds an FMU and needs a C compiler: {exc}".replace("flexctl.fmu: ", "")
                        ) from None


# -------------------------------------------------------------------- commands


def gain_pair(text: str) -> tuple[str, float | list[float]]:
    """``--gain NAME=VALUE`` or ``NAME=VALUE0,VALUE1`` (per joint)."""
    name, sep, value = text.partition("=")
    if not sep or not name.strip():
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE or NAME=VALUE0,VALUE1, got {text!r}")
    values = typed(many=True)(value)
    if len(values) > 2:
        raise argparse.ArgumentTypeError(f"a gain has one value or two (per joint), got {text!r}")
    return name.strip(), values[0] if len(values) == 1 else values


def gain_dict(pairs: list[tuple[str, object]] | None) -> dict[str, object]:
    """The ``--gain`` options as a dict; a gain given twice is refused (which one was meant?)."""
    gains: dict[str, object] = {}
    for name, value in pairs or []:
        if name in gains:
            raise UserError(f"--gain {name} is given twice ({gains[name]!r} and {value!r})")
        gains[name] = value
    return gains


def check_engine(arm) -> None:
    """The runs go through the compiled engine: refuse an arm it does not run, naming the options."""
    from ..sim.loops import check_engine_supports

    try:
        check_engine_supports([arm])
    except ValueError as exc:
        raise UserError(f"--links/--params/--model: {exc}".replace("; use backend='python' (the batched Python "
                                                                   "model)", "")) from None
