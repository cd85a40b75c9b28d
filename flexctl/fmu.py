"""Build the plant as a native FMU (FMI 2.0 or FMI 3.0, Co-Simulation and Model Exchange).

The C sources in ``fmu/`` are the C twin of `flexctl.arm` (see
``fmu/arm_model.h``). This module computes everything that depends on the
physical parameters in Python -- the mode data and the constant matrices
``A0``, ``A1``, ``G``, ``K`` of `flexctl.FlexibleArm` -- and bakes it into two
generated headers, ``arm_config.h`` (sizes, value references, log
categories) and ``arm_data.h`` (numbers). ``modelDescription.xml`` is
generated from `flexctl.plant.plant_signals`, the same table that names the
python-control block's signals, so that the two cannot drift.

Tunable in the FMU (``causality="parameter"``, ``variability="tunable"``):
the damping ratios ``zeta1``, ``zeta2`` and the joint friction
``viscous1``, ``viscous2``, ``coulomb1``, ``coulomb2``, ``coulomb_velocity``,
plus the integrator settings ``solver_atol`` and ``solver_h_max`` (the
relative tolerance is the FMI experiment tolerance). Everything that
changes the modes (lengths, densities, rigidities, hub and payload masses and
inertias, ``n_modes``) is fixed at build time; those values can be read
from the FMU (``causality="local"``, ``variability="constant"``) but not set.

Command line::

    python -m flexctl.fmu build [--fmi-version 2|3] [--params file.json] -o arm.fmu
"""

from __future__ import annotations

import ctypes
import hashlib
import itertools
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
import uuid
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from ._deprecate import renamed_keywords
from .model.arm import MAX_TIP_DEFLECTION_RATIO, FlexibleArm
from .model.params import ArmParameters, unit_of
from .blocks.plant import plant_signals

__all__ = [
    "BuildError",
    "MODEL_IDENTIFIER",
    "TUNABLE",
    "SOLVER_SETTINGS",
    "DEFAULT_TOLERANCE",
    "Variable",
    "Dependencies",
    "model_variables",
    "model_dependencies",
    "reference_result",
    "LS_REF_DIR",
    "nominal_values",
    "source_dir",
    "source_date_epoch",
    "fmi_headers_dir",
    "build",
    "build_controller",
    "build_ssp",
    "controller_inputs",
    "CONTROLLERS",
    "arm_data_parts",
    "tunable",
    "model_headers",
    "require_compiler",
    "ModelProbe",
    "main",
]

MODEL_IDENTIFIER = "flexarm"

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
DEFAULT_STEP_SIZE = 1e-3     # DefaultExperiment stepSize (communication step) [s]
DEFAULT_STOP_TIME = 10.0     # DefaultExperiment stopTime [s]

LOG_CATEGORIES: dict[str, str] = {
    "logStatusWarning": "warnings",
    "logStatusError": "errors: rejected calls, invalid values, model failures (also sent with logging off)",
    "logStatusFatal": "fatal errors",
    "logCalls": "a trace of the FMI calls",
    "logSolver": "integrator statistics after every communication step",
}

_STATIC_SOURCES = ("arm_model.h", "arm_model.c", "arm_solver.h", "arm_solver.c",
                   "arm_instance.h", "fmi_common.c", "arm_instance.c")
_FMI_HEADERS = {2: ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h"),
                3: ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h")}
_PLATFORM_DIR = {2: "linux64", 3: "x86_64-linux"}
CFLAGS = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-fPIC", "-fvisibility=hidden", "-O2")

# SI base-unit exponents of every unit the model description uses.
_BASE_UNITS: dict[str, dict[str, int]] = {
    "1": {}, "s": {"s": 1},
    "rad": {"rad": 1}, "rad/s": {"rad": 1, "s": -1}, "rad/s2": {"rad": 1, "s": -2},
    "m": {"m": 1}, "m/s": {"m": 1, "s": -1}, "m/s2": {"m": 1, "s": -2},
    "kg": {"kg": 1}, "kg/m": {"kg": 1, "m": -1}, "kg.m2": {"kg": 1, "m": 2},
    "N.m": {"kg": 1, "m": 2, "s": -2}, "N.m2": {"kg": 1, "m": 3, "s": -2},
    "N.m.s/rad": {"kg": 1, "m": 2, "s": -1, "rad": -1},
}


# Declared types: unit -> type name (= quantity), the same in FMI 2 and FMI 3.
_QUANTITIES: dict[str, str] = {
    "s": "Time", "rad": "Angle", "rad/s": "AngularVelocity", "rad/s2": "AngularAcceleration",
    "m": "Length", "m/s": "Velocity", "m/s2": "Acceleration", "kg": "Mass", "kg/m": "LinearDensity",
    "kg.m2": "MomentOfInertia", "N.m": "Torque", "N.m2": "FlexuralRigidity",
    "N.m.s/rad": "RotationalDampingCoefficient",
}


class BuildError(RuntimeError):
    """The FMU could not be built (no C compiler, compiler error, missing sources)."""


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
class _Layout:
    """Value-reference blocks, shared by the C header and the XML."""

    variables: tuple[Variable, ...]
    blocks: dict[str, tuple[int, int]]   # block -> (first vr, count)
    extra_output_index: tuple[int, ...]  # for each non-state output: its index in the plant outputs


def source_dir() -> Path:
    """Directory of the C sources.

    An installed flexctl carries them as ``flexctl/fmu_src``; a source
    checkout has them in ``fmu/`` beside the package.

    Raises
    ------
    BuildError
        If the sources are not there.
    """
    here = Path(__file__).resolve().parent
    needed = _STATIC_SOURCES + ("fmi2.c", "fmi3.c")
    candidates = (here / "fmu_src", here.parent / "fmu")
    for d in candidates:
        if all((d / f).is_file() for f in needed):
            return d
    raise BuildError(f"flexctl.fmu: C sources not found in {' or '.join(map(str, candidates))} "
                     f"(need {', '.join(needed)})")


def fmi_headers_dir() -> Path:
    """Directory of the FMI 2/3 standard headers shipped with fmpy (``fmpy/c-code``)."""
    try:
        import fmpy
    except ImportError as exc:  # pragma: no cover - fmpy is a dependency
        raise BuildError(f"flexctl.fmu: fmpy is needed for the FMI headers ({exc})") from None
    d = Path(fmpy.__file__).resolve().parent / "c-code"
    if not (d / "fmi2Functions.h").is_file() or not (d / "fmi3Functions.h").is_file():
        raise BuildError(f"flexctl.fmu: FMI headers not found in {d}")
    return d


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
    p = _params(params)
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


def model_variables(params: ArmParameters | None = None, fmi_version: int = 2) -> list[Variable]:
    """The FMU's variables in model-description order.

    Parameters
    ----------
    params : ArmParameters, optional
        Physical parameters (the De Luca & Siciliano arm by default).
    fmi_version : {2, 3}
        Both versions have the same variables and value references: the
        states, inputs, other outputs, the state derivatives ``der(...)``
        (model exchange), the tunable parameters, the solver settings, the
        build-time constants and the independent variable ``time``.

    Examples
    --------
    >>> from flexctl.fmu import model_variables
    >>> v = {x.name: x for x in model_variables()}
    >>> v["tau[0]"].causality, v["tau[0]"].unit, v["zeta1"].variability, v["mp"].variability
    ('input', 'N.m', 'tunable', 'constant')
    >>> v["der(dtheta[0])"].unit
    'rad/s2'
    """
    return list(_layout(_params(params), _version(fmi_version)).variables)


def _layout(p: ArmParameters, fmi_version: int) -> _Layout:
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
            unit=unit_of(f), description=_field_doc(f))
    flush("PARAM")
    for name, (start, unit, doc) in SOLVER_SETTINGS.items():
        add(name=name, causality="parameter", variability="tunable", initial="exact", start=start,
            unit=unit, description=doc)
    flush("SOLVER")
    for f in _constant_fields(p.n_links):
        add(name=f, causality="local", variability="constant", initial="exact", start=getattr(p, f),
            unit=unit_of(f), description=_field_doc(f) + " (fixed when the FMU was built)")
    flush("CONST")
    add(name="time", causality="independent", variability="continuous", initial=None, start=None,
        unit="s", description="simulation time")
    flush("TIME")
    return _Layout(tuple(variables), blocks, tuple(outputs.index(s.name) for s in extra))


@dataclass(frozen=True)
class Dependencies:
    """Which knowns each unknown of the FMU depends on, by variable name.

    ``outputs`` and ``derivatives`` hold after initialization (FMI 2
    ``<Outputs>`` / ``<Derivatives>``, FMI 3 ``<Output>`` /
    ``<ContinuousStateDerivative>``), ``initial_unknowns`` in initialization
    mode (``<InitialUnknowns>`` / ``<InitialUnknown>``). Every list is complete
    and exact: a known that is not listed has an identically zero partial
    derivative.
    """

    outputs: dict[str, list[str]]
    derivatives: dict[str, list[str]]
    initial_unknowns: dict[str, list[str]]


