"""Physical parameters of the planar two-link flexible arm.

`ArmParameters` is a frozen, validated dataclass. Its defaults are the
De Luca & Siciliano (1991) arm: two identical 0.5 m links of 0.2 kg/m and
EI = 1 N m^2, 0.1 kg m^2 hubs, a 1 kg second hub and a 0.1 kg payload.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

__all__ = ["ArmParameters"]

# Field groups used by validation: (rule, field names).
_POSITIVE = ("l1", "l2", "rho1", "rho2", "EI1", "EI2", "coulomb_velocity")
_NON_NEGATIVE = (
    "zeta1", "zeta2", "Jh1", "Jh2", "mh2", "mp", "Jp",
    "viscous1", "viscous2", "coulomb1", "coulomb2",
)
MAX_MODES = 4

# Units, used by documentation, the FMU model description and error messages.
UNITS = {
    "l1": "m", "l2": "m", "rho1": "kg/m", "rho2": "kg/m",
    "EI1": "N.m2", "EI2": "N.m2", "zeta1": "1", "zeta2": "1",
    "Jh1": "kg.m2", "Jh2": "kg.m2", "mh2": "kg", "mp": "kg", "Jp": "kg.m2",
    "n_modes": "1", "viscous1": "N.m.s/rad", "viscous2": "N.m.s/rad",
    "coulomb1": "N.m", "coulomb2": "N.m", "coulomb_velocity": "rad/s",
}


@dataclass(frozen=True)
class ArmParameters:
    """Validated physical parameters of the two-link flexible arm.

    Parameters
    ----------
    l1, l2 : float
        Link lengths [m].
    rho1, rho2 : float
        Linear mass densities [kg/m].
    EI1, EI2 : float
        Flexural rigidities [N m^2].
    zeta1, zeta2 : float
        Modal damping ratio of every assumed mode of link 1 / link 2 [-].
        The De Luca & Siciliano model is undamped; 0.01 is a typical
        structural value for a metal beam and is the default here.
    Jh1, Jh2 : float
        Hub (rotor) inertias of joints 1 and 2 [kg m^2].
    mh2 : float
        Mass of hub 2, carried at the tip of link 1 [kg].
    mp, Jp : float
        Payload mass [kg] and payload inertia about its centre [kg m^2].
    n_modes : int
        Assumed modes per link, 1 to 4.
    viscous1, viscous2 : float
        Joint viscous friction coefficients [N m s/rad].
    coulomb1, coulomb2 : float
        Joint Coulomb friction levels [N m], applied as
        ``coulomb * tanh(dtheta / coulomb_velocity)`` so that solvers cope.
    coulomb_velocity : float
        Velocity scale of the smooth Coulomb law [rad/s].

    Raises
    ------
    ValueError
        If a field is of the wrong type, NaN or infinite, or out of range.
        The message names the field and the value.

    Examples
    --------
    >>> from flexctl import ArmParameters
    >>> p = ArmParameters()
    >>> p.l1, p.mp, p.n_modes
    (0.5, 0.1, 2)
    >>> heavier = p.replace(mp=0.2)
    >>> ArmParameters.from_json(heavier.to_json()) == heavier
    True
    >>> ArmParameters(EI1=-1.0)
    Traceback (most recent call last):
    ...
    ValueError: ArmParameters.EI1 must be > 0, got -1.0
    """

    l1: float = 0.5
    l2: float = 0.5
    rho1: float = 0.2
    rho2: float = 0.2
    EI1: float = 1.0
    EI2: float = 1.0
    zeta1: float = 0.01
    zeta2: float = 0.01
    Jh1: float = 0.1
    Jh2: float = 0.1
    mh2: float = 1.0
    mp: float = 0.1
    Jp: float = 5e-4
    n_modes: int = 2
    viscous1: float = 0.0
    viscous2: float = 0.0
    coulomb1: float = 0.0
    coulomb2: float = 0.0
    coulomb_velocity: float = 0.01

    def __post_init__(self) -> None:
        for f in fields(self):
            if f.name == "n_modes":
                continue
            object.__setattr__(self, f.name, _as_float(f.name, getattr(self, f.name)))
        for name in _POSITIVE:
            if not getattr(self, name) > 0.0:
                raise ValueError(f"ArmParameters.{name} must be > 0, got {getattr(self, name)!r}")
        for name in _NON_NEGATIVE:
            if not getattr(self, name) >= 0.0:
                raise ValueError(f"ArmParameters.{name} must be >= 0, got {getattr(self, name)!r}")
        for name in ("zeta1", "zeta2"):
            if getattr(self, name) >= 1.0:
                raise ValueError(
                    f"ArmParameters.{name} must be < 1 (underdamped modes), got {getattr(self, name)!r}")
        n = self.n_modes
        if isinstance(n, np.integer):
            n = int(n)
            object.__setattr__(self, "n_modes", n)
        if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= MAX_MODES:
            raise ValueError(f"ArmParameters.n_modes must be an int from 1 to {MAX_MODES}, got {n!r}")

    # -- derived quantities ------------------------------------------------
    @property
    def m1(self) -> float:
        """Mass of link 1 [kg]."""
        return self.rho1 * self.l1

    @property
    def m2(self) -> float:
        """Mass of link 2 [kg]."""
        return self.rho2 * self.l2

    # -- conversions ---------------------------------------------------------
    def replace(self, **changes: Any) -> "ArmParameters":
        """Return a validated copy with some fields changed."""
        unknown = set(changes) - {f.name for f in fields(self)}
        if unknown:
            raise ValueError(f"ArmParameters has no field(s) {sorted(unknown)}")
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, float | int]:
        """Return the fields as a plain dict (JSON-ready)."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "ArmParameters":
        """Build from a dict; unknown keys raise `ValueError`."""
        if not isinstance(data, dict):
            raise ValueError(f"ArmParameters.from_dict expects a dict, got {type(data).__name__}")
        unknown = set(data) - {f.name for f in fields(cls)}
        if unknown:
            raise ValueError(f"ArmParameters has no field(s) {sorted(unknown)}")
        return cls(**data)

    def to_json(self) -> str:
        """Return the parameters as a JSON string."""
        return json.dumps(self.to_dict(), indent=2, sort_keys=True)

    @classmethod
    def from_json(cls, text: str) -> "ArmParameters":
        """Parse parameters from a JSON string (see `to_json`)."""
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ValueError(f"ArmParameters.from_json: invalid JSON ({exc})") from None
        return cls.from_dict(data)


def _as_float(name: str, value: Any) -> float:
    real = isinstance(value, (int, float, np.integer, np.floating))
    if isinstance(value, (bool, np.bool_)) or not real:
        raise ValueError(f"ArmParameters.{name} must be a real number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"ArmParameters.{name} must be finite, got {value!r}")
    return value
