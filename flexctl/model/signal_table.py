"""The plant's signal table: the names, units and descriptions of its states, inputs and outputs.

The signal names are a public interface, shared by the python-control block
(`flexctl.plant.arm_plant`), the C model's state and output order
(``fmu/arm_model.c``), the generated C headers (`flexctl.native`) and the
FMUs' model descriptions (`flexctl.fmi`). This module is pure Python: it
sits below all of them.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

__all__ = ["Signal", "PlantSignals", "plant_signals"]


@dataclass(frozen=True)
class Signal:
    """One named signal of the plant: name, unit and description."""

    name: str
    unit: str
    description: str


@dataclass(frozen=True)
class PlantSignals:
    """The plant's signal table: states, inputs and outputs, in order."""

    states: tuple[Signal, ...]
    inputs: tuple[Signal, ...]
    outputs: tuple[Signal, ...]

    def names(self, kind: str) -> list[str]:
        """Names of ``"states"``, ``"inputs"`` or ``"outputs"``."""
        return [s.name for s in getattr(self, kind)]


def _vector(base: str, n: int, unit: str, what: str) -> list[Signal]:
    return [Signal(f"{base}[{i}]", unit, what.format(i=i)) for i in range(n)]


def _mode_labels(counts: tuple[int, ...]) -> list[str]:
    return [f"delta_{i + 1}{j + 1}" for i, n in enumerate(counts) for j in range(n)]


def _counts(n_modes: int | tuple[int, ...], n_links: int) -> tuple[int, ...]:
    if isinstance(n_modes, (tuple, list)):
        if len(n_modes) != n_links:
            raise ValueError(f"plant_signals: n_modes must give one count per link ({n_links}), got {n_modes!r}")
        return tuple(int(n) for n in n_modes)
    return (int(n_modes),) * n_links


@lru_cache(maxsize=32)
def plant_signals(n_modes: int | tuple[int, ...] = 2, n_links: int = 2) -> PlantSignals:
    """Signal table of the plant: `n_links` joints and `n_modes` assumed modes per link.

    Parameters
    ----------
    n_modes : int or tuple of int
        Modes per link: one count for every link, or one per link.
    n_links : int
        Number of links (joints).

    Examples
    --------
    >>> from flexctl.plant import plant_signals
    >>> sig = plant_signals(2)
    >>> sig.names("inputs")
    ['tau[0]', 'tau[1]', 'd[0]', 'd[1]']
    >>> sig.names("states")[:3]
    ['theta[0]', 'theta[1]', 'delta[0]']
    >>> len(plant_signals((1, 2, 3), n_links=3).states)
    18
    """
    counts = _counts(n_modes, n_links)
    labels = _mode_labels(counts)
    nl = n_links
    theta = _vector("theta", nl, "rad", "joint angle {i}")
    delta = [Signal(f"delta[{i}]", "m", f"modal coordinate {lab}") for i, lab in enumerate(labels)]
    dtheta = _vector("dtheta", nl, "rad/s", "joint velocity {i}")
    ddelta = [Signal(f"ddelta[{i}]", "m/s", f"modal velocity {lab}") for i, lab in enumerate(labels)]
    inputs = (_vector("tau", nl, "N.m", "joint torque {i}")
              + _vector("d", nl, "N.m", "disturbance torque at joint {i}"))
    outputs = (theta + dtheta + delta + ddelta
               + [Signal("tip[0]", "m", "end-effector x"), Signal("tip[1]", "m", "end-effector y")]
               + _vector("tip_angle", nl, "rad", "tip angle theta_i + w_i(l_i)/l_i of link {i}")
               + _vector("tip_deflection", nl, "m", "tip deflection w_i(l_i) of link {i}"))
    return PlantSignals(tuple(theta + delta + dtheta + ddelta), tuple(inputs), tuple(outputs))
