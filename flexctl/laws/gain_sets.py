"""The shipped gain sets of every controller, each with its provenance.

Four sets per controller (``"sta"``, ``"nfsmc"``, ``"smc"``, ``"pd"``, ``"composite"``):

``paper``
    As printed. The paper prints no numeric gain: only ``rho = 0.5`` for the
    STA exponent (eqs. 10-11). So this set holds no gains and says so;
    asking for its gains raises a ValueError that explains why.
``untuned``
    The gains the project used before the tuning protocol existed, set once by
    hand (``lam = 5``, Levant's rule with ``L = 100``, ``K = 10``, ``gamma = 50``):
    the defaults of `flexctl.laws.registry` (the file holds their provenance only).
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

from .registry import REGISTRY, entry, make_block

__all__ = ["GAIN_SETS_FILE", "SET_NAMES", "CONTROLLER_NAMES", "load_gain_sets", "gains", "provenance",
           "controller"]

GAIN_SETS_FILE = Path(__file__).with_name("gain_sets.json")
SET_NAMES = ("paper", "untuned", "tuned", "robust")
#: Controller keys -> the names used in tables and figures (a view of `flexctl.laws.registry`).
CONTROLLER_NAMES = {k: e.label for k, e in REGISTRY.items()}


@lru_cache(maxsize=4)
def _read(path: str) -> dict[str, Any]:
    return json.loads(Path(path).read_text())


@lru_cache(maxsize=4)
def _filled(path: str) -> dict[str, Any]:
    sets = json.loads(json.dumps(_read(path)))
    for key, per in sets.items():
        if key in REGISTRY and "untuned" in per and per["untuned"].get("gains") is None:
            per["untuned"] = {"gains": dict(entry(key).defaults), **per["untuned"]}
    return sets


def load_gain_sets(path: str | Path | None = None, stored: bool = False) -> dict[str, Any]:
    """All gain sets: ``{controller: {set name: {"gains": ..., "provenance": ...}}}``.

    The ``untuned`` gains are the registry's defaults (`flexctl.laws.registry`);
    ``stored=True`` returns the file as stored (the untuned sets without their gains).

    Examples
    --------
    >>> from flexctl.gain_sets import load_gain_sets
    >>> sorted(load_gain_sets())
    ['composite', 'nfsmc', 'pd', 'smc', 'sta']
    >>> load_gain_sets()["pd"]["untuned"]["gains"], "gains" in load_gain_sets(stored=True)["pd"]["untuned"]
    ({'lam': 5.0, 'K': 10.0}, False)
    """
    name = str(GAIN_SETS_FILE if path is None else path)
    return _read(name) if stored else _filled(name)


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
    g = gains(controller, name)
    return make_block(controller, **{**g, **options})
