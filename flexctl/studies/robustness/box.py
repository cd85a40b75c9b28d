"""The uncertainty box: which true plants a robustness claim holds for.

A box is a set of axes. Each axis moves one or several `ArmParameters` fields
together, by a factor of a reference value (relative bounds) or to a value
(absolute bounds). The controller never sees the box: it keeps its nominal
model; only the simulated plant moves.

`DEFAULT_BOX` (issue 15):

========  ================================  ===========  ==========================
axis      fields                            bounds       reference (factor 1)
========  ================================  ===========  ==========================
payload   ``mp``                            x [0.5, 1.5]  0.1 kg (nominal)
EI0       ``EI1`` (link 0)                  x [0.8, 1.2]  1 N m^2 (nominal)
EI1       ``EI2`` (link 1)                  x [0.8, 1.2]  1 N m^2 (nominal)
hubs      ``Jh1``, ``Jh2``                  x [0.8, 1.2]  0.1 kg m^2 each (nominal)
friction  ``viscous1/2``, ``coulomb1/2``    x [0.5, 1.5]  `REFERENCE_FRICTION`
========  ================================  ===========  ==========================

The nominal arm has no joint friction, so "friction x [0.5, 1.5]" needs a
stated reference (`REFERENCE_FRICTION`): Coulomb friction of 2 % of each
motor's continuous rating, the order of bearing drag plus cogging of a
direct-drive brushless hub motor (1-3 % of its rated torque), with the rating
taken as a third of the peak limit (2.0, 0.8) N m -- about the nominal move's
peak torque (0.78, 0.31) N m, the motor the move needs: 0.013 and 0.005 N m;
and viscous friction 0.002 N m s/rad on both joints, 0.6 mN m at the move's
peak joint speed (about 0.31 rad/s), so Coulomb friction dominates, as it
does in such drives. (2 % of the peak limit itself, 0.04 / 0.016 N m, breaks
every law on joint 1, whose flexible inertia is tiny: docs/robustness.md.)
The smooth Coulomb law keeps its nominal velocity scale
(``coulomb_velocity`` = 0.01 rad/s). The controllers' nominal model keeps what
it has: no friction (`flexctl.FlexibleArm.nonlinear_forces` adds
friction only when its parameters have some), so friction is a matched,
unmodelled disturbance to every law.
"""

from __future__ import annotations

import itertools
import math
import warnings
from dataclasses import dataclass
from typing import Any, Iterable, Mapping, NamedTuple, Sequence

import numpy as np

from ...model.params import MAX_LINKS, ArmParameters

__all__ = ["Axis", "UncertaintyBox", "Plants", "DEFAULT_BOX", "REFERENCE_FRICTION", "HEATMAP_GROUP", "default_box"]

_FIELDS = tuple(ArmParameters.flat_names(2))
#: Every flat name of an arm of up to MAX_LINKS links (``EI3``, ``mh4``, ...): what an axis may move.
_ANY_FIELDS = frozenset(ArmParameters.flat_names(MAX_LINKS))
_POSITIVE = tuple(f"{p}{i}" for p in ("l", "rho", "EI") for i in range(1, MAX_LINKS + 1)) + ("coulomb_velocity",)

#: Reference joint friction of the true arm (factor 1 of the ``friction`` axis); see the module docstring.
REFERENCE_FRICTION: dict[str, float] = {"viscous1": 0.002, "viscous2": 0.002, "coulomb1": 0.013, "coulomb2": 0.005}

#: The axis group of the heat maps: EI of both links together.
HEATMAP_GROUP = ("EI0", "EI1")

# Axis names that would collide with the atlas's row fields.
_RESERVED = {"controller", "label", "gain_set", "plant", "sigma", "seed", "sensors", "t_end", "key", "diverged",
             "stop", "who_failed", "t_diverged", "precision", "residual_tip", "peak_torque", "meets_targets",
             "message", "elapsed_s"}


class Plants(NamedTuple):
    """True plants and the coordinates of each in its box (unpack as ``params, coords = ...``).

    Attributes
    ----------
    params : list of ArmParameters
        The plants.
    coords : list of dict
        Per plant, ``{axis name: coordinate}``: a factor of the axis's
        reference for relative axes, a value for absolute ones.
    """

    params: list
    coords: list