def model_dependencies(params: ArmParameters | None = None, fmi_version: int = 2) -> Dependencies:
    """The dependency lists of the FMU's model structure, derived from the model.

    The sparsity is read off the equations of motion
    ``B(q) q'' = Q (tau + d) - h(q, q') - D q' - K q - f(theta')`` with the
    numbers of this parameter set (`flexctl.FlexibleArm`):

    - ``B(q) = A0 + cos(theta2) A1 + sin(theta2) sum_k delta_k G_k`` depends on
      ``theta[1]`` if ``A1 != 0`` and on ``delta[k]`` if ``G_k != 0``; so do the
      Coriolis and centrifugal forces ``h``, which are quadratic in every ``q'``.
      Nothing depends on ``theta[0]`` (a planar arm without gravity).
      The exact model's ``B(q)`` (`flexctl.kinetics`, any number of links)
      depends on every coordinate but ``theta[0]`` and is full.
    - Row ``s`` of the right-hand side adds ``tau[s]``, ``d[s]`` and the
      friction of joint ``s`` (``dtheta[s]``, ``viscous``, ``coulomb``,
      ``coulomb_velocity``) for a joint, and the damping
      ``2 zeta_i m_i omega_ij ddelta[j]`` (``zeta_i``) and stiffness
      ``K_jj delta[j]`` for a mode.
    - ``q'' = B(q)^-1 (...)``: an acceleration depends on every row that is
      connected to it in the sparsity graph of ``B`` (here: all of them).
    - The outputs: ``tip_deflection[i] = sum_j phi_ij(l_i) delta_ij``,
      ``tip_angle[i] = theta[i] + tip_deflection[i] / l_i`` and the tip
      position, which also uses the tip slopes of every link but the last.

    The knowns follow the standard. FMI 2 (``fmi2ModelDescription.xsd``):
    after initialization the inputs and the states; in initialization mode
    also every variable with ``initial="exact"``, i.e. the tunable
    parameters. FMI 3 (section 2.4.8, ``<ModelStructure>``) adds the
    parameters to the knowns after initialization as well. The tunable
    parameters therefore appear in the derivatives' lists of FMI 3 and in
    the initial unknowns of both. Self-dependencies of the outputs that are
    states are listed.

    Parameters
    ----------
    params : ArmParameters, optional
        Physical parameters (the De Luca & Siciliano arm by default).
    fmi_version : {2, 3}

    Returns
    -------
    Dependencies

    Examples
    --------
    >>> from flexctl.fmu import model_dependencies
    >>> deps = model_dependencies(fmi_version=2)
    >>> deps.derivatives["der(theta[0])"]
    ['dtheta[0]']
    >>> "theta[0]" in deps.derivatives["der(dtheta[0])"], "zeta1" in deps.derivatives["der(dtheta[0])"]
    (False, False)
    >>> "zeta1" in deps.initial_unknowns["der(dtheta[0])"]
    True
    >>> deps.outputs["tip_deflection[1]"]
    ['delta[2]', 'delta[3]']
    >>> "zeta1" in model_dependencies(fmi_version=3).derivatives["der(dtheta[0])"]
    True
    """
    p = _params(params)
    version = _version(fmi_version)
    arm = FlexibleArm(p)
    lay = _layout(p, version)
    order = {v.name: v.vr for v in lay.variables}
    nl, nq = arm.n_links, arm.n_q
    states = plant_signals(p.n_modes, nl).names("states")
    qn, dqn = states[:nq], states[nq:]
    link_of = [None] * nl + [i for i, sl in enumerate(arm.link_slices) for _ in range(sl.start, sl.stop)]
    exact = arm.model == "exact"
    # coordinates B(q) depends on (the exact B: on all but theta[0], a rotation of the whole arm)
    b_dep = [j for j in range(1, nq) if exact or (j == 1 and np.any(arm.A1)) or (j >= 2 and np.any(arm.G[j - 2]))]
    # rows of the right-hand side
    rows: list[set[str]] = []
    for s in range(nq):
        deps = {qn[j] for j in b_dep} | (set(dqn) if b_dep else set())
        if s < nl:
            deps |= {f"tau[{s}]", f"d[{s}]", dqn[s], f"viscous{s + 1}", f"coulomb{s + 1}", "coulomb_velocity"}
        else:
            deps |= {dqn[s], f"zeta{link_of[s] + 1}"}
            if arm.K[s, s] != 0:
                deps.add(qn[s])
        rows.append(deps)
    if exact:
        pattern = np.ones((nq, nq), dtype=bool)
    else:
        pattern = (arm.A0 != 0) | (arm.A1 != 0) | np.any(arm.G != 0, axis=0) | np.eye(nq, dtype=bool)
    reach = pattern
    while True:  # transitive closure: the structural fill of B^-1
        nxt = (reach.astype(int) @ reach.astype(int)) > 0
        if np.array_equal(nxt, reach):
            break
        reach = nxt
    full: dict[str, set[str]] = {}
    for r in range(nq):
        full[f"der({qn[r]})"] = {dqn[r]}
        acc = {qn[j] for j in b_dep}
        for s in np.flatnonzero(reach[r]):
            acc |= rows[s]
        full[f"der({dqn[r]})"] = acc
    phi, dphi = arm._tip_phi.sum(axis=0), arm._tip_dphi.sum(axis=0)    # (n_q,): each coordinate's
    link_delta = [[qn[j] for j in range(sl.start, sl.stop) if phi[j] != 0] for sl in arm.link_slices]
    # the end effector: every joint, the tip values of every link and the tip slopes of all but the last
    tip = {qn[j] for j in range(nl)} | {qn[j] for j in range(nl, nq)
                                        if phi[j] != 0 or (dphi[j] != 0 and link_of[j] < nl - 1)}
    out: dict[str, set[str]] = {name: {name} for name in states}
    for i in range(nl):
        out[f"tip_deflection[{i}]"] = set(link_delta[i])
        out[f"tip_angle[{i}]"] = {f"theta[{i}]"} | set(link_delta[i])
    for i in (0, 1):
        out[f"tip[{i}]"] = set(tip)
    params_ = set(tunable(nl))

    def known(names: set[str], with_params: bool) -> list[str]:
        keep = {x for x in names if with_params or x not in params_}
        return sorted(keep, key=order.__getitem__)

    outputs = [v.name for v in lay.variables if v.causality == "output"]
    initial = [v.name for v in lay.variables
               if v.initial == "calculated" and (v.causality == "output" or v.derivative)]
    both = {**out, **full}
    return Dependencies(
        outputs={name: known(out[name], version == 3) for name in outputs},
        derivatives={v.name: known(full[v.name], version == 3) for v in lay.variables if v.derivative},
        initial_unknowns={name: known(both[name], True) for name in initial},
    )


def _constant_fields(n_links: int = 2) -> list[str]:
    return [f for f in ArmParameters.flat_names(n_links) if f not in tunable(n_links)]


_FIELD_DOCS = {"l": "length of link {}", "rho": "linear density of link {}", "EI": "flexural rigidity of link {}",
               "zeta": "modal damping ratio of link {}", "Jh": "hub inertia of joint {}", "mh": "mass of hub {}",
               "viscous": "viscous friction of joint {}", "coulomb": "Coulomb friction of joint {}"}


def _field_doc(name: str) -> str:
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


def _params(params: ArmParameters | Mapping[str, Any] | None) -> ArmParameters:
    if params is None:
        return ArmParameters()
    if isinstance(params, ArmParameters):
        return params
    if isinstance(params, Mapping):
        return ArmParameters.from_dict(dict(params))
    raise ValueError(f"flexctl.fmu: params must be ArmParameters, a dict or None, got {type(params).__name__}")


def _version(fmi_version: Any) -> int:
    if isinstance(fmi_version, bool) or fmi_version not in (2, 3):
        raise ValueError(f"flexctl.fmu: fmi_version must be 2 or 3, got {fmi_version!r}")
    return int(fmi_version)


# ------------------------------------------------------------------ C headers
def _c_array(name: str, values: Sequence[float] | np.ndarray, ctype: str = "double") -> str:
    vals = [repr(float(v)) if ctype == "double" else str(int(v)) for v in np.ravel(values)]
    rows = [", ".join(vals[i:i + 4]) for i in range(0, len(vals), 4)]
    return f"static const {ctype} {name}[{len(vals)}] = {{\n    " + ",\n    ".join(rows) + "\n};\n"


