"""The shipped gain sets of every controller, each with its provenance.

Four sets per controller (``"sta"``, ``"nfsmc"``, ``"smc"``, ``"pd"``, ``"composite"``):

``paper``
    As printed. The paper prints no numeric gain: only ``rho = 0.5`` for the
    STA exponent (eqs. 10-11). So this set holds no gains and says so;
    asking for its gains raises a ValueError that explains why.
``untuned``
    The gains the project used before the tuning protocol existed, set once by
    hand (``lam = 5``, Levant's rule with ``L = 100``, ``K = 10``, ``gamma = 50``).
``tuned``
    The result of `flexctl.tune` under its documented objective; the
    provenance records the command, the objective, the search, the number of
    runs and the date.
``robust``
    The result of ``flexctl tune --objective robust`` (`flexctl.tune_robust`):
    the breaking sigma at the worst plant of the uncertainty box
    `flexctl.robustness.DEFAULT_BOX`, constrained on every sampled plant;
    the set may fix a law option (e.g. the decoupling variant) beside the gains.

The sets live in ``flexctl/gain_sets.json`` (package data), written by
``flexctl tune --write-gain-sets``.
"""

from __future__ import annotations

import json
from functools import lru_cache
from pathlib import Path
from typing import Any

__all__ = ["GAIN_SETS_FILE", "SET_NAMES", "CONTROLLER_NAMES", "load_gain_sets", "gains", "provenance",
           "controller"]

GAIN_SETS_FILE = Path(__file__).with_name("gain_sets.json")
SET_NAMES = ("paper", "untuned", "tuned", "robust")
#: Controller keys -> the names used in tables and figures.
CONTROLLER_NAMES = {"sta": "STA", "nfsmc": "NF-SMC", "smc": "SMC", "pd": "CT-PD", "composite": "composite SMC"}


@lru_cache(maxsize=4)
def _read(path: str) -> dict[str, Any]:
    return json.loads(Path(path).read_text())


def load_gain_sets(path: str | Path | None = None) -> dict[str, Any]:
    """All gain sets: ``{controller: {set name: {"gains": ..., "provenance": ...}}}``.

    Examples
    --------
    >>> from flexctl.gain_sets import load_gain_sets
    >>> sorted(load_gain_sets())
    ['composite', 'nfsmc', 'pd', 'smc', 'sta']
    """
    return _read(str(GAIN_SETS_FILE if path is None else path))


def _entry(controller: str, name: str) -> dict[str, Any]:
    sets = load_gain_sets()
    if controller not in sets:
        raise ValueError(f"controller must be one of {sorted(sets)}, got {controller!r}")
    if name not in SET_NAMES:
        raise ValueError(f"gain set must be one of {SET_NAMES}, got {name!r}")
    if name not in sets[controller]:
        raise ValueError(f"gain set {name!r} of {controller!r} is not shipped yet "
                         f"(write it with 'flexctl tune --objective robust --write-gain-sets')")
    return sets[controller][name]


def gains(controller: str, name: str = "tuned") -> dict[str, Any]:
    """Factory keywords of one gain set.

    Raises
    ------
    ValueError
        For an unknown controller or set, or for the ``paper`` set (the paper prints no gains).

    Examples
    --------
    >>> from flexctl.gain_sets import gains
    >>> gains("nfsmc", "untuned")["gamma"]
    50.0
    >>> gains("sta", "paper")
    Traceback (most recent call last):
    ...
    ValueError: gain set 'paper' of 'sta' has no gains: the paper prints no numeric gain (only rho = 0.5, eqs. 10-11)
    """
    e = _entry(controller, name)
    if e.get("gains") is None:
        raise ValueError(f"gain set {name!r} of {controller!r} has no gains: {e['provenance']['note']}")
    return dict(e["gains"])


def provenance(controller: str, name: str = "tuned") -> dict[str, Any]:
    """Where a gain set comes from (command, objective, search, runs, date, or a note).

    Examples
    --------
    >>> from flexctl.gain_sets import provenance
    >>> sorted(provenance("sta", "tuned"))[:3]
    ['command', 'date', 'objective']
    """
    return dict(_entry(controller, name)["provenance"])


def controller(controller: str, name: str = "tuned", **options: Any):
    """The sampled-data block of a controller with one of its gain sets.

    Examples
    --------
    >>> from flexctl.gain_sets import controller
    >>> c = controller("smc", "untuned")
    >>> c.name, c.dt
    ('smc', 0.001)
    """
    from ..studies.tune import _FACTORIES

    g = gains(controller, name)
    return _FACTORIES[controller](**{"dt": 1e-3, **g, **options})