@dataclass(frozen=True)
class Axis:
    """One axis of an uncertainty box.

    Parameters
    ----------
    name : str
        Axis name, used as a column of tables (e.g. ``"payload"``).
    fields : str or sequence of str
        The `ArmParameters` fields it moves together: flat names of an arm of
        any number of links (``"EI3"``, ``"Jh4"``, ...; the box checks that its
        nominal arm has them).
    low, high : float
        Bounds of the coordinate, ``low <= high``.
    relative : bool
        True: the coordinate is a factor of each field's reference value;
        False: it is the value given to every field.
    reference : dict, optional
        Reference value per field (factor 1) for a relative axis; default: the
        box's nominal value. Needed where the nominal value is 0 (friction).

    Examples
    --------
    >>> from flexctl.robustness import Axis
    >>> Axis("payload", "mp", 0.5, 1.5).fields
    ('mp',)
    >>> Axis("EI", ("EI1", "EI2"), 1.2, 0.8)
    Traceback (most recent call last):
    ...
    ValueError: Axis 'EI': low must be <= high, got low = 1.2, high = 0.8
    """

    name: str
    fields: Any
    low: float
    high: float
    relative: bool = True
    reference: Any = None

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.isidentifier() or self.name in _RESERVED:
            raise ValueError(f"Axis name must be an identifier other than a table column, got {self.name!r}")
        names = (self.fields,) if isinstance(self.fields, str) else tuple(self.fields)
        object.__setattr__(self, "fields", names)
        if not names:
            raise ValueError(f"Axis {self.name!r}: fields must not be empty")
        for f in names:
            if f not in _ANY_FIELDS:
                raise ValueError(f"Axis {self.name!r}: unknown ArmParameters field {f!r} "
                                 f"(choose from {', '.join(_FIELDS)})")
        for bound in ("low", "high"):
            v = getattr(self, bound)
            if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, np.integer, np.floating)) \
                    or not math.isfinite(v):
                raise ValueError(f"Axis {self.name!r}: {bound} must be a finite number, got {v!r}")
            object.__setattr__(self, bound, float(v))
        if self.low > self.high:
            raise ValueError(f"Axis {self.name!r}: low must be <= high, got low = {self.low!r}, high = {self.high!r}")
        if self.reference is not None:
            ref = dict(self.reference)
            bad = [k for k in ref if k not in names]
            if bad or not self.relative:
                raise ValueError(f"Axis {self.name!r}: reference must give values of its own fields {names} "
                                 f"and only for a relative axis, got {self.reference!r}")
            object.__setattr__(self, "reference", ref)
        if self.relative:
            for f in names:
                if f in _POSITIVE and not self.low > 0:
                    raise ValueError(f"Axis {self.name!r}: factor of the positive field {f} must be > 0, "
                                     f"got low = {self.low!r}")
                if not self.low >= 0:
                    raise ValueError(f"Axis {self.name!r}: factor of {f} must be >= 0, got low = {self.low!r}")

    def values(self, coordinate: float, nominal: ArmParameters) -> dict[str, float]:
        """The fields' values at `coordinate`."""
        if not self.relative:
            return {f: float(coordinate) for f in self.fields}
        ref = self.reference or {}
        return {f: float(coordinate) * float(ref.get(f, getattr(nominal, f))) for f in self.fields}

    def nominal_coordinate(self, nominal: ArmParameters) -> float:
        """The coordinate of the nominal plant: 1 for a relative axis, the first field's value else."""
        return 1.0 if self.relative else float(getattr(nominal, self.fields[0]))


