"""The variable table that the C headers and the model descriptions share.

Every FMU and the closed-loop engine compile ``fmu/arm_model.c`` with a
generated ``arm_config.h`` (`flexctl.native.codegen`) whose value-reference
blocks, tunable parameters, solver settings and log categories are those of
this table; the FMUs' ``modelDescription.xml`` (`flexctl.fmi.description`)
lists the same variables. The names come from `flexctl.plant.plant_signals`,
the table that names the python-control block's signals, so that the block,
the C model and the XML cannot drift.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np

from ..model.arm import FlexibleArm
from ..model.params import ArmParameters, unit_of
from ..model.signal_table import plant_signals
from .toolchain import BuildError

__all__ = ["Variable", "Layout", "plant_layout", "tunable", "TUNABLE", "SOLVER_SETTINGS", "DEFAULT_TOLERANCE",
           "LOG_CATEGORIES", "nominal_values", "constant_fields", "field_doc", "arm_parameters"]

_TUNABLE_RULES: dict[str, tuple[float, bool, float, bool]] = {
    "zeta": (0.0, False, 1.0, True),
    "viscous": (0.0, False, float("inf"), False),
    "coulomb": (0.0, False, float("inf"), False),
}


def tunable(n_links: int = 2) -> dict[str, tuple[float, bool, float, bool]]:
    """Tunable parameters of an arm of `n_links` links, in C order (``ARM_P_*``).

    field -> (lower bound, lower strict, upper bound, upper strict), the bounds
    of `ArmParameters`: ``zeta1..n, viscous1..n, coulomb1..n,
    coulomb_velocity``.

    Examples
    --------
    >>> from flexctl.fmu import tunable
    >>> list(tunable(3))[:4], list(tunable(3))[-1]
    (['zeta1', 'zeta2', 'zeta3', 'viscous1'], 'coulomb_velocity')
    """
    out = {f"{base}{i + 1}": rule for base, rule in _TUNABLE_RULES.items() for i in range(n_links)}
    out["coulomb_velocity"] = (0.0, True, float("inf"), False)
    return out


#: Tunable parameters of the two-link arm: field -> (lower bound, lower strict, upper bound, upper
#: strict). The bounds are those of `ArmParameters` (tests hold them to it). `tunable` for n links.
TUNABLE: dict[str, tuple[float, bool, float, bool]] = tunable(2)

#: Integrator settings: name -> (start value, unit, description).
SOLVER_SETTINGS: dict[str, tuple[float, str, str]] = {
    "solver_atol": (1e-10, "", "absolute error tolerance of the Dormand-Prince 5(4) integrator, all states"),
    "solver_h_max": (1e-2, "s", "largest internal integration step"),
}
DEFAULT_TOLERANCE = 1e-9     # relative tolerance; the FMI experiment tolerance overrides it


LOG_CATEGORIES: dict[str, str] = {
    "logStatusWarning": "warnings",
    "logStatusError": "errors: rejected calls, invalid values, model failures (also sent with logging off)",
    "logStatusFatal": "fatal errors",
    "logCalls": "a trace of the FMI calls",
    "logSolver": "integrator statistics after every communication step",
}


@dataclass(frozen=True)
class Variable:
    """One scalar variable of the FMU's model description.

    ``derivative`` is the name of the state whose time derivative this is;
    ``nominal`` the scale of a state or state derivative (`nominal_values`).
    """

    name: str
    vr: int
    causality: str
    variability: str
    initial: str | None
    start: float | None
    unit: str
    description: str
    derivative: str | None = None
    nominal: float | None = None


@dataclass(frozen=True)
class Layout:
    """Value-reference blocks, shared by the C header and the XML.

    ``variables`` in value-reference order, ``blocks`` maps a block (``"STATE"``,
    ``"INPUT"``, ...) to its first value reference and its count, and
    ``extra_output_index`` gives, for each output that is not a state, its
    index in the plant outputs.
    """

    variables: tuple[Variable, ...]
    blocks: dict[str, tuple[int, int]]   # block -> (first vr, count)
    extra_output_index: tuple[int, ...]  # for each non-state output: its index in the plant outputs



def _der_unit(unit: str) -> str:
    return unit[:-2] + "/s2" if unit.endswith("/s") else unit + "/s"


def _expected_plant_layout(modes_per_link: Sequence[int]) -> tuple[list[str], list[str]]:
    """The state and output order that fmu/arm_model.c implements."""
    nl, nd = len(modes_per_link), sum(modes_per_link)
    vec = lambda base, n: [f"{base}[{i}]" for i in range(n)]  # noqa: E731
    states = vec("theta", nl) + vec("delta", nd) + vec("dtheta", nl) + vec("ddelta", nd)
    outputs = (vec("theta", nl) + vec("dtheta", nl) + vec("delta", nd) + vec("ddelta", nd)
               + vec("tip", 2) + vec("tip_angle", nl) + vec("tip_deflection", nl))
    return states, outputs


def nominal_values(params: ArmParameters | None = None) -> dict[str, float]:
    """Nominal values (scales) of the states and state derivatives, from the physics.

    - ``theta[i]``: 1 rad, ``dtheta[i]``: 1 rad/s, ``der(dtheta[i])``:
      1 rad/s2 -- the rigid-body scale (the paper's move is 0.5 rad in 3 s).
    - ``delta[j]`` (mode j of link i): the quasi-static modal deflection
      under a joint acceleration of 1 rad/s2 at both joints,
      ``sum_k |A0[j, k]| / (m_i omega_ij^2)``. ``A0[j, k]`` is the
      inertial coupling of the mode shape with the rigid motion of joint k
      (the mode-shape scale; for the exact model ``B(0)[j, k]``),
      ``m_i omega_ij^2`` the modal stiffness ``K_jj``.
    - ``ddelta[j]`` and ``der(delta[j])``: ``omega_ij`` times that,
      ``der(ddelta[j])``: ``omega_ij^2`` times that (harmonic motion at the
      clamped-mass frequency).

    Values are rounded to two significant digits: a nominal is a scale.

    Examples
    --------
    >>> from flexctl.fmu import nominal_values
    >>> nom = nominal_values()
    >>> nom["theta[0]"], nom["delta[0]"], nom["delta[3]"], nom["der(ddelta[0])"]
    (1.0, 0.38, 3.7e-05, 3.4)
    """
    p = arm_parameters(params)
    arm = FlexibleArm(p)
    nq, nl = arm.n_q, arm.n_links
    omega = np.concatenate([lm.omega for lm in arm.link_modes])
    coupling = arm.A0 if arm.model == "first_order" else arm.mass_matrix(np.zeros(nq))
    static = np.abs(coupling[nl:, :nl]).sum(axis=1) / np.diag(arm.K)[nl:]
    r = lambda v: float(f"{v:.2g}")  # noqa: E731
    scale = ([1.0] * nl + [r(d) for d in static]            # q
             + [1.0] * nl + [r(w * d) for w, d in zip(omega, static)])  # dq
    der = scale[nq:] + [1.0] * nl + [r(w * w * d) for w, d in zip(omega, static)]
    states = plant_signals(p.n_modes, nl).names("states")
    out = dict(zip(states, scale))
    out.update({f"der({s})": v for s, v in zip(states, der)})
    return out



def plant_layout(p: ArmParameters) -> Layout:
    """The plant's variables and value-reference blocks (the same in FMI 2 and FMI 3).

    The states, inputs, other outputs, the state derivatives ``der(...)``,
    the tunable parameters, the solver settings, the build-time constants
    and the independent variable ``time``, in that order.

    Raises
    ------
    BuildError
        If `flexctl.plant.plant_signals` no longer matches the state and
        output order of ``fmu/arm_model.c``.

    Examples
    --------
    >>> from flexctl import ArmParameters
    >>> from flexctl.native.variables import plant_layout
    >>> lay = plant_layout(ArmParameters())
    >>> lay.blocks["STATE"], lay.blocks["INPUT"], lay.extra_output_index
    ((0, 12), (12, 4), (12, 13, 14, 15, 16, 17))
    """
    sig = plant_signals(p.n_modes, p.n_links)
    states, outputs = sig.names("states"), sig.names("outputs")
    exp_states, exp_outputs = _expected_plant_layout(p.modes_per_link)
    if states != exp_states or outputs != exp_outputs:
        raise BuildError("flexctl.fmu: plant_signals() no longer matches the state/output layout of "
                         "fmu/arm_model.c (arm_rhs, arm_outputs); update both together")
    out_by_name = {s.name: s for s in sig.outputs}
    nominal = nominal_values(p)
    variables: list[Variable] = []
    blocks: dict[str, tuple[int, int]] = {}

    def block(name: str, items: list[Variable]) -> None:
        blocks[name] = (len(variables), len(items))
        variables.extend(items)

    vr = lambda: len(variables) + len(pending)  # noqa: E731
    pending: list[Variable] = []

    def add(**kw: Any) -> None:
        pending.append(Variable(vr=vr(), **kw))

    def flush(name: str) -> None:
        block(name, list(pending))
        pending.clear()

    for s in sig.states:
        add(name=s.name, causality="output", variability="continuous", initial="exact", start=0.0,
            unit=s.unit, description=out_by_name[s.name].description, nominal=nominal[s.name])
    flush("STATE")
    for s in sig.inputs:
        add(name=s.name, causality="input", variability="continuous", initial=None, start=0.0,
            unit=s.unit, description=s.description)
    flush("INPUT")
    extra = [s for s in sig.outputs if s.name not in set(states)]
    for s in extra:
        add(name=s.name, causality="output", variability="continuous", initial="calculated", start=None,
            unit=s.unit, description=s.description)
    flush("OUTPUT")
    for s in sig.states:
        add(name=f"der({s.name})", causality="local", variability="continuous", initial="calculated",
            start=None, unit=_der_unit(s.unit), description=f"time derivative of {s.name}",
            derivative=s.name, nominal=nominal[f"der({s.name})"])
    flush("DERIVATIVE")
    for f in tunable(p.n_links):
        add(name=f, causality="parameter", variability="tunable", initial="exact", start=getattr(p, f),
            unit=unit_of(f), description=field_doc(f))
    flush("PARAM")
    for name, (start, unit, doc) in SOLVER_SETTINGS.items():
        add(name=name, causality="parameter", variability="tunable", initial="exact", start=start,
            unit=unit, description=doc)
    flush("SOLVER")
    for f in constant_fields(p.n_links):
        add(name=f, causality="local", variability="constant", initial="exact", start=getattr(p, f),
            unit=unit_of(f), description=field_doc(f) + " (fixed when the FMU was built)")
    flush("CONST")
    add(name="time", causality="independent", variability="continuous", initial=None, start=None,
        unit="s", description="simulation time")
    flush("TIME")
    return Layout(tuple(variables), blocks, tuple(outputs.index(s.name) for s in extra))




def constant_fields(n_links: int = 2) -> list[str]:
    """The parameters fixed at build time (every flat field of `ArmParameters` but the tunable ones).

    Examples
    --------
    >>> from flexctl.native.variables import constant_fields
    >>> constant_fields()[:3], constant_fields()[-1]
    (['l1', 'l2', 'rho1'], 'Jp')
    """
    return [f for f in ArmParameters.flat_names(n_links) if f not in tunable(n_links)]


_FIELD_DOCS = {"l": "length of link {}", "rho": "linear density of link {}", "EI": "flexural rigidity of link {}",
               "zeta": "modal damping ratio of link {}", "Jh": "hub inertia of joint {}", "mh": "mass of hub {}",
               "viscous": "viscous friction of joint {}", "coulomb": "Coulomb friction of joint {}"}


def field_doc(name: str) -> str:
    """The description of a parameter field in the model description.

    Examples
    --------
    >>> from flexctl.native.variables import field_doc
    >>> field_doc("EI2"), field_doc("Jh3")
    ('flexural rigidity of link 2', 'hub inertia of joint 3')
    """
    doc = {
        "l1": "length of link 1", "l2": "length of link 2",
        "rho1": "linear density of link 1", "rho2": "linear density of link 2",
        "EI1": "flexural rigidity of link 1", "EI2": "flexural rigidity of link 2",
        "zeta1": "modal damping ratio of link 1", "zeta2": "modal damping ratio of link 2",
        "Jh1": "hub inertia of joint 1", "Jh2": "hub inertia of joint 2", "mh2": "mass of hub 2",
        "mp": "payload mass", "Jp": "payload inertia",
        "viscous1": "viscous friction of joint 1", "viscous2": "viscous friction of joint 2",
        "coulomb1": "Coulomb friction of joint 1", "coulomb2": "Coulomb friction of joint 2",
        "coulomb_velocity": "velocity scale of the smooth Coulomb law",
    }
    if name in doc:
        return doc[name]
    m = re.fullmatch(r"([A-Za-z]+?)(\d+)", name)
    return _FIELD_DOCS[m.group(1)].format(m.group(2)) if m and m.group(1) in _FIELD_DOCS else name


def arm_parameters(params: ArmParameters | Mapping[str, Any] | None) -> ArmParameters:
    """`params` as `ArmParameters`: the default arm for None, `ArmParameters.from_dict` for a dict.

    Raises
    ------
    ValueError
        For anything else (the message names ``params`` and the type given).

    Examples
    --------
    >>> from flexctl.native.variables import arm_parameters
    >>> arm_parameters({"mp": 0.2}).mp
    0.2
    """
    if params is None:
        return ArmParameters()
    if isinstance(params, ArmParameters):
        return params
    if isinstance(params, Mapping):
        return ArmParameters.from_dict(dict(params))
    raise ValueError(f"flexctl.fmu: params must be ArmParameters, a dict or None, got {type(params).__name__}")