def _c_string(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _moment_block_defines(counts: tuple[int, ...]) -> list[str]:
    """``ARM_NDD``, ``ARM_ND3``, ``ARM_ND4`` (sum of n_i^k) and each link's offset in those blocks."""
    lines = []
    for size, offset, k in (("NDD", "SQ", 2), ("ND3", "CUBE", 3), ("ND4", "QUART", 4)):
        blocks = [n**k for n in counts]
        starts = np.cumsum([0] + blocks)[:-1]
        lines += [f"#define ARM_{size} {sum(blocks)}",
                  f"#define ARM_LINK_{offset}_OFFSET {{" + ", ".join(str(int(o)) for o in starts) + "}"]
    return lines


def _config_header(p: ArmParameters, lay: _Layout, guid: str) -> str:
    counts, nl = p.modes_per_link, p.n_links
    nd, nq = sum(counts), p.n_links + sum(counts)
    offsets = np.cumsum((nl,) + counts)[:-1]
    uniform = len(set(counts)) == 1
    b = lay.blocks
    lines = [
        "/* arm_config.h -- generated by flexctl.fmu; do not edit. Sizes, value references",
        " * and log categories of this build (see flexctl/fmu.py). */",
        "#ifndef ARM_CONFIG_H", "#define ARM_CONFIG_H", "",
        "/* strict C99 <math.h> has no M_PI (POSIX and MSVC's _USE_MATH_DEFINES do) */",
        "#ifndef M_PI", "#define M_PI 3.14159265358979323846", "#endif", "",
        f"#define ARM_GUID {_c_string(guid)}",
        "/* modes per link: ARM_N_MODES if every link has as many, else 0 */",
        f"#define ARM_N_MODES {counts[0] if uniform else 0}",
        f"#define ARM_NQ {nq}", f"#define ARM_NL {nl}", f"#define ARM_ND {nd}",
        f"#define ARM_NX {2 * nq}", f"#define ARM_NU {2 * nl}",
        f"#define ARM_NY {len(plant_signals(p.n_modes, nl).outputs)}",
        "/* modes of each link, and the index in q of each link's first modal coordinate */",
        "#define ARM_LINK_MODES {" + ", ".join(map(str, counts)) + "}",
        "#define ARM_LINK_OFFSET {" + ", ".join(str(int(o)) for o in offsets) + "}",
        "/* the blocks of n_i^2, n_i^3 and n_i^4 entries of the moment tables (foreshortening, curvature) */",
        *_moment_block_defines(counts),
        f"#define ARM_NYE {b['OUTPUT'][1]}",
        "#define ARM_OUTPUT_EXTRA_INDEX {" + ", ".join(map(str, lay.extra_output_index)) + "}", "",
        "/* value-reference blocks */",
        f"#define ARM_VR_STATE {b['STATE'][0]}", f"#define ARM_VR_INPUT {b['INPUT'][0]}",
        f"#define ARM_VR_OUTPUT {b['OUTPUT'][0]}",
    ]
    # FMI 2 declares the derivatives, FMI 3 the time (blocks of size 0 otherwise).
    der0 = b["DERIVATIVE"][0]
    lines += [f"#define ARM_VR_DERIVATIVE {der0}", f"#define ARM_N_DER {b['DERIVATIVE'][1]}",
              f"#define ARM_VR_PARAM {b['PARAM'][0]}", f"#define ARM_NP {b['PARAM'][1]}"]
    lines += [f"#define ARM_P_{f} {k}" for k, f in enumerate(tunable(nl))]
    s0 = b["SOLVER"][0]
    lines += [f"#define ARM_VR_{name.upper()} {s0 + k}" for k, name in enumerate(SOLVER_SETTINGS)]
    lines += [f"#define ARM_VR_CONST {b['CONST'][0]}", f"#define ARM_NC {b['CONST'][1]}",
              f"#define ARM_VR_TIME {b['TIME'][0]}", f"#define ARM_HAS_TIME {b['TIME'][1]}", ""]
    lines += [f"#define ARM_DEFAULT_RTOL {DEFAULT_TOLERANCE!r}",
              f"#define ARM_DEFAULT_ATOL {SOLVER_SETTINGS['solver_atol'][0]!r}",
              f"#define ARM_DEFAULT_H_MAX {SOLVER_SETTINGS['solver_h_max'][0]!r}",
              "#define ARM_LENGTHS {" + ", ".join(repr(float(link.length)) for link in p.links) + "}",
              f"#define ARM_MAX_TIP_DEFLECTION_RATIO {MAX_TIP_DEFLECTION_RATIO!r}", ""]
    nominal = [v.nominal for v in lay.variables[b["STATE"][0]:b["STATE"][0] + b["STATE"][1]]]
    lines += ["/* nominal values of the states (flexctl.fmu.nominal_values) */",
              "#define ARM_STATE_NOMINALS {" + ", ".join(repr(float(v)) for v in nominal) + "}", ""]
    cats = list(LOG_CATEGORIES)
    lines += [f"#define ARM_N_CAT {len(cats)}",
              "#define ARM_LOG_CATEGORY_NAMES {" + ", ".join(_c_string(c) for c in cats) + "}"]
    lines += [f"#define ARM_CAT_{c} {k}" for k, c in enumerate(cats)]
    lines += ["", "#endif /* ARM_CONFIG_H */", ""]
    return "\n".join(lines)


def _curvature_parts(arm: FlexibleArm) -> list[Any]:
    """The curvature energy's members of ``ArmData`` (zero for other arms): flag, and per link the
    moment ``K[a][b][c][e] = sum_g c (d1_a d1_b d2_c d2_e + d2_a d1_b d1_c d2_e)`` of the rule of
    `flexctl.bending`, symmetrized over ``b, c, e`` (the force is then ``K(delta, delta, delta)``)."""
    counts = arm.params.modes_per_link
    if arm.curvature is None:
        return [[0.0], np.zeros(sum(n**4 for n in counts))]
    blocks = []
    for k in arm.curvature.links:
        K = (np.einsum("g,ga,gb,gc,ge->abce", k.c, k.d1, k.d1, k.d2, k.d2)
             + np.einsum("g,ga,gb,gc,ge->abce", k.c, k.d2, k.d1, k.d1, k.d2))
        sym = sum(K.transpose(0, *perm) for perm in itertools.permutations((1, 2, 3))) / 6.0
        blocks.append(np.ravel(sym))
    return [[1.0], np.concatenate(blocks)]


def _shortening_parts(arm: FlexibleArm) -> list[Any]:
    """The foreshortened field's members of ``ArmData`` (zero for other arms): flag, hub masses, rotor
    inertias, ``H(l)`` and the moments of each link's rule (`flexctl.kinetics`): sums over its points of
    ``rho w`` times 1, x, x^2, phi, x phi, phi phi^T, H, x H, phi (x) H and H (x) H."""
    p, nq, nl, nd = arm.params, arm.n_q, arm.n_links, arm.n_delta
    counts = p.modes_per_link
    hub, Brot, He = np.zeros(nl), np.zeros((nq, nq)), []
    m0, m1, m2, V, W = np.zeros(nl), np.zeros(nl), np.zeros(nl), np.zeros(nd), np.zeros(nd)
    M, Hb, XH, C3, T4 = [], [], [], [], []
    if not p.foreshortening:
        zeros = [np.zeros(sum(n**k for n in counts)) for k in (2, 2, 2, 2, 3, 4)]
        return [[0.0], hub, Brot, zeros[0], m0, m1, m2, V, W] + zeros[1:]
    k = arm.kinetics
    hub[:], Brot[:] = [L.hub_mass for L in k.links], k._B_rotors
    for i, (L, sh) in enumerate(zip(k.links, k._short)):
        cols, rw, x = slice(L.sl.start - nl, L.sl.stop - nl), sh.rw, sh.x
        m0[i], m1[i], m2[i] = rw.sum(), rw @ x, rw @ x**2
        V[cols], W[cols] = rw @ sh.phi, (rw * x) @ sh.phi
        He.append(sh.He)
        M.append(np.einsum("g,ga,gb->ab", rw, sh.phi, sh.phi))
        Hb.append(np.einsum("g,gab->ab", rw, sh.H))
        XH.append(np.einsum("g,gab->ab", rw * x, sh.H))
        C3.append(np.einsum("g,ga,gbc->abc", rw, sh.phi, sh.H))
        T4.append(np.einsum("g,gab,gce->abce", rw, sh.H, sh.H))
    cat = lambda blocks: np.concatenate([np.ravel(b) for b in blocks])  # noqa: E731
    return [[1.0], hub, Brot, cat(He), m0, m1, m2, V, W, cat(M), cat(Hb), cat(XH), cat(C3), cat(T4)]


def arm_data_parts(arm: FlexibleArm) -> list[np.ndarray]:
    """The members of the C ``ArmData`` struct (arm_model.h) for `arm`, in order.

    Concatenated, they are the flat ``ARM_DATA_SIZE`` array that the
    closed-loop engine (`flexctl.engine`) passes for each plant and model.
    The first ten are the first-order model's (``A0, A1, G`` zero for the
    exact model) and the per-link data; then the model kind (0 first
    order, 1 exact) and the exact model's data of `flexctl.kinetics`
    (``B0``, the frame-angle matrix ``A``, per link ``S`` and ``m_i`` plus
    the hub mass at its origin, ``V``, the block-diagonal ``M_phi``, the
    payload mass), zero for the first-order model. Then the foreshortened
    field's (zero unless ``params.foreshortening``): its flag, the hub
    masses, the rotor inertias, ``H(l)`` and the moments of each link's
    quadrature of `flexctl.kinetics` (``_shortening_parts``).
    Last the curvature energy's (zero unless ``params.curvature``): its
    flag and per link the moment of its rule whose cubic form is the force
    (``_curvature_parts``, `flexctl.bending`).

    Examples
    --------
    >>> from flexctl import ArmParameters, FlexibleArm
    >>> from flexctl.fmu import arm_data_parts
    >>> sizes = [part.size for part in arm_data_parts(FlexibleArm(ArmParameters(model="first_order")))]
    >>> sizes[:18], len(sizes)
    ([36, 36, 144, 6, 2, 4, 4, 4, 2, 2, 1, 36, 12, 2, 2, 4, 16, 1], 34)
    """
    p, nq, nl, nd = arm.params, arm.n_q, arm.n_links, arm.n_delta
    cat = lambda xs: np.concatenate([np.asarray(x, dtype=float) for x in xs])  # noqa: E731
    first = arm.model == "first_order"
    zeros = np.zeros
    parts = [arm.A0 if first else zeros((nq, nq)), arm.A1 if first else zeros((nq, nq)),
             arm.G if first else zeros((nd, nq, nq)), np.diag(arm.K), [link.mass for link in p.links],
             cat(lm.omega for lm in arm.link_modes), cat(lm.phi_e for lm in arm.link_modes),
             cat(lm.dphi_e for lm in arm.link_modes), arm._lengths, arm._w_max, [0.0 if first else 1.0]]
    if first:
        parts += [zeros((nq, nq)), zeros((nl, nq)), zeros(nl), zeros(nl), zeros(nd), zeros((nd, nd)), [0.0]]
    else:
        k = arm.kinetics
        Mphi = zeros((nd, nd))
        for L in k.links:
            sl = slice(L.sl.start - nl, L.sl.stop - nl)
            Mphi[sl, sl] = L.Mphi
        parts += [k.B0, k.A, [L.S for L in k.links], [L.m + L.hub_mass for L in k.links],
                  cat(L.V for L in k.links), Mphi, [k.mp]]
    parts += _shortening_parts(arm) + _curvature_parts(arm)
    return [np.ravel(np.asarray(x, dtype=float)) for x in parts]


#: The ArmData members (indices in `arm_data_parts`) that are scalars: model, mp, fs, curv.
_DATA_SCALARS = (10, 17, 18, 32)


def model_headers(params: ArmParameters | None = None) -> dict[str, bytes]:
    """The generated headers ``arm_config.h`` and ``arm_data.h`` of `params` (FMI 2 layout).

    The closed-loop engine (`flexctl.engine`) compiles ``fmu/arm_model.c``
    with these, so that the FMU and the engine share one C model.

    Examples
    --------
    >>> from flexctl.fmu import model_headers
    >>> sorted(model_headers())
    ['arm_config.h', 'arm_data.h']
    """
    p = _params(params)
    return {"arm_config.h": _config_header(p, _layout(p, 2), "{engine}").encode(),
            "arm_data.h": _data_header(FlexibleArm(p)).encode()}


def _data_header(arm: FlexibleArm) -> str:
    p = arm.params
    tun = tunable(p.n_links)
    lo = [tun[f][0] for f in tun]
    hi = [tun[f][2] for f in tun]

    def rule(f: str) -> str:
        a, a_strict, b, b_strict = tun[f]
        text = f"{f} must be {'>' if a_strict else '>='} {a:g}"
        if np.isfinite(b):
            text += f" and {'<' if b_strict else '<='} {b:g}"
        return text

    big = 1.7976931348623157e308  # DBL_MAX stands for "no upper bound"
    parts = [
        "/* arm_data.h -- generated by flexctl.fmu from", f" * {p!r}",
        " * do not edit. Included by arm_model.c only. Matrices are row-major. */",
        "#ifndef ARM_DATA_H", "#define ARM_DATA_H", "",
        "/* the ArmData of this build (arm_model.h, flexctl.fmu.arm_data_parts): A0, A1, G, diag K,",
        " * link masses, clamped-mass frequencies, tip values and slopes of the mode shapes, lengths,",
        " * w_max, the model kind, B0, A, S, m + hub mass, V, M_phi, mp */",
        "static const ArmData arm_default_data = {\n    "
        + ",\n    ".join(repr(float(part[0])) if k in _DATA_SCALARS else
                           "{" + ", ".join(repr(float(v)) for v in part) + "}"
                           for k, part in enumerate(arm_data_parts(arm)))
        + "\n};\n",
        "/* tunable parameters: start values and admissible ranges (ArmParameters rules) */",
        _c_array("arm_param_start", [getattr(p, f) for f in tun]),
        _c_array("arm_param_min", lo),
        _c_array("arm_param_min_strict", [tun[f][1] for f in tun], "int"),
        _c_array("arm_param_max", [min(v, big) for v in hi]),
        _c_array("arm_param_max_strict", [tun[f][3] for f in tun], "int"),
        "static const char *const arm_param_rule_text[ARM_NP] = {\n    "
        + ",\n    ".join(_c_string(rule(f)) for f in tun) + "\n};\n",
        "/* build-time parameters, in value-reference order: " + ", ".join(_constant_fields(p.n_links)) + " */",
        _c_array("arm_constant_value", [getattr(p, f) for f in _constant_fields(p.n_links)]),
        "#endif /* ARM_DATA_H */", "",
    ]
    return "\n".join(parts)


# ---------------------------------------------------------------------- XML
def _indent_xml(root: ET.Element) -> bytes:
    ET.indent(root, space="  ")
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="utf-8") + b"\n"