class UncertaintyBox:
    """A box of true plants around a nominal arm: sampled, cornered or gridded.

    Parameters
    ----------
    axes : sequence of Axis, or mapping name -> (low, high)
        The axes. A mapping gives relative bounds on the `ArmParameters` field
        of that name, e.g. ``{"mp": (0.5, 1.5)}``.
    nominal : ArmParameters, optional
        The arm the relative bounds refer to (and the controllers' model in
        the atlas); default `ArmParameters()`.
    groups : mapping name -> sequence of axis names, optional
        Named groups of axes that move together in `grid` and `corners`
        (e.g. ``{"EI": ("EI0", "EI1")}``, EI of both links for a heat map).

    Raises
    ------
    ValueError
        For an unknown field, a field on two axes, ``low > high``, a
        non-positive factor of a positive field, bounds outside the field's
        valid range, or a bad group; the message names it.

    Examples
    --------
    >>> from flexctl.robustness import DEFAULT_BOX, UncertaintyBox
    >>> DEFAULT_BOX.names
    ('payload', 'EI0', 'EI1', 'hubs', 'friction')
    >>> params, coords = DEFAULT_BOX.corners(["payload"])
    >>> [p.mp for p in params], coords[0]["friction"]
    ([0.05, 0.15000000000000002], 1.0)
    >>> len(DEFAULT_BOX.corners()[0]), len(DEFAULT_BOX.sobol(8)[0])
    (32, 8)
    >>> UncertaintyBox({"EI1": (0.0, 1.2)})
    Traceback (most recent call last):
    ...
    ValueError: Axis 'EI1': factor of the positive field EI1 must be > 0, got low = 0.0
    >>> UncertaintyBox({"mass": (0.5, 1.5)})
    Traceback (most recent call last):
    ...
    ValueError: Axis 'mass': unknown ArmParameters field 'mass' (choose from l1, l2, rho1, rho2, EI1, EI2, zeta1, zeta2, Jh1, Jh2, mh2, mp, Jp, viscous1, viscous2, coulomb1, coulomb2, coulomb_velocity)
    """

    def __init__(self, axes: Sequence[Axis] | Mapping[str, tuple[float, float]],
                 nominal: ArmParameters | None = None, groups: Mapping[str, Sequence[str]] | None = None) -> None:
        if isinstance(axes, Mapping):
            axes = [Axis(name, name, *_pair(name, b)) for name, b in axes.items()]
        axes = tuple(axes)
        if not axes or not all(isinstance(a, Axis) for a in axes):
            raise ValueError(f"UncertaintyBox.axes must be a non-empty sequence of Axis, got {axes!r}")
        nominal = ArmParameters() if nominal is None else nominal
        if not isinstance(nominal, ArmParameters):
            raise ValueError(f"UncertaintyBox.nominal must be ArmParameters, got {type(nominal).__name__}")
        seen: dict[str, str] = {}
        own = set(nominal.field_names())
        for a in axes:
            for f in a.fields:
                if f not in own:
                    raise ValueError(f"Axis {a.name!r}: unknown ArmParameters field {f!r} for a "
                                     f"{nominal.n_links}-link arm (choose from {', '.join(nominal.field_names())})")
                if f in seen:
                    raise ValueError(f"UncertaintyBox: field {f} is on two axes ({seen[f]!r} and {a.name!r})")
                seen[f] = a.name
        if len({a.name for a in axes}) != len(axes):
            raise ValueError(f"UncertaintyBox: axis names repeat: {[a.name for a in axes]}")
        self.axes, self.nominal = axes, nominal
        self.groups = {str(k): tuple(v) for k, v in (groups or {}).items()}
        for g, members in self.groups.items():
            if g in self.names or not members or any(m not in self.names for m in members):
                raise ValueError(f"UncertaintyBox: group {g!r} must be a new name over existing axes, "
                                 f"got {members!r}")
        for a in axes:                       # both bounds must give valid plants
            for bound in (a.low, a.high):
                try:
                    nominal.replace(**a.values(bound, nominal))
                except ValueError as exc:
                    raise ValueError(f"Axis {a.name!r} at {bound!r}: {exc}") from None

    @property
    def names(self) -> tuple[str, ...]:
        """Axis names, in order."""
        return tuple(a.name for a in self.axes)

    def __repr__(self) -> str:
        parts = [f"{a.name}{' x' if a.relative else ' in'} [{a.low:g}, {a.high:g}]" for a in self.axes]
        return f"UncertaintyBox({', '.join(parts)})"

    def axis(self, name: str) -> Axis:
        """The axis called `name`."""
        for a in self.axes:
            if a.name == name:
                return a
        raise ValueError(f"unknown axis {name!r} (axes: {', '.join(self.names)})")

    def plant(self, coords: Mapping[str, float]) -> ArmParameters:
        """The true plant at `coords` (axes not given sit at their nominal coordinate).

        Examples
        --------
        >>> from flexctl.robustness import DEFAULT_BOX
        >>> p = DEFAULT_BOX.plant({"EI0": 0.8})
        >>> p.EI1, p.EI2, p.coulomb1
        (0.8, 1.0, 0.013)
        """
        coords = self._complete(coords)
        changes: dict[str, float] = {}
        for a in self.axes:
            changes.update(a.values(coords[a.name], self.nominal))
        return self.nominal.replace(**changes)

    def _complete(self, coords: Mapping[str, float]) -> dict[str, float]:
        out = {a.name: a.nominal_coordinate(self.nominal) for a in self.axes}
        for name, v in coords.items():
            a = self.axis(name)
            v = float(v)
            if not (math.isfinite(v) and a.low - 1e-12 <= v <= a.high + 1e-12):
                raise ValueError(f"axis {name!r}: coordinate must lie in [{a.low:g}, {a.high:g}], got {v!r}")
            out[name] = v
        return out

    def _plants(self, coords: Iterable[Mapping[str, float]]) -> Plants:
        full = [self._complete(c) for c in coords]
        return Plants([self.plant(c) for c in full], full)

    def _expand(self, names: Sequence[str] | None) -> list[tuple[str, ...]]:
        """Axis names or group names -> tuples of axes moving together."""
        out = []
        for n in (self.names if names is None else names):
            out.append(self.groups[n] if n in self.groups else (self.axis(n).name,))
        flat = [a for g in out for a in g]
        if len(set(flat)) != len(flat):
            raise ValueError(f"axes repeat in {list(names or [])!r}")
        return out

    def centre(self) -> Plants:
        """The plant at the centre of every axis (one plant)."""
        return self._plants([{a.name: 0.5 * (a.low + a.high) for a in self.axes}])

    def corners(self, fields: Sequence[str] | None = None) -> Plants:
        """All ``2^d`` corners of the axes (or groups) `fields` (default all), the others nominal.

        Order: the last named axis varies fastest, each from low to high.
        """
        groups = self._expand(fields)
        combos = itertools.product(*[(0, 1)] * len(groups))
        return self._plants([{a: (self.axis(a).low, self.axis(a).high)[i] for g, i in zip(groups, c) for a in g}
                             for c in combos])

    def grid(self, levels: int | Mapping[str, Sequence[float]] = 3, fields: Sequence[str] | None = None) -> Plants:
        """A full factorial grid, the axes not in it nominal.

        Parameters
        ----------
        levels : int or mapping
            An int: that many equally spaced coordinates from low to high on
            every axis (or group) of `fields`. A mapping: axis or group name
            -> its coordinates (inside the box).
        fields : sequence of str, optional
            With an int `levels`: the axes or groups (default all).

        Examples
        --------
        >>> from flexctl.robustness import DEFAULT_BOX
        >>> params, coords = DEFAULT_BOX.grid({"payload": (0.5, 1.5), "EI": (0.8, 1.0, 1.2)})
        >>> len(params), coords[1]["EI0"], coords[1]["EI1"], params[1].EI2
        (6, 1.0, 1.0, 1.0)
        """
        if isinstance(levels, Mapping):
            if fields is not None:
                raise ValueError("grid: give fields only with an int number of levels")
            groups = self._expand(list(levels))
            values = [tuple(float(v) for v in levels[n]) for n in levels]
            if any(not v for v in values):
                raise ValueError(f"grid: every axis needs at least one level, got {dict(levels)!r}")
        else:
            if isinstance(levels, bool) or not isinstance(levels, (int, np.integer)) or levels < 1:
                raise ValueError(f"grid: levels must be an int >= 1 or a mapping, got {levels!r}")
            groups = self._expand(fields)
            values = []
            for g in groups:
                a = self.axis(g[0])
                if any((self.axis(m).low, self.axis(m).high) != (a.low, a.high) for m in g):
                    raise ValueError(f"grid: the axes of group {g} have different bounds; give their levels")
                values.append(tuple(np.linspace(a.low, a.high, int(levels)).tolist()) if levels > 1
                              else (0.5 * (a.low + a.high),))
        return self._plants([{a: v for g, v in zip(groups, combo) for a in g}
                             for combo in itertools.product(*values)])

    def sobol(self, n: int, seed: int = 0) -> Plants:
        """`n` plants of a scrambled, seeded Sobol sequence over every axis (reproducible).

        The first `n` points of a ``2^m`` sequence (``scipy.stats.qmc.Sobol``);
        powers of two keep its balance properties.
        """
        from scipy.stats import qmc

        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise ValueError(f"sobol: n must be an int >= 1, got {n!r}")
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ValueError(f"sobol: seed must be an int >= 0, got {seed!r}")
        m = max(0, math.ceil(math.log2(n)))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            u = qmc.Sobol(len(self.axes), scramble=True, seed=int(seed)).random_base2(m)[:n]
        lo = np.array([a.low for a in self.axes])
        hi = np.array([a.high for a in self.axes])
        x = lo + u * (hi - lo)
        return self._plants([{a.name: float(v) for a, v in zip(self.axes, row)} for row in x])

    def coordinates(self, params: ArmParameters) -> dict[str, float]:
        """The coordinates of a plant in this box, read from each axis's first field.

        Examples
        --------
        >>> from flexctl import ArmParameters
        >>> from flexctl.robustness import DEFAULT_BOX
        >>> c = DEFAULT_BOX.coordinates(ArmParameters(mp=0.05))
        >>> c["payload"], c["friction"]
        (0.5, 0.0)
        """
        out = {}
        for a in self.axes:
            v = float(getattr(params, a.fields[0]))
            if a.relative:
                ref = float((a.reference or {}).get(a.fields[0], getattr(self.nominal, a.fields[0])))
                v = v / ref
            out[a.name] = v
        return out


