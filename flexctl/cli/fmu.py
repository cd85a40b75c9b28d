"""``python -m flexctl.fmu``: the ``fmu`` command of the ``flexctl`` command line."""

from __future__ import annotations

import sys
from typing import Sequence

from . import main as cli_main

__all__ = ["main"]


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m flexctl.fmu build ...``: the same as ``flexctl fmu build ...``.

    It is the ``fmu`` command of the ``flexctl`` command line: the same
    options, and a user error prints one line and returns status 2.

    Examples
    --------
    >>> import contextlib, io
    >>> from flexctl.cli.fmu import main
    >>> err = io.StringIO()
    >>> with contextlib.redirect_stderr(err):
    ...     status = main(["build", "-o", "arm.txt"])
    >>> status, len(err.getvalue().splitlines())
    (2, 1)
    """
    return cli_main(["fmu", *(sys.argv[1:] if argv is None else argv)])