def _num(x: float) -> str:
    return repr(float(x))


def _units(lay: _Layout) -> ET.Element:
    ud = ET.Element("UnitDefinitions")
    for unit in sorted({v.unit for v in lay.variables if v.unit}):
        if unit not in _BASE_UNITS:
            raise BuildError(f"flexctl.fmu: unit {unit!r} has no SI definition in _BASE_UNITS")
        u = ET.SubElement(ud, "Unit", name=unit)
        ET.SubElement(u, "BaseUnit", {k: str(e) for k, e in _BASE_UNITS[unit].items()})
    return ud


def _log_categories() -> ET.Element:
    lc = ET.Element("LogCategories")
    for name, doc in LOG_CATEGORIES.items():
        ET.SubElement(lc, "Category", name=name, description=doc)
    return lc


def _default_experiment() -> ET.Element:
    return ET.Element("DefaultExperiment", startTime="0.0", stopTime=_num(DEFAULT_STOP_TIME),
                      tolerance=_num(DEFAULT_TOLERANCE), stepSize=_num(DEFAULT_STEP_SIZE))


# FMI-LS-REF (the layout of modelica/Reference-FMUs PR #684): a manifest and the
# reference result of the default experiment in extra/<layered standard name>/.
LS_REF_NAME = "org.fmi-standard.fmi-ls-ref"
LS_REF_VERSION = "1.0.0-alpha.1"
LS_REF_DIR = f"extra/{LS_REF_NAME}"


def reference_result(params: ArmParameters | None = None) -> tuple[list[str], np.ndarray]:
    """The reference result of the default experiment, from the Python plant.

    The default experiment (``DefaultExperiment``: 0 to 10 s, output every
    ``stepSize`` = 1 ms) runs the FMU with its start values: the arm at rest,
    no torque. The result is computed by `flexctl.arm_plant` (not by the FMU),
    so the CSV packaged in the FMU is an independent reference.

    Returns
    -------
    names : list of str
        ``"time"`` and the outputs, in model-description order.
    values : numpy.ndarray, shape (n_times, len(names))

    Examples
    --------
    >>> from flexctl.fmu import reference_result
    >>> names, values = reference_result()
    >>> names[:3], values.shape
    (['time', 'theta[0]', 'theta[1]'], (10001, 19))
    >>> float(values[-1, names.index("tip[0]")])   # l1 + l2: the stretched-out arm
    1.0
    """
    import control as ct

    from .blocks.plant import arm_plant

    p = _params(params)
    lay = _layout(p, 2)
    T = np.linspace(0.0, DEFAULT_STOP_TIME, int(round(DEFAULT_STOP_TIME / DEFAULT_STEP_SIZE)) + 1)
    plant = arm_plant(p)
    x0 = [v.start for v in lay.variables if v.vr < lay.blocks["STATE"][1]]
    u = np.array([[v.start] * T.size for v in lay.variables if v.causality == "input"])
    res = ct.input_output_response(plant, T, u, x0, solve_ivp_method="DOP853",
                                   solve_ivp_kwargs=dict(rtol=1e-12, atol=1e-14))
    names = [v.name for v in lay.variables if v.causality == "output"]
    return ["time", *names], np.column_stack([T] + [res.outputs[n] for n in names])


def _reference_csv(names: list[str], values: np.ndarray) -> bytes:
    lines = [",".join(names)] + [",".join(repr(float(v)) for v in row) for row in values]
    return ("\n".join(lines) + "\n").encode()


def _ls_ref_manifest(csv_name: str) -> bytes:
    root = ET.Element("fmiReferences", {
        "xmlns:xsi": "http://www.w3.org/2001/XMLSchema-instance",
        "xmlns:fmi-ls": "http://fmi-standard.org/fmi-ls-manifest",
        "fmi-ls:fmi-ls-name": LS_REF_NAME, "fmi-ls:fmi-ls-version": LS_REF_VERSION,
        "fmi-ls:fmi-ls-description": "Related files of the flexctl plant FMU"})
    ET.SubElement(root, "Related", type="text/csv", source=csv_name, role="result",
                  description="Output of the default experiment")
    return _indent_xml(root)


def _variable_attrs(v: Variable) -> dict[str, str]:
    attrs = dict(name=v.name, valueReference=str(v.vr), description=v.description,
                 causality=v.causality, variability=v.variability)
    if v.initial:
        attrs["initial"] = v.initial
    return attrs


def _value_attrs(v: Variable) -> dict[str, str]:
    attrs: dict[str, str] = {}
    if v.unit in _QUANTITIES:
        attrs["declaredType"] = _QUANTITIES[v.unit]
    if v.start is not None:
        attrs["start"] = _num(v.start)
    if v.unit:
        attrs["unit"] = v.unit
    if v.nominal is not None:
        attrs["nominal"] = _num(v.nominal)
    return attrs


def _type_definitions(lay: _Layout, fmi_version: int) -> ET.Element:
    """One declared type per unit (its quantity), identical in FMI 2 and FMI 3."""
    td = ET.Element("TypeDefinitions")
    for unit in sorted({v.unit for v in lay.variables if v.unit in _QUANTITIES}, key=_QUANTITIES.get):
        q = _QUANTITIES[unit]
        if fmi_version == 2:
            ET.SubElement(ET.SubElement(td, "SimpleType", name=q), "Real", quantity=q, unit=unit)
        else:
            ET.SubElement(td, "Float64Type", name=q, quantity=q, unit=unit)
    return td


def source_date_epoch() -> int:
    """Build time stamp [s since 1970]: ``$SOURCE_DATE_EPOCH`` if set, else now.

    It sets ``generationDateAndTime`` and the time stamps of the ZIP
    entries; everything else in an FMU is a function of the sources and the
    parameters. So two builds with the same ``SOURCE_DATE_EPOCH`` (the
    reproducible-builds.org convention) are byte-identical.

    Raises
    ------
    ValueError
        If ``SOURCE_DATE_EPOCH`` is not a non-negative integer.

    Examples
    --------
    >>> import os
    >>> from flexctl.fmu import source_date_epoch
    >>> os.environ["SOURCE_DATE_EPOCH"] = "1767225600"
    >>> source_date_epoch()
    1767225600
    >>> del os.environ["SOURCE_DATE_EPOCH"]
    """
    raw = os.environ.get("SOURCE_DATE_EPOCH")
    if raw is None:
        return int(time.time())
    if not raw.strip().isdigit():
        raise ValueError(f"SOURCE_DATE_EPOCH must be a non-negative integer (seconds since 1970), got {raw!r}")
    return int(raw)


def _timestamp(epoch: int) -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(epoch))


def _header_attrs(model_name: str, description: str, epoch: int) -> dict[str, str]:
    from . import __version__

    return dict(modelName=model_name, description=description, version=__version__,
                generationTool=f"flexctl {__version__} (flexctl.fmu)", generationDateAndTime=_timestamp(epoch),
                variableNamingConvention="structured")


def _model_description(p: ArmParameters, lay: _Layout, guid: str, fmi_version: int, sources: list[str],
                       epoch: int) -> bytes:
    if p.n_links == 2 and p.model == "first_order":     # the FMU of before, word for word
        desc = (f"Two-link flexible arm (De Luca & Siciliano 1991), {p.n_modes} clamped-mass modes per link, "
                "built by flexctl; inputs held constant over a communication step, Dormand-Prince 5(4) "
                "with error control inside")
        title = "flexctl two-link flexible arm"
    else:
        modes = (f"{p.n_modes} clamped-mass modes per link" if isinstance(p.n_modes, int)
                 else "clamped-mass modes per link " + "/".join(map(str, p.modes_per_link)))
        desc = (f"Planar flexible arm of {p.n_links} links, exact assumed-modes kinetic energy"
                if p.model == "exact" else "Two-link flexible arm (De Luca & Siciliano 1991), first-order model")
        desc += (f", {modes}, built by flexctl; inputs held constant over a communication step, "
                 "Dormand-Prince 5(4) with error control inside")
        title = f"flexctl {p.n_links}-link flexible arm ({p.model.replace('_', '-')} model)"
    common = _header_attrs(title, desc, epoch)
    index = {v.name: i + 1 for i, v in enumerate(lay.variables)}
    by_name = {v.name: v for v in lay.variables}
    deps = model_dependencies(p, fmi_version)

    if fmi_version == 2:
        root = ET.Element("fmiModelDescription", fmiVersion="2.0", guid=guid, **common, numberOfEventIndicators="0")
        flags = dict(modelIdentifier=MODEL_IDENTIFIER, canGetAndSetFMUstate="true", canSerializeFMUstate="true",
                     providesDirectionalDerivative="true")
        me = ET.SubElement(root, "ModelExchange", **flags, completedIntegratorStepNotNeeded="true")
        cs = ET.SubElement(root, "CoSimulation", **flags, canHandleVariableCommunicationStepSize="true",
                           canInterpolateInputs="false", maxOutputDerivativeOrder="0")
        for el in (me, cs):
            sf = ET.SubElement(el, "SourceFiles")
            for s in sources:
                ET.SubElement(sf, "File", name=s)
        root.append(_units(lay))
        root.append(_type_definitions(lay, fmi_version))
        root.append(_log_categories())
        root.append(_default_experiment())
        mv = ET.SubElement(root, "ModelVariables")
        for v in lay.variables:
            sv = ET.SubElement(mv, "ScalarVariable", _variable_attrs(v))
            real = _value_attrs(v)
            if v.derivative:
                real["derivative"] = str(index[v.derivative])
            ET.SubElement(sv, "Real", real)
        ms = ET.SubElement(root, "ModelStructure")
        for group, table in (("Outputs", deps.outputs), ("Derivatives", deps.derivatives),
                             ("InitialUnknowns", deps.initial_unknowns)):
            el = ET.SubElement(ms, group)
            for name, known in table.items():
                ET.SubElement(el, "Unknown", index=str(index[name]),
                              dependencies=" ".join(str(index[k]) for k in known))
    else:
        root = ET.Element("fmiModelDescription", fmiVersion="3.0", instantiationToken=guid, **common)
        flags = dict(modelIdentifier=MODEL_IDENTIFIER, canGetAndSetFMUState="true", canSerializeFMUState="true",
                     providesDirectionalDerivatives="true")
        ET.SubElement(root, "ModelExchange", **flags, needsCompletedIntegratorStep="false")
        ET.SubElement(root, "CoSimulation", **flags, canHandleVariableCommunicationStepSize="true",
                      hasEventMode="false", maxOutputDerivativeOrder="0")
        root.append(_units(lay))
        root.append(_type_definitions(lay, fmi_version))
        root.append(_log_categories())
        root.append(_default_experiment())
        mv = ET.SubElement(root, "ModelVariables")
        for v in lay.variables:
            attrs = {**_variable_attrs(v), **_value_attrs(v)}
            if v.derivative:
                attrs["derivative"] = str(by_name[v.derivative].vr)
            ET.SubElement(mv, "Float64", attrs)
        ms = ET.SubElement(root, "ModelStructure")
        for tag, table in (("Output", deps.outputs), ("ContinuousStateDerivative", deps.derivatives),
                           ("InitialUnknown", deps.initial_unknowns)):
            for name, known in table.items():
                ET.SubElement(ms, tag, valueReference=str(by_name[name].vr),
                              dependencies=" ".join(str(by_name[k].vr) for k in known))
    return _indent_xml(root)


