"""Physical parameters of a planar serial arm of flexible links.

An arm is a chain of `LinkParameters` (link 0 at the base) plus a payload at
the tip. `ArmParameters` is frozen and validated. Its defaults are the
De Luca & Siciliano (1991) two-link arm: two identical 0.5 m links of
0.2 kg/m and EI = 1 N m^2, 0.1 kg m^2 hubs, a 1 kg second hub and a 0.1 kg
payload.

Two ways to name the same numbers:

- per link, counting from 0 like the signals: ``p.links[0].EI``;
- the paper's flat names, counting from 1: ``p.EI1`` (link 0), ``p.l2``
  (link 1), ``p.mh2`` (the hub at joint 1, carried by link 0's tip). They
  exist for every link of the chain (``p.EI3`` on a three-link arm), in the
  constructor, in `ArmParameters.replace` and in the JSON form.

``model`` selects the model: ``"exact"`` (the default) keeps the
assumed-modes field's kinetic energy exactly (any number of links);
``"first_order"`` is De Luca & Siciliano's closed form, first order in the
deflections (two links only: the paper's model, and the model of
`flexctl.paper.PaperSetup`, the reproduction). The exact model's two
second-order terms of the inextensible beam are on by default:
``foreshortening`` (each link's points move along the link by
``1/2 int_0^x w'^2``) and ``curvature`` (the quartic bending energy
``1/2 EI int w''^2 w'^2``). See docs/model.md and docs/model_reference.md.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
from dataclasses import dataclass, fields
from typing import Any, Sequence

import numpy as np

__all__ = ["ArmParameters", "LinkParameters", "MODELS", "MAX_MODES", "MAX_LINKS", "unit_of", "check_angle", "elbow_angles"]

MAX_MODES = 4
MAX_LINKS = 6
#: Kinetic-energy models: the paper's first-order closed form and the exact assumed-modes energy.
MODELS = ("first_order", "exact")

# Link field -> (paper prefix, rule, unit). Rules: "pos" (> 0), "nonneg" (>= 0), "zeta" (0 <= z < 1).
_LINK_FIELDS: dict[str, tuple[str, str, str]] = {
    "length": ("l", "pos", "m"),
    "rho": ("rho", "pos", "kg/m"),
    "EI": ("EI", "pos", "N.m2"),
    "zeta": ("zeta", "zeta", "1"),
    "hub_inertia": ("Jh", "nonneg", "kg.m2"),
    "hub_mass": ("mh", "nonneg", "kg"),
    "viscous": ("viscous", "nonneg", "N.m.s/rad"),
    "coulomb": ("coulomb", "nonneg", "N.m"),
}
_PAPER_TO_LINK = {prefix: name for name, (prefix, _, _) in _LINK_FIELDS.items()}
_ARM_FIELDS: dict[str, tuple[str, str]] = {
    "mp": ("nonneg", "kg"), "Jp": ("nonneg", "kg.m2"), "coulomb_velocity": ("pos", "rad/s"),
}
_INDEXED = re.compile(r"^(l|rho|EI|zeta|Jh|mh|viscous|coulomb|m)([1-9][0-9]*)$")

# Units of the two-link arm's flat names (documentation, FMU model description, messages).
UNITS: dict[str, str] = {}


def unit_of(name: str) -> str:
    """Unit of a flat parameter name (``"EI3"`` -> ``"N.m2"``)."""
    if name in _ARM_FIELDS:
        return _ARM_FIELDS[name][1]
    if name == "n_modes":
        return "1"
    m = _INDEXED.match(name)
    if not m or m.group(1) == "m":
        raise ValueError(f"ArmParameters has no field {name!r}")
    return _LINK_FIELDS[_PAPER_TO_LINK[m.group(1)]][2]


def _check(owner: str, name: str, value: Any, rule: str) -> float:
    real = isinstance(value, (int, float, np.integer, np.floating))
    if isinstance(value, (bool, np.bool_)) or not real:
        raise ValueError(f"{owner}.{name} must be a real number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{owner}.{name} must be finite, got {value!r}")
    if rule == "pos" and not value > 0.0:
        raise ValueError(f"{owner}.{name} must be > 0, got {value!r}")
    if rule in ("nonneg", "zeta") and not value >= 0.0:
        raise ValueError(f"{owner}.{name} must be >= 0, got {value!r}")
    if rule == "zeta" and value >= 1.0:
        raise ValueError(f"{owner}.{name} must be < 1 (underdamped modes), got {value!r}")
    return value


def _check_modes(owner: str, n: Any) -> int:
    if isinstance(n, np.integer):
        n = int(n)
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= MAX_MODES:
        raise ValueError(f"{owner} must be an int from 1 to {MAX_MODES}, got {n!r}")
    return n


@dataclass(frozen=True)
class LinkParameters:
    """Validated parameters of one flexible link and the joint that drives it.

    Parameters
    ----------
    length : float
        Link length [m].
    rho : float
        Linear mass density [kg/m].
    EI : float
        Flexural rigidity [N m^2].
    zeta : float
        Modal damping ratio of every assumed mode of the link [-].
    hub_inertia : float
        Rotor inertia of the joint at the link's base [kg m^2]; it turns with the link.
    hub_mass : float
        Mass of the joint's hub [kg], carried at the tip of the previous link
        (no effect on link 0, whose hub sits on the fixed base).
    viscous, coulomb : float
        Joint friction: viscous coefficient [N m s/rad] and smooth Coulomb level [N m].
    n_modes : int
        Assumed modes of the link, 1 to 4.

    Examples
    --------
    >>> from flexctl.params import LinkParameters
    >>> LinkParameters(length=0.4).mass
    0.08000000000000002
    >>> LinkParameters(EI=0.0)
    Traceback (most recent call last):
    ...
    ValueError: LinkParameters.EI must be > 0, got 0.0
    """

    length: float = 0.5
    rho: float = 0.2
    EI: float = 1.0
    zeta: float = 0.01
    hub_inertia: float = 0.1
    hub_mass: float = 1.0
    viscous: float = 0.0
    coulomb: float = 0.0
    n_modes: int = 2

    def __post_init__(self) -> None:
        for name, (_, rule, _) in _LINK_FIELDS.items():
            object.__setattr__(self, name, _check("LinkParameters", name, getattr(self, name), rule))
        object.__setattr__(self, "n_modes", _check_modes("LinkParameters.n_modes", self.n_modes))

    @property
    def mass(self) -> float:
        """Link mass ``rho * length`` [kg]."""
        return self.rho * self.length

    def replace(self, **changes: Any) -> "LinkParameters":
        """Return a validated copy with some fields changed."""
        unknown = set(changes) - {f.name for f in fields(self)}
        if unknown:
            raise ValueError(f"LinkParameters has no field(s) {sorted(unknown)}")
        return dataclasses.replace(self, **changes)


def _paper_index_note(key: str, n_links: int) -> str:
    """For a paper name whose link index is out of range: which indices exist, and how they count."""
    m = _INDEXED.match(key)
    if m is None or m.group(1) == "m":
        return ""
    return (f" (a {n_links}-link arm: the paper's names count links from 1 to {n_links}; "
            f"links[i] counts from 0 to {n_links - 1})")


_PAPER_LINK0 = LinkParameters(hub_mass=0.0)
_PAPER_LINK = LinkParameters()


@dataclass(frozen=True, init=False)
class ArmParameters:
    """Validated physical parameters of a planar arm of flexible links.

    Parameters
    ----------
    links : sequence of LinkParameters, optional
        The chain, link 0 first. Default: the paper's two links.
    n_links : int, optional
        Number of links when `links` is not given (default 2, or the highest
        index among the paper names given). Extra links copy the paper's link 2.
    n_modes : int or sequence of int, optional
        Assumed modes per link, 1 to 4: one number for every link or one per link.
    mp, Jp : float
        Payload mass [kg] and payload inertia about its centre [kg m^2].
    coulomb_velocity : float
        Velocity scale of the smooth Coulomb law ``coulomb * tanh(w / coulomb_velocity)`` [rad/s].
    model : {"first_order", "exact"}, optional
        Kinetic-energy model (module docstring). Default ``"exact"``;
        ``"first_order"`` is the paper's (two links only, and the model of
        `flexctl.paper.PaperSetup`).
    foreshortening : bool, optional
        Exact model only (else `ValueError`): every point of link i moves
        inward along the link by ``s_i(x) = 1/2 int_0^x w_i'^2`` (the
        inextensible beam's shortening), and the next joint sits at the
        shortened tip ``l_i - s_i(l_i)``. The elastic energy stays the bending
        energy; the geometric (centrifugal) stiffening follows from the kinetic
        energy of this field, which is kept exactly (`flexctl.kinetics`).
        Default: True for the exact model, False for the first-order one.
    curvature : bool, optional
        Exact model only (else `ValueError`): the bending energy also keeps
        the quartic part of the inextensible beam's exact curvature,
        ``1/2 EI int w''^2 w'^2`` (`flexctl.bending`). Default: True for the
        exact model, False for the first-order one. With both terms the exact
        model is within 0.2 % of a geometrically exact beam at 15 %
        deflection (docs/model_reference.md); ``foreshortening=False,
        curvature=False`` is the exact kinetic energy of the linear beam.
    **paper_names : float
        The paper's flat names, counting links from 1: ``l1``, ``rho2``, ``EI1``,
        ``zeta2``, ``Jh1``, ``mh2``, ``viscous1``, ``coulomb2``, ... They override
        the fields of the links they name.

    Raises
    ------
    ValueError
        If a field is of the wrong type, NaN or infinite, or out of range, or
        a name is unknown. The message names the field and the value.

    Examples
    --------
    >>> from flexctl import ArmParameters
    >>> p = ArmParameters()
    >>> p.l1, p.links[0].length, p.mp, p.n_modes
    (0.5, 0.5, 0.1, 2)
    >>> heavier = p.replace(mp=0.2)
    >>> ArmParameters.from_json(heavier.to_json()) == heavier
    True
    >>> ArmParameters(EI1=-1.0)
    Traceback (most recent call last):
    ...
    ValueError: ArmParameters.EI1 must be > 0, got -1.0 (EI1 is links[0].EI: the paper's names count links from 1)

    Per link, counting from 0 like the signals (``theta[0]``, ``tau[0]``):
    `links` is that access, ``p.links[i]`` the `LinkParameters` of link i
    (there is no second spelling such as ``p.link[i]``):

    >>> p.links[0].EI == p.EI1, p.links[1].length == p.l2, p.links[1].hub_mass == p.mh2
    (True, True, True)
    >>> [link.EI for link in p.replace(EI2=0.9).links]
    [1.0, 0.9]
    >>> p.EI3
    Traceback (most recent call last):
    ...
    AttributeError: ArmParameters has no attribute 'EI3' (a 2-link arm: the paper's names count links from 1 to 2; links[i] counts from 0 to 1)
    >>> three = ArmParameters(n_links=3)
    >>> three.n_links, three.EI3, three.field_names()[:3]
    (3, 1.0, ['l1', 'l2', 'l3'])
    >>> ArmParameters(n_modes=(2, 3)).n_modes
    (2, 3)
    >>> ArmParameters(model="exact", foreshortening=True).to_dict()["foreshortening"]
    True
    >>> ArmParameters(model="first_order", foreshortening=True)
    Traceback (most recent call last):
    ...
    ValueError: ArmParameters.foreshortening = True needs model='exact', got model='first_order'
    """

    links: tuple[LinkParameters, ...]
    mp: float
    Jp: float
    coulomb_velocity: float
    model: str
    foreshortening: bool
    curvature: bool

    def __init__(self, links: Sequence[LinkParameters] | None = None, *, n_links: int | None = None,
                 n_modes: int | Sequence[int] | None = None, mp: float = 0.1, Jp: float = 5e-4,
                 coulomb_velocity: float = 0.01, model: str | None = None,
                 foreshortening: bool | None = None, curvature: bool | None = None,
                 **paper_names: Any) -> None:
        links = self._chain(links, n_links, paper_names)
        links = self._with_modes(links, n_modes)
        links = self._with_paper_names(links, paper_names)
        set_ = object.__setattr__
        set_(self, "links", links)
        given = {"mp": mp, "Jp": Jp, "coulomb_velocity": coulomb_velocity}
        for name, (rule, _) in _ARM_FIELDS.items():
            set_(self, name, _check("ArmParameters", name, given[name], rule))
        if model is None:
            model = "exact"
        if model not in MODELS:
            raise ValueError(f"ArmParameters.model must be one of {MODELS}, got {model!r}")
        if model == "first_order" and len(links) != 2:
            raise ValueError(f"ArmParameters.model = 'first_order' is the paper's two-link closed form; "
                             f"a {len(links)}-link arm needs model='exact'")
        set_(self, "model", model)
        for name, flag in (("foreshortening", foreshortening), ("curvature", curvature)):
            if flag is None:
                flag = model == "exact"
            if not isinstance(flag, (bool, np.bool_)):
                raise ValueError(f"ArmParameters.{name} must be a bool, got {flag!r}")
            if flag and model != "exact":
                raise ValueError(f"ArmParameters.{name} = True needs model='exact', got model={model!r}")
            set_(self, name, bool(flag))

    # -- construction helpers ------------------------------------------------
    @staticmethod
    def _chain(links: Sequence[LinkParameters] | None, n_links: int | None,
               paper_names: dict[str, Any]) -> tuple[LinkParameters, ...]:
        if links is not None:
            if n_links is not None:
                raise ValueError("ArmParameters: give links or n_links, not both")
            links = tuple(links)
            for i, link in enumerate(links):
                if not isinstance(link, LinkParameters):
                    raise ValueError(f"ArmParameters.links[{i}] must be LinkParameters, got {type(link).__name__}")
        else:
            # unknown names are refused by _with_paper_names, with the same message
            matches = [_INDEXED.match(key) for key in paper_names]
            highest = max((int(m.group(2)) for m in matches if m is not None), default=0)
            if n_links is None:
                n_links = max(2, highest)
            if isinstance(n_links, bool) or not isinstance(n_links, (int, np.integer)):
                raise ValueError(f"ArmParameters.n_links must be an int, got {n_links!r}")
            links = (_PAPER_LINK0,) + (_PAPER_LINK,) * (int(n_links) - 1)
        if not 1 <= len(links) <= MAX_LINKS:
            raise ValueError(f"ArmParameters.n_links must be from 1 to {MAX_LINKS}, got {len(links)}")
        return links

    @staticmethod
    def _with_modes(links: tuple[LinkParameters, ...], n_modes: Any) -> tuple[LinkParameters, ...]:
        if n_modes is None:
            return links
        if isinstance(n_modes, (list, tuple, np.ndarray)):
            if len(n_modes) != len(links):
                raise ValueError(f"ArmParameters.n_modes must give one count per link ({len(links)}), "
                                 f"got {list(n_modes)!r}")
            counts = [_check_modes(f"ArmParameters.n_modes[{i}]", n) for i, n in enumerate(n_modes)]
        else:
            counts = [_check_modes("ArmParameters.n_modes", n_modes)] * len(links)
        return tuple(link.replace(n_modes=n) for link, n in zip(links, counts))

    @staticmethod
    def _with_paper_names(links: tuple[LinkParameters, ...], paper: dict[str, Any]) -> tuple[LinkParameters, ...]:
        per_link: dict[int, dict[str, Any]] = {}
        for key, value in paper.items():
            m = _INDEXED.match(key)
            if m is None or m.group(1) == "m" or int(m.group(2)) > len(links):
                raise ValueError(f"ArmParameters has no field(s) {[key]}{_paper_index_note(key, len(links))}")
            per_link.setdefault(int(m.group(2)) - 1, {})[_PAPER_TO_LINK[m.group(1)]] = (key, value)
        out = list(links)
        for i, changes in per_link.items():
            try:
                out[i] = out[i].replace(**{name: v for name, (_, v) in changes.items()})
            except ValueError as exc:
                msg = str(exc)
                for name, (key, _) in changes.items():
                    if f"LinkParameters.{name} " in msg:
                        msg = (msg.replace(f"LinkParameters.{name} ", f"ArmParameters.{key} ")
                               + f" ({key} is links[{i}].{name}: the paper's names count links from 1)")
                raise ValueError(msg) from None
        return tuple(out)

    @classmethod
    def uniform(cls, n_links: int, link: LinkParameters | None = None, **arm: Any) -> "ArmParameters":
        """An arm of `n_links` identical links (link 0's hub mass has no effect).

        Examples
        --------
        >>> from flexctl import ArmParameters
        >>> ArmParameters.uniform(3, model="exact").l3
        0.5
        """
        link = _PAPER_LINK if link is None else link
        return cls(links=(link,) * n_links, **arm)

    # -- derived quantities ------------------------------------------------
    @property
    def n_links(self) -> int:
        """Number of links (and joints)."""
        return len(self.links)

    @property
    def modes_per_link(self) -> tuple[int, ...]:
        """Assumed modes of each link."""
        return tuple(link.n_modes for link in self.links)

    @property
    def n_modes(self) -> int | tuple[int, ...]:
        """Modes per link: an int when every link has the same count, else a tuple."""
        counts = self.modes_per_link
        return counts[0] if len(set(counts)) == 1 else counts

    @property
    def n_delta(self) -> int:
        """Number of modal coordinates, all links together."""
        return sum(self.modes_per_link)

    def __getattr__(self, name: str) -> Any:
        m = _INDEXED.match(name)
        links = self.__dict__.get("links")
        if m is None or links is None or int(m.group(2)) > len(links):
            note = _paper_index_note(name, len(links)) if links is not None else ""
            raise AttributeError(f"ArmParameters has no attribute {name!r}{note}")
        link = links[int(m.group(2)) - 1]
        return link.mass if m.group(1) == "m" else getattr(link, _PAPER_TO_LINK[m.group(1)])

    def field_names(self) -> list[str]:
        """The flat names of this arm's scalar parameters, paper style (``n_modes`` and ``model`` aside).

        For the two-link arm: ``l1, l2, rho1, rho2, EI1, EI2, zeta1, zeta2, Jh1, Jh2,
        mh2, mp, Jp, viscous1, viscous2, coulomb1, coulomb2, coulomb_velocity``.
        """
        return self.flat_names(self.n_links)

    @staticmethod
    def flat_names(n_links: int = 2) -> list[str]:
        """`field_names` of an arm of `n_links` links."""
        k = range(1, n_links + 1)
        names = [f"{p}{i}" for p in ("l", "rho", "EI", "zeta", "Jh") for i in k]
        names += [f"mh{i}" for i in k if i > 1] + ["mp", "Jp"]
        names += [f"{p}{i}" for p in ("viscous", "coulomb") for i in k] + ["coulomb_velocity"]
        return names

    # -- conversions ---------------------------------------------------------
    def replace(self, **changes: Any) -> "ArmParameters":
        """Return a validated copy with some fields changed (flat names, links, n_modes, model,
        foreshortening or curvature). A change of ``model`` takes that model's defaults for
        ``foreshortening`` and ``curvature`` unless they are given too.

        Examples
        --------
        >>> from flexctl import ArmParameters
        >>> p = ArmParameters().replace(model="first_order")
        >>> p.model, p.foreshortening, p.curvature
        ('first_order', False, False)
        """
        if "n_links" in changes:
            raise ValueError("ArmParameters.replace cannot change n_links; build a new ArmParameters")
        kw: dict[str, Any] = {"links": self.links, "mp": self.mp, "Jp": self.Jp,
                              "coulomb_velocity": self.coulomb_velocity, "model": self.model,
                              "foreshortening": self.foreshortening, "curvature": self.curvature}
        if changes.get("model", self.model) != self.model:
            kw["foreshortening"] = kw["curvature"] = None      # the new model's defaults
        kw.update(changes)
        return ArmParameters(**kw)

    def to_dict(self) -> dict[str, Any]:
        """The parameters as a plain, JSON-ready dict of flat names (plus ``n_modes`` and ``model``,
        and, for the exact model, ``foreshortening`` and ``curvature``)."""
        out: dict[str, Any] = {name: getattr(self, name) for name in self.field_names()}
        n = self.n_modes
        out["n_modes"] = n if isinstance(n, int) else list(n)
        out["model"] = self.model
        if self.model == "exact":
            out["foreshortening"], out["curvature"] = self.foreshortening, self.curvature
        if self.links[0].hub_mass != _PAPER_LINK0.hub_mass:
            out["mh1"] = self.links[0].hub_mass
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "ArmParameters":
        """Build from a dict of flat names (see `to_dict`); unknown keys raise `ValueError`.

        A dict without ``model`` is a file of before the exact model: a
        two-link arm then loads as the paper's first-order model, as it was
        written.
        """
        if not isinstance(data, dict):
            raise ValueError(f"ArmParameters.from_dict expects a dict, got {type(data).__name__}")
        data = dict(data)
        if "model" not in data and "links" not in data and data.get("n_links", 2) == 2 and not any(
                (m := _INDEXED.match(str(k))) is not None and int(m.group(2)) > 2 for k in data):
            data["model"] = "first_order"
        if "links" in data:
            raw = data.pop("links")
            if not isinstance(raw, (list, tuple)):
                raise ValueError(f"ArmParameters.links must be a list, got {type(raw).__name__}")
            data["links"] = [r if isinstance(r, LinkParameters) else _link_from_dict(i, r)
                             for i, r in enumerate(raw)]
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

    def __repr__(self) -> str:
        shown = ", ".join(f"{k}={v!r}" for k, v in self.to_dict().items())
        return f"ArmParameters({shown})"


def _link_from_dict(i: int, raw: Any) -> LinkParameters:
    if not isinstance(raw, dict):
        raise ValueError(f"ArmParameters.links[{i}] must be a dict, got {type(raw).__name__}")
    unknown = set(raw) - {f.name for f in fields(LinkParameters)}
    if unknown:
        raise ValueError(f"ArmParameters.links[{i}] has no field(s) {sorted(unknown)}")
    return LinkParameters(**raw)


UNITS.update({name: unit_of(name) for name in ArmParameters.flat_names(2) + ["n_modes"]})


def check_angle(value: float, name: str = "theta2") -> float:
    """`value` as a finite float angle [rad]; ValueError naming `name` and the value otherwise.

    Examples
    --------
    >>> from flexctl.model.params import check_angle
    >>> check_angle(0.5)
    0.5
    """
    try:
        angle = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real number, got {value!r}") from None
    if not np.isfinite(angle):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return angle


def elbow_angles(theta: Any, n_links: int, theta2: Any = 0.0) -> Any:
    """The ``theta2`` (the elbow angles ``theta[1..n-1]``) that 0-based joint angles `theta` give.

    ``theta2=`` (of `flexctl.controllers.composite.fast_gain`, `composite_smc`,
    `flexctl.shaping.modal_shaper`) counts joints from 1, the paper's way: it
    is ``theta[1]``. Their ``theta=`` counts from 0, as the signals do. The
    shoulder ``theta[0]`` does not change a planar arm's modes: unused.

    Parameters
    ----------
    theta : array_like, shape (n_links,) or (m, n_links)
        One configuration, or m configurations, of every joint [rad].
    n_links : int
        Number of joints n (>= 2).
    theta2 : object
        The ``theta2`` given beside `theta` (0.0: not given).

    Returns
    -------
    float or numpy.ndarray
        Two joints: ``theta[1]`` (a float), or (m,) for m configurations;
        n joints: ``theta[1:]``, (n-1,) or (m, n-1).

    Examples
    --------
    >>> from flexctl.model.params import elbow_angles
    >>> elbow_angles([0.0, 0.3], 2), elbow_angles([[0.0, 0.1], [0.5, 0.2]], 2).tolist()
    (0.3, [0.1, 0.2])
    >>> elbow_angles([0.0, 0.3, -0.2], 3).tolist()
    [0.3, -0.2]
    >>> elbow_angles([0.0, 0.3], 2, theta2=0.3)
    Traceback (most recent call last):
    ...
    ValueError: give theta (joint angles counting from 0) or theta2 (theta[1]), not both; got theta = [0.0, 0.3], theta2 = 0.3
    """
    if not (isinstance(theta2, (int, float)) and not isinstance(theta2, bool) and theta2 == 0.0):
        raise ValueError(f"give theta (joint angles counting from 0) or theta2 (theta[1]), not both; "
                         f"got theta = {theta!r}, theta2 = {theta2!r}")
    try:
        th = np.asarray(theta, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"theta must be {n_links} joint angles (counting from 0), got {theta!r}") from None
    if th.ndim not in (1, 2) or th.shape[-1] != n_links or n_links < 2 or not np.all(np.isfinite(th)):
        raise ValueError(f"theta must be finite joint angles theta[0..{n_links - 1}] of shape ({n_links},) "
                         f"or (m, {n_links}), got {theta!r}")
    if n_links == 2:
        return float(th[1]) if th.ndim == 1 else th[:, 1].copy()
    return th[..., 1:].copy()
