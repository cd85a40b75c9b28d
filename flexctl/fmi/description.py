"""The FMUs' model descriptions: ``modelDescription.xml`` (FMI 2.0 and 3.0) and ``buildDescription.xml``.

The variables and value references are those of the C header
(`flexctl.native.variables`); the model structure (`model_dependencies`) is
derived from the equations of motion; `source_date_epoch` makes builds
reproducible.
"""

from __future__ import annotations

import os
import time
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._version import __version__
from ..model.arm import FlexibleArm
from ..model.params import ArmParameters
from ..model.signal_table import plant_signals
from ..native.toolchain import BuildError
from ..native.variables import (DEFAULT_TOLERANCE, LOG_CATEGORIES, Layout, Variable, arm_parameters,
                                plant_layout, tunable)

__all__ = ["MODEL_IDENTIFIER", "DEFAULT_STEP_SIZE", "DEFAULT_STOP_TIME", "Dependencies", "model_variables",
           "model_dependencies", "fmi_version_number", "source_date_epoch", "model_description",
           "controller_description", "build_description", "indent_xml", "xml_number"]

MODEL_IDENTIFIER = "flexarm"
DEFAULT_STEP_SIZE = 1e-3     # DefaultExperiment stepSize (communication step) [s]
DEFAULT_STOP_TIME = 10.0     # DefaultExperiment stopTime [s]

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


def fmi_version_number(fmi_version: Any) -> int:
    """`fmi_version` checked: 2 or 3 (an int; not a bool).

    Raises
    ------
    ValueError
        For anything else (the message names ``fmi_version`` and the value).

    Examples
    --------
    >>> from flexctl.fmi.description import fmi_version_number
    >>> fmi_version_number(3)
    3
    """
    if isinstance(fmi_version, bool) or fmi_version not in (2, 3):
        raise ValueError(f"flexctl.fmu: fmi_version must be 2 or 3, got {fmi_version!r}")
    return int(fmi_version)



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
    p = arm_parameters(params)
    fmi_version_number(fmi_version)
    return list(plant_layout(p).variables)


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
    p = arm_parameters(params)
    version = fmi_version_number(fmi_version)
    arm = FlexibleArm(p)
    lay = plant_layout(p)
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


def indent_xml(root: ET.Element) -> bytes:
    """`root` as an indented UTF-8 XML document (with its declaration).

    Examples
    --------
    >>> import xml.etree.ElementTree as ET
    >>> from flexctl.fmi.description import indent_xml
    >>> indent_xml(ET.Element("a", b="1")).decode().splitlines()
    ['<?xml version="1.0" encoding="UTF-8"?>', '<a b="1" />']
    """
    ET.indent(root, space="  ")
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="utf-8") + b"\n"


def xml_number(x: float) -> str:
    """A real number as an XML attribute: the shortest text that reads back to the same double.

    Examples
    --------
    >>> from flexctl.fmi.description import xml_number
    >>> xml_number(1e-3), xml_number(10)
    ('0.001', '10.0')
    """
    return repr(float(x))


def _units(lay: Layout) -> ET.Element:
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
    return ET.Element("DefaultExperiment", startTime="0.0", stopTime=xml_number(DEFAULT_STOP_TIME),
                      tolerance=xml_number(DEFAULT_TOLERANCE), stepSize=xml_number(DEFAULT_STEP_SIZE))


# FMI-LS-REF (the layout of modelica/Reference-FMUs PR #684): a manifest and the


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
        attrs["start"] = xml_number(v.start)
    if v.unit:
        attrs["unit"] = v.unit
    if v.nominal is not None:
        attrs["nominal"] = xml_number(v.nominal)
    return attrs


def _type_definitions(lay: Layout, fmi_version: int) -> ET.Element:
    """One declared type per unit (its quantity), identical in FMI 2 and FMI 3."""
    td = ET.Element("TypeDefinitions")
    for unit in sorted({v.unit for v in lay.variables if v.unit in _QUANTITIES}, key=_QUANTITIES.get):
        q = _QUANTITIES[unit]
        if fmi_version == 2:
            ET.SubElement(ET.SubElement(td, "SimpleType", name=q), "Real", quantity=q, unit=unit)
        else:
            ET.SubElement(td, "Float64Type", name=q, quantity=q, unit=unit)
    return td


def _append_sections(root: ET.Element, lay: Layout, fmi_version: int, experiment: ET.Element) -> None:
    """The sections every model description has, in the standard's order: units, types, log categories and
    the default experiment."""
    root.append(_units(lay))
    root.append(_type_definitions(lay, fmi_version))
    root.append(_log_categories())
    root.append(experiment)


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
    return dict(modelName=model_name, description=description, version=__version__,
                generationTool=f"flexctl {__version__} (flexctl.fmu)", generationDateAndTime=_timestamp(epoch),
                variableNamingConvention="structured")


def model_description(p: ArmParameters, lay: Layout, guid: str, fmi_version: int, sources: list[str],
                       epoch: int) -> bytes:
    """The plant FMU's ``modelDescription.xml``: ModelExchange and CoSimulation, the variables of `lay`, the
    model structure of `model_dependencies`, `sources` the C files and `epoch` the generation time.

    Examples
    --------
    >>> from flexctl import ArmParameters
    >>> from flexctl.fmi.description import model_description
    >>> from flexctl.native.variables import plant_layout
    >>> p = ArmParameters()
    >>> xml = model_description(p, plant_layout(p), "{0}", 3, ["fmi3.c"], 0).decode()
    >>> 'fmiVersion="3.0"' in xml, 'instantiationToken="{0}"' in xml
    (True, True)
    """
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
        _append_sections(root, lay, fmi_version, _default_experiment())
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
        _append_sections(root, lay, fmi_version, _default_experiment())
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
    return indent_xml(root)


def build_description(sources: list[str]) -> bytes:
    """``sources/buildDescription.xml`` of an FMI 3 FMU: one C99 source file set.

    Examples
    --------
    >>> from flexctl.fmi.description import build_description
    >>> b'SourceFile name="fmi3.c"' in build_description(["fmi3.c"])
    True
    """
    root = ET.Element("fmiBuildDescription", fmiVersion="3.0")
    bc = ET.SubElement(root, "BuildConfiguration", modelIdentifier=MODEL_IDENTIFIER)
    sfs = ET.SubElement(bc, "SourceFileSet", language="C99")
    for s in sources:
        ET.SubElement(sfs, "SourceFile", name=s)
    return indent_xml(root)



def controller_description(controller: str, lay: Layout, guid: str, fmi_version: int, sources: list[str],
                            epoch: int, Ts: float) -> bytes:
    """The controller FMU's ``modelDescription.xml`` (co-simulation only; `lay` from
    `flexctl.fmi.controller`): every output depends on every measurement."""
    desc = (f"Sampled-data {controller} controller of flexctl (the C laws of fmu/arm_control.c): the law at "
            f"every Ts, the eq. 41 reference inside, direct feedthrough of the measurements at a sample instant")
    common = _header_attrs(f"flexctl {controller} controller", desc, epoch)
    index = {v.name: i + 1 for i, v in enumerate(lay.variables)}
    inputs = [v for v in lay.variables if v.causality == "input"]
    outputs = [v for v in lay.variables if v.causality == "output"]
    params = [v for v in lay.variables if v.causality == "parameter"]
    experiment = ET.Element("DefaultExperiment", startTime="0.0", stopTime=xml_number(DEFAULT_STOP_TIME),
                            stepSize=xml_number(Ts))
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
    _append_sections(root, lay, fmi_version, experiment)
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
    return indent_xml(root)