def _build_description(sources: list[str]) -> bytes:
    root = ET.Element("fmiBuildDescription", fmiVersion="3.0")
    bc = ET.SubElement(root, "BuildConfiguration", modelIdentifier=MODEL_IDENTIFIER)
    sfs = ET.SubElement(bc, "SourceFileSet", language="C99")
    for s in sources:
        ET.SubElement(sfs, "SourceFile", name=s)
    return _indent_xml(root)


# -------------------------------------------------------------------- build
def _compiler() -> str:
    cc = os.environ.get("CC")
    for cand in ([cc] if cc else []) + ["cc", "gcc", "clang"]:
        path = shutil.which(cand)
        if path:
            return path
    raise BuildError("flexctl.fmu: no C compiler found (looked for $CC, cc, gcc, clang); "
                     "install one, e.g. `apt-get install gcc`, or set CC")


def require_compiler() -> str:
    """Path of the C compiler `build` will use; `BuildError` (one line) if there is none.

    Call it before long work that ends in an FMU build, so that a missing
    compiler is reported before the work, not after it.

    Examples
    --------
    >>> from flexctl.fmu import require_compiler
    >>> isinstance(require_compiler(), str)
    True
    """
    return _compiler()


def _guid(p: ArmParameters, fmi_version: int, files: dict[str, bytes]) -> str:
    h = hashlib.sha256(p.to_json().encode() + str(fmi_version).encode())
    for name in sorted(files):
        h.update(name.encode() + b"\0" + files[name])
    return "{" + str(uuid.UUID(bytes=h.digest()[:16], version=5)) + "}"


def _compile(files: Mapping[str, bytes], c_sources: Sequence[str]) -> bytes:
    """Compile `c_sources` (names in `files`) into a shared library; its bytes.

    The compiler runs inside the source directory on relative names, so that
    the binary does not depend on the temporary path.
    """
    cc = _compiler()
    with tempfile.TemporaryDirectory(prefix="flexctl-fmu-") as tmp:
        sdir = Path(tmp) / "sources"
        sdir.mkdir()
        for name, data in files.items():
            (sdir / name).write_bytes(data)
        cmd = [cc, *CFLAGS, "-shared", "-I.", "-o", "../out.so", *c_sources, "-lm"]
        proc = subprocess.run(cmd, capture_output=True, text=True, cwd=sdir)
        if proc.returncode != 0:
            raise BuildError(f"flexctl.fmu: compiling failed ({' '.join(cmd)}):\n{proc.stderr.strip()}")
        return (Path(tmp) / "out.so").read_bytes()


def _write_zip(out: Path, entries: Mapping[str, bytes], epoch: int) -> None:
    """The archive, entries in the given order, every time stamp at `epoch` (deterministic)."""
    stamp = time.gmtime(max(epoch, 315532800))[:6]   # ZIP time stamps start in 1980
    out.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
        for name, data in entries.items():
            info = zipfile.ZipInfo(name, date_time=stamp)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = (0o755 if name.endswith(".so") else 0o644) << 16
            z.writestr(info, data)


def build(path: str | os.PathLike, params: ArmParameters | Mapping[str, Any] | None = None,
          fmi_version: int = 2) -> Path:
    """Build the plant FMU and write it to `path`.

    Parameters
    ----------
    path : path-like
        The ``.fmu`` file to write (parent directories are created).
    params : ArmParameters or dict, optional
        Physical parameters; the De Luca & Siciliano arm by default. The
        mode data are computed from them now and fixed in the FMU.
    fmi_version : {2, 3}
        2: FMI 2.0 Co-Simulation and Model Exchange in one FMU,
        binary in ``binaries/linux64``. 3: FMI 3.0 Co-Simulation and Model
        Exchange, binary in ``binaries/x86_64-linux``,
        ``sources/buildDescription.xml``.

    Returns
    -------
    pathlib.Path
        The FMU written.

    Raises
    ------
    ValueError
        For bad `params` or `fmi_version` (the message names the field).
    BuildError
        If there is no C compiler, or compiling fails.

    Examples
    --------
    >>> import tempfile, zipfile, pathlib
    >>> from flexctl.fmu import build
    >>> out = build(pathlib.Path(tempfile.mkdtemp()) / "arm.fmu", fmi_version=3)
    >>> names = zipfile.ZipFile(out).namelist()
    >>> "binaries/x86_64-linux/flexarm.so" in names, "sources/buildDescription.xml" in names
    (True, True)
    """
    p = _params(params)
    version = _version(fmi_version)
    out = Path(path)
    if out.suffix != ".fmu":
        raise ValueError(f"flexctl.fmu.build: path must end in .fmu, got {str(out)!r}")
    src, hdr = source_dir(), fmi_headers_dir()
    arm = FlexibleArm(p)
    glue = f"fmi{version}.c"
    files = {name: (src / name).read_bytes() for name in _STATIC_SOURCES + (glue,)}
    files.update({name: (hdr / name).read_bytes() for name in _FMI_HEADERS[version]})
    files["arm_data.h"] = _data_header(arm).encode()
    guid = _guid(p, version, files)
    lay = _layout(p, version)
    files["arm_config.h"] = _config_header(p, lay, guid).encode()
    c_sources = [s for s in _STATIC_SOURCES + (glue,) if s.endswith(".c")]
    epoch = source_date_epoch()
    md = _model_description(p, lay, guid, version, c_sources, epoch)
    entries = {"modelDescription.xml": md,
               f"binaries/{_PLATFORM_DIR[version]}/{MODEL_IDENTIFIER}.so": _compile(files, c_sources)}
    entries.update({f"sources/{name}": data for name, data in sorted(files.items())})
    if version == 3:
        entries["sources/buildDescription.xml"] = _build_description(c_sources)
    csv = f"{MODEL_IDENTIFIER}_out.csv"
    entries[f"{LS_REF_DIR}/fmi-ls-manifest.xml"] = _ls_ref_manifest(csv)
    entries[f"{LS_REF_DIR}/{csv}"] = _reference_csv(*reference_result(p))
    _write_zip(out, entries, epoch)
    return out


# --------------------------------------------------------- controller FMUs
CONTROLLERS = ("sta", "nfsmc", "smc")
CONTROLLER_STEP = 1e-3       # default sample period Ts [s]
_CTRL_STATIC_SOURCES = ("arm_model.h", "arm_model.c", "arm_control.h", "arm_control.c", "arm_solver.h",
                        "arm_instance.h", "fmi_common.c", "ctrl_instance.h", "ctrl_instance.c")
_REFERENCE_PARAMS = (("theta0", "rad", "start angle of the reference (eq. 41)"),
                     ("thetaF", "rad", "final angle of the reference (eq. 41)"),
                     ("tf", "s", "duration of the reference move (eq. 41)"))


def controller_inputs(n_modes: int | Sequence[int] = 2, n_links: int = 2) -> list[str]:
    """The inputs of a controller FMU: the plant outputs it reads, by the plant's names.

    Parameters
    ----------
    n_modes : int or sequence of int
        Modes per link (`flexctl.plant.plant_signals`).
    n_links : int
        Links (joints) of the arm.

    Examples
    --------
    >>> from flexctl.fmu import controller_inputs
    >>> controller_inputs(2)[:5]
    ['theta[0]', 'theta[1]', 'dtheta[0]', 'dtheta[1]', 'delta[0]']
    >>> controller_inputs(1, n_links=3)[:4]
    ['theta[0]', 'theta[1]', 'theta[2]', 'dtheta[0]']
    """
    measured = ("theta", "dtheta", "delta", "ddelta")
    return [s for s in plant_signals(n_modes, n_links).names("outputs") if s.split("[")[0] in measured]


@dataclass(frozen=True)
class _Controller:
    block: Any                       # the python-control block whose law the FMU runs
    gains: dict[str, Any]            # validated gains
    params: tuple[Variable, ...]     # gain parameters of the FMU
    entries: tuple[tuple[int, int], ...]   # (first entry of g, count) per gain parameter
    positive: tuple[bool, ...]