def _pair(name: str, bounds: Any) -> tuple[float, float]:
    try:
        lo, hi = bounds
    except (TypeError, ValueError):
        raise ValueError(f"UncertaintyBox: bounds of {name!r} must be (low, high), got {bounds!r}") from None
    return lo, hi


#: The box of issue 15: payload x [0.5, 1.5], EI of each link x [0.8, 1.2] independently, hub inertias
#: x [0.8, 1.2], joint friction x [0.5, 1.5] of `REFERENCE_FRICTION`.
DEFAULT_BOX = UncertaintyBox(
    [Axis("payload", "mp", 0.5, 1.5), Axis("EI0", "EI1", 0.8, 1.2), Axis("EI1", "EI2", 0.8, 1.2),
     Axis("hubs", ("Jh1", "Jh2"), 0.8, 1.2),
     Axis("friction", tuple(REFERENCE_FRICTION), 0.5, 1.5, reference=REFERENCE_FRICTION)],
    groups={"EI": HEATMAP_GROUP})


def default_box(nominal: ArmParameters | None = None) -> UncertaintyBox:
    """`DEFAULT_BOX`'s axes for the arm `nominal`, of any number of links.

    Two links: `DEFAULT_BOX` itself for the paper's arm, else its axes around
    `nominal`. n links: ``payload`` (x [0.5, 1.5]), ``EI0`` .. ``EI{n-1}``
    (each link's EI, x [0.8, 1.2]) and ``hubs`` (every hub inertia, x [0.8,
    1.2]), group ``EI`` of every link's EI. No friction axis: its reference
    (`REFERENCE_FRICTION`) is stated for the paper's two motors only.

    Examples
    --------
    >>> from flexctl import ArmParameters
    >>> from flexctl.robustness.box import default_box
    >>> box = default_box(ArmParameters.uniform(3, model="exact"))
    >>> box.names, box.plant({"EI2": 0.8}).EI3
    (('payload', 'EI0', 'EI1', 'EI2', 'hubs'), 0.8)
    """
    nominal = ArmParameters() if nominal is None else nominal
    if nominal == DEFAULT_BOX.nominal:
        return DEFAULT_BOX
    if nominal.n_links == 2:
        return UncertaintyBox(DEFAULT_BOX.axes, nominal, DEFAULT_BOX.groups)
    n = nominal.n_links
    axes = [Axis("payload", "mp", 0.5, 1.5)] + [Axis(f"EI{i}", f"EI{i + 1}", 0.8, 1.2) for i in range(n)]
    axes.append(Axis("hubs", tuple(f"Jh{i + 1}" for i in range(n)), 0.8, 1.2))
    return UncertaintyBox(axes, nominal, groups={"EI": tuple(f"EI{i}" for i in range(n))})
