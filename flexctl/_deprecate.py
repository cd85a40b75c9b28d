"""Old names kept for one release: renamed keywords, renamed option values, hidden CLI flags.

One vocabulary (issue 17): ``t_end`` (not ``horizon``/``stop_time``),
``workers`` (not ``max_workers``/``processes``), ``backend="python"|"c"``
(not ``"numpy"``), ``x0`` (not ``X0``). The old spellings keep working for one
release and say so with a `DeprecationWarning` that names the old and the new
spelling; giving both the old and the new keyword raises `ValueError`.

- `renamed_keywords`: a decorator mapping old keyword names to new ones;
- `renamed_value`: an old option value (``backend="numpy"``) to its new one;
- `add_flag_alias`: an old command-line flag, hidden from ``--help``, that
  sets the new flag's destination.

Examples
--------
>>> import warnings
>>> from flexctl._deprecate import renamed_keywords
>>> @renamed_keywords(horizon="t_end")
... def run(t_end=10.0):
...     return t_end
>>> with warnings.catch_warnings(record=True) as w:
...     warnings.simplefilter("always")
...     run(horizon=4.5), str(w[0].message)
(4.5, "run: keyword 'horizon' is deprecated, use 't_end'")
>>> run(horizon=4.5, t_end=5.0)
Traceback (most recent call last):
ValueError: run: give 't_end' or its deprecated name 'horizon', not both (t_end=5.0, horizon=4.5)
"""

from __future__ import annotations

import argparse
import functools
import sys
import warnings
from typing import Any, Callable, TypeVar

__all__ = ["renamed_keywords", "renamed_value", "add_flag_alias"]

F = TypeVar("F", bound=Callable[..., Any])


def renamed_keywords(**old_to_new: str) -> Callable[[F], F]:
    """Decorate a function so that each old keyword in `old_to_new` still works, with a warning.

    Parameters
    ----------
    **old_to_new : str
        ``old="new"`` pairs: a call with ``old=value`` becomes ``new=value``
        and warns (`DeprecationWarning`, naming both); a call with both
        raises `ValueError` naming both and their values.

    Returns
    -------
    callable
        The decorator; the decorated function keeps its name, docstring and
        signature (which shows the new keywords only).

    Examples
    --------
    >>> import warnings
    >>> @renamed_keywords(X0="x0")
    ... def simulate(x0=0.0):
    ...     return x0
    >>> with warnings.catch_warnings():
    ...     warnings.simplefilter("ignore", DeprecationWarning)
    ...     simulate(X0=1.0)
    1.0
    """
    for old, new in old_to_new.items():
        if not (isinstance(new, str) and new.isidentifier()) or old == new:
            raise ValueError(f"renamed_keywords: {old}={new!r} must name another keyword")

    def decorate(func: F) -> F:
        @functools.wraps(func)
        def wrapper(*args: Any, **kwargs: Any) -> Any:
            for old, new in old_to_new.items():
                if old in kwargs:
                    if new in kwargs:
                        raise ValueError(f"{func.__name__}: give {new!r} or its deprecated name {old!r}, not both "
                                         f"({new}={kwargs[new]!r}, {old}={kwargs[old]!r})")
                    warnings.warn(f"{func.__name__}: keyword {old!r} is deprecated, use {new!r}",
                                  DeprecationWarning, stacklevel=2)
                    kwargs[new] = kwargs.pop(old)
            return func(*args, **kwargs)

        return wrapper  # type: ignore[return-value]

    return decorate


def renamed_value(owner: str, field: str, value: Any, old: Any, new: Any) -> Any:
    """`new` for the deprecated option value `old` (with a `DeprecationWarning`), else `value` itself.

    Parameters
    ----------
    owner, field : str
        Who takes the option and its name, for the warning (``"simulate_batch"``, ``"backend"``).
    value : object
        The value given.
    old, new : object
        The deprecated value and the one that replaces it.

    Returns
    -------
    object
        `new` when ``value == old``, otherwise `value` unchanged (its
        validation is the caller's).

    Examples
    --------
    >>> import warnings
    >>> with warnings.catch_warnings(record=True) as w:
    ...     warnings.simplefilter("always")
    ...     renamed_value("simulate_batch", "backend", "numpy", "numpy", "python"), str(w[0].message)
    ('python', "simulate_batch: backend='numpy' is deprecated, use backend='python'")
    >>> renamed_value("simulate_batch", "backend", "c", "numpy", "python")
    'c'
    """
    if isinstance(value, type(old)) and value == old:
        warnings.warn(f"{owner}: {field}={old!r} is deprecated, use {field}={new!r}", DeprecationWarning,
                      stacklevel=3)
        return new
    return value


class _DeprecatedFlag(argparse.Action):
    """Store into the new flag's destination and say on stderr that the old flag is deprecated."""

    def __init__(self, option_strings: list[str], dest: str, new_flag: str = "", **kwargs: Any) -> None:
        self.new_flag = new_flag
        super().__init__(option_strings, dest, **kwargs)

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace, values: Any,
                 option_string: str | None = None) -> None:
        print(f"{parser.prog}: note: {option_string} is deprecated, use {self.new_flag}", file=sys.stderr)
        setattr(namespace, self.dest, values)


def add_flag_alias(parser: argparse.ArgumentParser, old_flag: str, new_flag: str) -> None:
    """Accept `old_flag` as a hidden, deprecated spelling of the already added `new_flag`.

    The alias is not shown by ``--help``, parses its value as `new_flag`
    does (same type and choices) and stores it in the same destination; using
    it prints a note on stderr (a command line's user does not see a
    `DeprecationWarning`).

    Examples
    --------
    >>> import argparse, contextlib, io
    >>> p = argparse.ArgumentParser(prog="flexctl")
    >>> _ = p.add_argument("--t-end", type=float, default=10.0, help="simulated time [s]")
    >>> add_flag_alias(p, "--stop-time", "--t-end")
    >>> with contextlib.redirect_stderr(io.StringIO()) as err:
    ...     p.parse_args(["--stop-time", "4"]).t_end, err.getvalue().strip()
    (4.0, 'flexctl: note: --stop-time is deprecated, use --t-end')
    >>> "--stop-time" in p.format_help()
    False
    """
    target = next((a for a in parser._actions if new_flag in a.option_strings), None)
    if target is None:
        raise ValueError(f"add_flag_alias: the parser has no flag {new_flag!r} to alias {old_flag!r} to")
    parser.add_argument(old_flag, action=_DeprecatedFlag, new_flag=new_flag, dest=target.dest, type=target.type,
                        choices=target.choices, metavar=target.metavar, default=argparse.SUPPRESS,
                        help=argparse.SUPPRESS)