def _controller(controller: str, gains: Mapping[str, Any] | None, nominal: ArmParameters | None,
                Ts: float) -> _Controller:
    from .controllers import nf_smc, smc, super_twisting

    factories = {"sta": super_twisting, "nfsmc": nf_smc, "smc": smc}
    if controller not in factories:
        raise ValueError(f"flexctl.fmu: controller must be one of {', '.join(CONTROLLERS)}, got {controller!r}")
    if isinstance(Ts, bool) or not isinstance(Ts, (int, float)) or not np.isfinite(Ts) or not Ts > 0:
        raise ValueError(f"flexctl.fmu: Ts must be a finite number > 0, got {Ts!r}")
    block = factories[controller](_params(nominal), dt=float(Ts))
    law = block.law
    n = _params(nominal).n_links
    given = dict(gains or {})
    unknown = sorted(set(given) - set(law.gain_names))
    if unknown:
        raise ValueError(f"flexctl.fmu: unknown gain {unknown[0]!r} for {controller} "
                         f"(gains: {', '.join(law.gain_names)})")
    g = law.validate({**law.defaults, **given})
    params, entries, positive = [], [], []
    for k, name in enumerate(law.gain_names):
        value = g[name]
        try:
            law.validate({**g, name: np.zeros_like(np.asarray(value, dtype=float))})
            pos = False
        except ValueError:
            pos = True
        doc = f"gain {name} of the {controller} law"
        if np.ndim(value) == 0:
            params.append((name, float(value), doc + (" (both joints)" if n == 2 else " (every joint)")))
            entries.append((n * k, n))
            positive.append(pos)
        else:
            for j in range(n):
                params.append((f"{name}[{j}]", float(np.asarray(value)[j]), f"{doc}, joint {j}"))
                entries.append((n * k + j, 1))
                positive.append(pos)
    variables = tuple(Variable(name=n, vr=-1, causality="parameter", variability="tunable", initial="exact",
                               start=v, unit="", description=d) for n, v, d in params)
    return _Controller(block, g, variables, tuple(entries), tuple(positive))


def _controller_layout(ctrl: _Controller, p: ArmParameters, Ts: float, ref: Sequence[float]) -> _Layout:
    n = p.n_links
    sig = {s.name: s for s in plant_signals(p.n_modes, n).outputs}
    variables: list[Variable] = []
    blocks: dict[str, tuple[int, int]] = {}

    def block(name: str, items: list[Variable]) -> None:
        first = len(variables)
        blocks[name] = (first, len(items))
        variables.extend([Variable(**{**v.__dict__, "vr": first + i}) for i, v in enumerate(items)])

    block("INPUT", [Variable(name=n, vr=-1, causality="input", variability="continuous", initial=None, start=0.0,
                             unit=sig[n].unit, description=f"measured {sig[n].description} (plant output)")
                    for n in controller_inputs(p.n_modes, n)])
    out = ([(f"tau[{j}]", "N.m", f"joint torque {j}") for j in range(n)]
           + [(f"s[{j}]", "rad/s", f"sliding variable of joint {j}") for j in range(n)])
    block("OUTPUT", [Variable(name=n, vr=-1, causality="output", variability="discrete", initial="calculated",
                              start=None, unit=u, description=d + ", held between samples") for n, u, d in out])
    block("GAIN", list(ctrl.params))
    refs = [Variable(name=f"{base}[{j}]", vr=-1, causality="parameter", variability="tunable", initial="exact",
                     start=float(ref[n * i + j]), unit=unit,
                     description=f"{doc}, joint {j}")
            for i, (base, unit, doc) in enumerate(_REFERENCE_PARAMS) for j in range(n)]
    block("REF", refs)
    block("TS", [Variable(name="Ts", vr=-1, causality="parameter", variability="fixed", initial="exact",
                          start=float(Ts), unit="s", description="sample period of the law")])
    block("TIME", [Variable(name="time", vr=-1, causality="independent", variability="continuous", initial=None,
                            start=None, unit="s", description="simulation time")])
    return _Layout(tuple(variables), blocks, ())


def _controller_config(p: ArmParameters, ctrl: _Controller, lay: _Layout, guid: str) -> str:
    from .native.engine import law_spec, pack_gains

    spec = law_spec(ctrl.block.law)
    st = spec.law
    b = lay.blocks
    arr = lambda xs: "{" + ", ".join(repr(float(x)) for x in xs) + "}"  # noqa: E731
    ints = lambda xs: "{" + ", ".join(str(int(x)) for x in xs) + "}"  # noqa: E731
    big = 1.7976931348623157e308
    n = p.n_links
    tau_max = [min(float(st.tau_max[i]), big) for i in range(n)]
    lines = [_config_header(p, _layout(p, 2), guid).replace("#endif /* ARM_CONFIG_H */", ""),
             "/* ---- controller FMU (flexctl.fmu.build_controller) ---- */",
             "#define ARM_MODEL_CONTROLLER 1",
             f"#define CTRL_KIND {st.kind}", f"#define CTRL_DECOUPLING {st.decoupling}",
             f"#define CTRL_INPUTS {st.inputs}", f"#define CTRL_PREDICTION {float(st.prediction)!r}",
             f"#define CTRL_TAU_MAX {arr(tau_max)}", f"#define CTRL_SINGLETONS {arr(st.singletons)}",
             f"#define CTRL_N_G {spec.n_gains}", f"#define CTRL_G_START {arr(pack_gains(spec, ctrl.gains))}",
             f"#define CTRL_N_GAIN_PARAMS {len(ctrl.params)}",
             f"#define CTRL_GAIN_FIRST {ints(e[0] for e in ctrl.entries)}",
             f"#define CTRL_GAIN_COUNT {ints(e[1] for e in ctrl.entries)}",
             f"#define CTRL_GAIN_POSITIVE {ints(ctrl.positive)}",
             "#define CTRL_GAIN_NAMES {" + ", ".join(_c_string(v.name) for v in ctrl.params) + "}",
             f"#define CTRL_REF_START {arr(v.start for v in lay.variables[b['REF'][0]:b['REF'][0] + 3 * n])}",
             f"#define CTRL_TS_START {lay.variables[b['TS'][0]].start!r}",
             f"#define CTRL_VR_INPUT {b['INPUT'][0]}", f"#define CTRL_VR_OUTPUT {b['OUTPUT'][0]}",
             f"#define CTRL_VR_GAIN {b['GAIN'][0]}", f"#define CTRL_VR_REF {b['REF'][0]}",
             f"#define CTRL_VR_TS {b['TS'][0]}", f"#define CTRL_VR_TIME {b['TIME'][0]}",
             "", "#endif /* ARM_CONFIG_H */", ""]
    return "\n".join(lines)


def _controller_description(controller: str, lay: _Layout, guid: str, fmi_version: int, sources: list[str],
                            epoch: int, Ts: float) -> bytes:
    desc = (f"Sampled-data {controller} controller of flexctl (the C laws of fmu/arm_control.c): the law at "
            f"every Ts, the eq. 41 reference inside, direct feedthrough of the measurements at a sample instant")
    common = _header_attrs(f"flexctl {controller} controller", desc, epoch)
    index = {v.name: i + 1 for i, v in enumerate(lay.variables)}
    inputs = [v for v in lay.variables if v.causality == "input"]
    outputs = [v for v in lay.variables if v.causality == "output"]
    params = [v for v in lay.variables if v.causality == "parameter"]
    experiment = ET.Element("DefaultExperiment", startTime="0.0", stopTime=_num(DEFAULT_STOP_TIME),
                            stepSize=_num(Ts))
    if fmi_version == 2:
        root = ET.Element("fmiModelDescription", fmiVersion="2.0", guid=guid, **common, numberOfEventIndicators="0")
        cs = ET.SubElement(root, "CoSimulation", modelIdentifier=MODEL_IDENTIFIER, canGetAndSetFMUstate="true",
                           canSerializeFMUstate="true", canHandleVariableCommunicationStepSize="true",
                           canInterpolateInputs="false", maxOutputDerivativeOrder="0")
        sf = ET.SubElement(cs, "SourceFiles")
        for s in sources:
            ET.SubElement(sf, "File", name=s)
    else:
        root = ET.Element("fmiModelDescription", fmiVersion="3.0", instantiationToken=guid, **common)
        ET.SubElement(root, "CoSimulation", modelIdentifier=MODEL_IDENTIFIER, canGetAndSetFMUState="true",
                      canSerializeFMUState="true", canHandleVariableCommunicationStepSize="true",
                      hasEventMode="false", maxOutputDerivativeOrder="0")
    root.append(_units(lay))
    root.append(_type_definitions(lay, fmi_version))
    root.append(_log_categories())
    root.append(experiment)
    mv = ET.SubElement(root, "ModelVariables")
    for v in lay.variables:
        if fmi_version == 2:
            ET.SubElement(ET.SubElement(mv, "ScalarVariable", _variable_attrs(v)), "Real", _value_attrs(v))
        else:
            ET.SubElement(mv, "Float64", {**_variable_attrs(v), **_value_attrs(v)})
    ms = ET.SubElement(root, "ModelStructure")
    # the outputs depend on every measurement (the law and the nominal model's B(q), h(q, q')); FMI 3
    # also counts the parameters among the knowns, and initialization counts every initial="exact" variable
    after = inputs + (params if fmi_version == 3 else [])
    init = inputs + params
    if fmi_version == 2:
        for tag, deps in (("Outputs", after), ("InitialUnknowns", init)):
            el = ET.SubElement(ms, tag)
            for v in outputs:
                ET.SubElement(el, "Unknown", index=str(index[v.name]),
                              dependencies=" ".join(str(index[k.name]) for k in deps))
    else:
        for tag, deps in (("Output", after), ("InitialUnknown", init)):
            for v in outputs:
                ET.SubElement(ms, tag, valueReference=str(v.vr), dependencies=" ".join(str(k.vr) for k in deps))
    return _indent_xml(root)


def build_controller(path: str | os.PathLike, controller: str = "sta", gains: Mapping[str, Any] | None = None,
                     nominal: ArmParameters | Mapping[str, Any] | None = None, fmi_version: int = 2,
                     Ts: float = CONTROLLER_STEP, theta0: Any = 0.0, thetaF: Any = 0.5, tf: Any = 3.0) -> Path:
    """Build a sampled-data controller as a co-simulation FMU and write it to `path`.

    The FMU runs ``ctrl_step`` / ``ctrl_reference`` of ``fmu/arm_control.c``,
    the C twins of `flexctl.controllers` and of eq. 41 that the closed-loop
    engine runs: no second copy of a control law. For an arm of ``n`` links
    (``nominal.n_links``) its inputs are the plant outputs it needs, by the
    plant's names (``theta[0..n-1]``, ``dtheta[0..n-1]``, ``delta[*]``,
    ``ddelta[*]``); its outputs are ``tau[0..n-1]`` and ``s[0..n-1]``. The gains and the reference are tunable
    parameters, ``Ts`` a fixed one. See ``fmu/ctrl_instance.h`` for the
    sampling rule.

    Parameters
    ----------
    path : path-like
        The ``.fmu`` file to write.
    controller : {"sta", "nfsmc", "smc"}
        The law: `flexctl.super_twisting`, `flexctl.nf_smc` or `flexctl.smc`
        with ``dt = Ts`` (so the equivalent control looks ``Ts/2`` ahead, as
        the sampled-data blocks do).
    gains : dict, optional
        Start values of the gains, by the law's gain names (the block's
        defaults otherwise). Per-joint gains become ``name[0]`` ..
        ``name[n-1]``; a scalar gain (NF-SMC's ``gamma``) one parameter.
    nominal : ArmParameters or dict, optional
        The controller's nominal model of the arm (default arm).
    fmi_version : {2, 3}
    Ts : float
        Sample period [s], > 0.
    theta0, thetaF, tf : float or sequence of n floats
        Start values of the reference parameters (eq. 41), per joint.

    Returns
    -------
    pathlib.Path

    Raises
    ------
    ValueError
        For a bad controller, gain, Ts, reference or path (the message names it).
    BuildError
        Without a C compiler, or if compiling fails.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from fmpy import read_model_description
    >>> from flexctl.fmu import build_controller
    >>> out = build_controller(pathlib.Path(tempfile.mkdtemp()) / "sta.fmu", "sta", gains={"k1": 12.0})
    >>> md = read_model_description(out)
    >>> [v.name for v in md.modelVariables if v.causality == "output"]
    ['tau[0]', 'tau[1]', 's[0]', 's[1]']
    >>> {v.name: float(v.start) for v in md.modelVariables if v.name.startswith("k1")}
    {'k1[0]': 12.0, 'k1[1]': 12.0}
    """

    version = _version(fmi_version)
    out = Path(path)
    if out.suffix != ".fmu":
        raise ValueError(f"flexctl.fmu.build_controller: path must end in .fmu, got {str(out)!r}")
    p = _params(nominal)
    from .native.engine import reference_vector

    ref = reference_vector(theta0, thetaF, tf, p.n_links)
    ctrl = _controller(controller, gains, p, Ts)
    lay = _controller_layout(ctrl, p, float(Ts), ref)
    src, hdr = source_dir(), fmi_headers_dir()
    glue = f"fmi{version}.c"
    missing = [f for f in _CTRL_STATIC_SOURCES if not (src / f).is_file()]
    if missing:
        raise BuildError(f"flexctl.fmu: controller sources missing in {src}: {', '.join(missing)}")
    files = {name: (src / name).read_bytes() for name in _CTRL_STATIC_SOURCES + (glue,)}
    files.update({name: (hdr / name).read_bytes() for name in _FMI_HEADERS[version]})
    files["arm_data.h"] = _data_header(FlexibleArm(p)).encode()
    h = hashlib.sha256(repr((controller, sorted((k, np.asarray(v).tolist()) for k, v in ctrl.gains.items()),
                             float(Ts), ref.tolist())).encode())
    files["controller.txt"] = h.hexdigest().encode()  # keys the GUID to the law and its start values
    guid = _guid(p, version, files)
    del files["controller.txt"]
    files["arm_config.h"] = _controller_config(p, ctrl, lay, guid).encode()
    c_sources = [s for s in _CTRL_STATIC_SOURCES + (glue,) if s.endswith(".c")]
    epoch = source_date_epoch()
    entries = {"modelDescription.xml": _controller_description(controller, lay, guid, version, c_sources, epoch,
                                                               float(Ts)),
               f"binaries/{_PLATFORM_DIR[version]}/{MODEL_IDENTIFIER}.so": _compile(files, c_sources)}
    entries.update({f"sources/{name}": data for name, data in sorted(files.items())})
    if version == 3:
        entries["sources/buildDescription.xml"] = _build_description(c_sources)
    _write_zip(out, entries, epoch)
    return out


# ---------------------------------------------------------------------- SSP
_SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
_SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"
_OSP = "http://opensimulationplatform.com/SSP/OSPAnnotations"


def _system_structure(controller: str, plant_md: bytes, ctrl_md: bytes, plant_src: str, ctrl_src: str,
                      Ts: float, stop: float) -> bytes:
    n_modes = sum(1 for v in ET.fromstring(ctrl_md).iter() if v.get("causality") == "input"
                  and v.get("name", "").startswith("delta[")) // 2
    fed = {"arm": {"tau[0]", "tau[1]"}, "controller": set(controller_inputs(n_modes))}  # inputs connected

    def connectors(parent: ET.Element, md: bytes, element: str) -> None:
        # Every output (to observe), but only the inputs that a connection feeds: fmpy's
        # simulate_ssp drives an unconnected input connector (the plant's d[0], d[1]) with
        # another connector's value (tau[1]).
        cs = ET.SubElement(parent, "ssd:Connectors")
        for v in ET.fromstring(md).iter():
            if v.get("causality") == "output" or (v.get("causality") == "input" and v.get("name") in fed[element]):
                c = ET.SubElement(cs, "ssd:Connector", name=v.get("name"), kind=v.get("causality"))
                ET.SubElement(c, "ssc:Real")

    root = ET.Element("ssd:SystemStructureDescription", {
        "xmlns:ssd": _SSD, "xmlns:ssc": _SSC, "xmlns:osp": _OSP, "version": "1.0",
        "name": f"flexctl closed loop ({controller})"})
    system = ET.SubElement(root, "ssd:System", name="loop",
                           description=f"the two-link flexible arm under the sampled-data {controller} controller")
    elements = ET.SubElement(system, "ssd:Elements")
    for name, src, md in (("arm", plant_src, plant_md), ("controller", ctrl_src, ctrl_md)):
        comp = ET.SubElement(elements, "ssd:Component", name=name, source=src, type="application/x-fmu-sharedlibrary")
        connectors(comp, md, name)
    conns = ET.SubElement(system, "ssd:Connections")
    for n in controller_inputs(n_modes):
        ET.SubElement(conns, "ssd:Connection", startElement="arm", startConnector=n, endElement="controller",
                      endConnector=n)
    for n in ("tau[0]", "tau[1]"):
        ET.SubElement(conns, "ssd:Connection", startElement="controller", startConnector=n, endElement="arm",
                      endConnector=n)
    ex = ET.SubElement(root, "ssd:DefaultExperiment", startTime="0.0", stopTime=_num(stop))
    ann = ET.SubElement(ET.SubElement(ex, "ssd:Annotations"), "ssc:Annotation", type="com.opensimulationplatform")
    ET.SubElement(ET.SubElement(ann, "osp:Algorithm"), "osp:FixedStepAlgorithm", baseStepSize=_num(Ts))
    return _indent_xml(root)


@renamed_keywords(stop_time="t_end")
def build_ssp(path: str | os.PathLike, controller: str = "sta", gains: Mapping[str, Any] | None = None,
              params: ArmParameters | Mapping[str, Any] | None = None,
              nominal: ArmParameters | Mapping[str, Any] | None = None, Ts: float = CONTROLLER_STEP,
              t_end: float = DEFAULT_STOP_TIME, theta0: Any = 0.0, thetaF: Any = 0.5, tf: Any = 3.0) -> Path:
    """The closed loop as an SSP package: the plant FMU and a controller FMU, wired by name.

    Writes ``SystemStructure.ssd`` (SSP 1.0) and ``resources/arm.fmu``,
    ``resources/<controller>.fmu`` (FMI 2 co-simulation, the version that
    SSP tools such as libcosim load). Every controller input is connected
    from the plant output of the same name, and ``tau[0..1]`` back. The
    default experiment runs `t_end` seconds with a fixed step ``Ts``,
    also as the libcosim annotation ``osp:FixedStepAlgorithm``.

    A fixed-step SSP master exchanges values after every step (Jacobi), so the
    torque of sample k reaches the plant one step later than in the
    sampled-data loop of `flexctl.loops` (see docs/fmu.md).

    Parameters
    ----------
    path : path-like
        The ``.ssp`` file to write.
    controller : {"sta", "nfsmc", "smc"}
    gains : dict, optional
        Controller gains (`build_controller`).
    params : ArmParameters or dict, optional
        The plant (default arm).
    nominal : ArmParameters or dict, optional
        The controller's nominal model (default: `params`).
    Ts : float
        Sample period and communication step [s].
    t_end : float
        End of the default experiment [s] (its ``stopTime``; ``stop_time=``,
        the old name, is a deprecated alias).
    theta0, thetaF, tf : float or pair
        The reference (eq. 41) in the controller.

    Returns
    -------
    pathlib.Path

    Raises
    ------
    ValueError
        For a bad argument (the message names it).
    BuildError
        Without a C compiler.

    Examples
    --------
    >>> import tempfile, pathlib, zipfile
    >>> from flexctl.fmu import build_ssp
    >>> out = build_ssp(pathlib.Path(tempfile.mkdtemp()) / "loop.ssp", "smc")
    >>> sorted(zipfile.ZipFile(out).namelist())
    ['SystemStructure.ssd', 'resources/arm.fmu', 'resources/smc.fmu']
    """
    out = Path(path)
    if out.suffix != ".ssp":
        raise ValueError(f"flexctl.fmu.build_ssp: path must end in .ssp, got {str(out)!r}")
    if isinstance(t_end, bool) or not isinstance(t_end, (int, float)) or not t_end > 0:
        raise ValueError(f"flexctl.fmu.build_ssp: t_end must be > 0, got {t_end!r}")
    if isinstance(Ts, (int, float)) and not isinstance(Ts, bool) and t_end < Ts:
        raise ValueError(f"flexctl.fmu.build_ssp: t_end must be >= Ts (one step), got t_end = "
                         f"{t_end!r}, Ts = {Ts!r}")
    p = _params(params)
    nom = p if nominal is None else _params(nominal)
    epoch = source_date_epoch()
    with tempfile.TemporaryDirectory(prefix="flexctl-ssp-") as tmp:
        ctrl = build_controller(Path(tmp) / f"{controller}.fmu", controller, gains, nom, 2, Ts, theta0, thetaF, tf)
        plant = build(Path(tmp) / "arm.fmu", p, 2)
        read = lambda f: zipfile.ZipFile(f).read("modelDescription.xml")  # noqa: E731
        ssd = _system_structure(controller, read(plant), read(ctrl), "resources/arm.fmu",
                                f"resources/{controller}.fmu", float(Ts), float(t_end))
        _write_zip(out, {"SystemStructure.ssd": ssd, "resources/arm.fmu": plant.read_bytes(),
                         f"resources/{controller}.fmu": ctrl.read_bytes()}, epoch)
    return out


# ------------------------------------------------------------------- probe
_PROBE_C = r"""
/* Direct entry points into the C model of an FMU's sources/, for tests and
 * benchmarks (compiled by flexctl.fmu.ModelProbe, never shipped). */
#include <string.h>
#include <time.h>
#include "arm_model.h"
#include "arm_solver.h"

static void model_from(ArmModel *m, const double p[ARM_NP])
{
    arm_model_init_data(m, arm_model_default_data(), p);
}

int probe_nq(void) { return ARM_NQ; }
int probe_np(void) { return ARM_NP; }
void probe_mass_matrix(const double *q, double *B)
{
    ArmModel m;
    arm_model_init(&m);
    arm_mass_matrix(&m, q, B);
}
void probe_bias_forces(const double *q, const double *dq, double *h)
{
    ArmModel m;
    arm_model_init(&m);
    arm_bias_forces(&m, q, dq, h);
}
int probe_forward_dynamics(const double *p, const double *q, const double *dq, const double *u, double *ddq)
{
    ArmModel m;
    model_from(&m, p);
    return (int)arm_forward_dynamics(&m, q, dq, u, ddq);
}
void probe_outputs(const double *x, double *y)
{
    ArmModel m;
    arm_model_init(&m);
    arm_outputs(&m, x, y);
}
/* Mean wall time of n arm_rhs calls [s per call], timed inside C. */
double probe_time_rhs(const double *p, const double *x, const double *u, long n)
{
    ArmModel m;
    double dx[ARM_NX], sink = 0.0;
    struct timespec t0, t1;
    long i;
    model_from(&m, p);
    clock_gettime(CLOCK_MONOTONIC, &t0);
    for (i = 0; i < n; i++) {
        arm_rhs(&m, x, u, dx);
        sink += dx[ARM_NX - 1];
    }
    clock_gettime(CLOCK_MONOTONIC, &t1);
    if (sink == 1.2345e300) return -1.0;  /* keeps the loop from being optimized away */
    return ((double)(t1.tv_sec - t0.tv_sec) + 1e-9 * (double)(t1.tv_nsec - t0.tv_nsec)) / (double)n;
}
/* n communication steps of H from x (inputs u held), as fmiXDoStep integrates them, with
 * tolerance rtol; x is advanced; returns the wall time [s], or -1 - result code on failure. */
double probe_time_steps(const double *p, double *x, const double *u, double H, long n, double rtol,
                        double *n_rhs)
{
    ArmModel m;
    ArmSolver s;
    struct timespec t0, t1;
    long i;
    model_from(&m, p);
    arm_solver_init(&s);
    s.rtol = rtol;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    for (i = 0; i < n; i++) {
        ArmResult r = arm_solver_advance(&s, &m, u, x, H, NULL);
        if (r != ARM_OK) return -1.0 - (double)r;
    }
    clock_gettime(CLOCK_MONOTONIC, &t1);
    *n_rhs = s.n_rhs;
    return (double)(t1.tv_sec - t0.tv_sec) + 1e-9 * (double)(t1.tv_nsec - t0.tv_nsec);
}
"""


class ModelProbe:
    """Direct ctypes access to the C model in an FMU's ``sources/``.

    Compiles ``sources/arm_model.c`` of the FMU with a small probe file
    (default visibility, so that ctypes can reach the model functions the
    FMU itself keeps hidden). Used to hold the C model to `FlexibleArm`
    function by function, and to time one right-hand-side call in C.

    Parameters
    ----------
    fmu : path-like
        An FMU built by `build`.
    workdir : path-like
        Directory for the extracted sources and the probe library.

    Examples
    --------
    >>> import tempfile, pathlib, numpy as np
    >>> from flexctl import FlexibleArm
    >>> from flexctl.fmu import build, ModelProbe
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> probe = ModelProbe(build(d / "arm.fmu"), d / "probe")
    >>> q = np.array([0.1, 0.4, 0.01, 0.0, 0.002, 0.0])
    >>> B = FlexibleArm().mass_matrix(q)
    >>> bool(np.allclose(probe.mass_matrix(q), B, rtol=0, atol=1e-14 * np.abs(B).max()))
    True
    """

    def __init__(self, fmu: str | os.PathLike, workdir: str | os.PathLike) -> None:
        work = Path(workdir)
        src = work / "sources"
        src.mkdir(parents=True, exist_ok=True)
        with zipfile.ZipFile(fmu) as z:
            for name in z.namelist():
                if name.startswith("sources/") and not name.endswith("/"):
                    (src / Path(name).name).write_bytes(z.read(name))
        (work / "probe.c").write_text(_PROBE_C)
        lib = work / "probe.so"
        cmd = [_compiler(), "-std=c99", "-D_POSIX_C_SOURCE=200809L", "-Wall", "-Wextra", "-Werror", "-O2",
               "-fPIC", "-shared", f"-I{src}", "-o", str(lib), str(work / "probe.c"), str(src / "arm_model.c"),
               str(src / "arm_solver.c"), "-lm"]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            raise BuildError(f"flexctl.fmu: compiling the model probe failed:\n{proc.stderr.strip()}")
        self._lib = ctypes.CDLL(str(lib))
        self.n_q = self._lib.probe_nq()
        self.n_p = self._lib.probe_np()
        self._lib.probe_time_rhs.restype = ctypes.c_double
        self._lib.probe_time_rhs.argtypes = [ctypes.c_void_p] * 3 + [ctypes.c_long]
        self._lib.probe_time_steps.restype = ctypes.c_double
        self._lib.probe_time_steps.argtypes = ([ctypes.c_void_p] * 3 + [ctypes.c_double, ctypes.c_long,
                                               ctypes.c_double, ctypes.c_void_p])

    @staticmethod
    def _ptr(a: np.ndarray) -> ctypes.c_void_p:
        return ctypes.c_void_p(a.ctypes.data)

    def _vec(self, x: Any, n: int) -> np.ndarray:
        a = np.ascontiguousarray(x, dtype=float)
        if a.shape != (n,):
            raise ValueError(f"ModelProbe: expected shape ({n},), got {a.shape}")
        return a

    def params_vector(self, params: ArmParameters) -> np.ndarray:
        """The tunable parameters of `params`, in the FMU's order."""
        return np.array([getattr(params, f) for f in TUNABLE])

    def mass_matrix(self, q: Any) -> np.ndarray:
        """``arm_mass_matrix``: B(q)."""
        B = np.zeros((self.n_q, self.n_q))
        self._lib.probe_mass_matrix(self._ptr(self._vec(q, self.n_q)), self._ptr(B))
        return B

    def bias_forces(self, q: Any, dq: Any) -> np.ndarray:
        """``arm_bias_forces``: h(q, dq)."""
        h = np.zeros(self.n_q)
        self._lib.probe_bias_forces(self._ptr(self._vec(q, self.n_q)), self._ptr(self._vec(dq, self.n_q)),
                                    self._ptr(h))
        return h

    def forward_dynamics(self, params: ArmParameters, q: Any, dq: Any, u: Any) -> tuple[int, np.ndarray]:
        """``arm_forward_dynamics`` with the tunables of `params`; returns (result code, ddq)."""
        ddq = np.full(self.n_q, np.nan)
        p = self._vec(self.params_vector(params), self.n_p)
        code = self._lib.probe_forward_dynamics(self._ptr(p), self._ptr(self._vec(q, self.n_q)),
                                                self._ptr(self._vec(dq, self.n_q)),
                                                self._ptr(self._vec(u, 2)), self._ptr(ddq))
        return int(code), ddq

    def outputs(self, x: Any) -> np.ndarray:
        """``arm_outputs``: the plant outputs in `plant_signals` order."""
        n_y = 2 * self.n_q + 6  # the states, then tip, tip_angle, tip_deflection
        y = np.zeros(n_y)
        self._lib.probe_outputs(self._ptr(self._vec(x, 2 * self.n_q)), self._ptr(y))
        return y

    def time_rhs(self, params: ArmParameters, x: Any, u: Any, n: int) -> float:
        """Mean wall time of one ``arm_rhs`` call over `n` calls, timed in C [s]."""
        p = self._vec(self.params_vector(params), self.n_p)
        return float(self._lib.probe_time_rhs(self._ptr(p), self._ptr(self._vec(x, 2 * self.n_q)),
                                              self._ptr(self._vec(u, 4)), int(n)))

    def time_steps(self, params: ArmParameters, x: Any, u: Any, H: float, n: int,
                   rtol: float) -> tuple[float, np.ndarray, int]:
        """Integrate `n` communication steps of `H` in C, as ``fmiXDoStep`` does (``arm_solver_advance``).

        Returns the wall time [s], the final state and the number of rhs calls.
        """
        p = self._vec(self.params_vector(params), self.n_p)
        xx = self._vec(x, 2 * self.n_q).copy()
        n_rhs = np.zeros(1)
        wall = float(self._lib.probe_time_steps(self._ptr(p), self._ptr(xx), self._ptr(self._vec(u, 4)),
                                                float(H), int(n), float(rtol), self._ptr(n_rhs)))
        if wall < 0:
            raise RuntimeError(f"ModelProbe.time_steps: integration failed (result code {int(-1 - wall)})")
        return wall, xx, int(n_rhs[0])


# ---------------------------------------------------------------- command line
def main(argv: Sequence[str] | None = None) -> int:
    """``python -m flexctl.fmu build ...``: the same as ``flexctl fmu build ...``.

    It is the ``fmu`` command of the ``flexctl`` command line: the same
    options, and a user error prints one line and returns status 2.

    Examples
    --------
    >>> import contextlib, io
    >>> from flexctl.fmu import main
    >>> err = io.StringIO()
    >>> with contextlib.redirect_stderr(err):
    ...     status = main(["build", "-o", "arm.txt"])
    >>> status, len(err.getvalue().splitlines())
    (2, 1)
    """
    from .cli import main as cli_main

    return cli_main(["fmu", *(sys.argv[1:] if argv is None else argv)])


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
