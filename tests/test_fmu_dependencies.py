"""The FMU's dependency metadata (flexctl.fmu.model_dependencies) against the binary, numerically.

Each known is perturbed in turn and every unknown is watched, in
initialization mode and after it (model exchange, continuous-time mode). The
sets of unknowns that change must equal the XML's dependency lists both
ways: nothing missing, nothing spurious.
"""

from __future__ import annotations

import ctypes
from pathlib import Path

import numpy as np
import pytest

import fmpy
from fmpy import read_model_description

from flexctl import plant_signals
from flexctl.fmu import TUNABLE, model_dependencies

pytestmark = pytest.mark.needs_cc

SIG = plant_signals(2)
STATES, INPUTS = SIG.names("states"), SIG.names("inputs")
# A generic point: every state, input and tunable parameter non-zero, so that no
# structural dependency hides behind a zero factor (e.g. Coulomb friction and its velocity scale).
X0 = np.array([0.3, -0.7, 0.01, -0.002, 0.004, 0.001, 0.02, -0.03, 0.1, 0.3, -0.05, 0.2])
U0 = np.array([0.05, -0.02, 0.01, 0.003])
P0 = {"zeta1": 0.03, "zeta2": 0.02, "viscous1": 0.1, "viscous2": 0.05, "coulomb1": 0.02, "coulomb2": 0.01,
      "coulomb_velocity": 0.05}


@pytest.fixture(scope="module")
def fmus(plant_fmus):
    """The extracted plant FMUs, FMI 2 and 3 (built once per run, conftest)."""
    return {v: unz for v, (_, unz) in plant_fmus.items()}


def xml_dependencies(md) -> dict[str, dict[str, set[str]]]:
    """The dependency lists as fmpy reads them from modelDescription.xml, by name."""
    def table(unknowns):
        return {u.variable.name: {k.name for k in u.dependencies} for u in unknowns}
    return {"outputs": table(md.outputs), "derivatives": table(md.derivatives),
            "initial": table(md.initialUnknowns)}


class Model:
    """A model-exchange instance of either FMI version, with name-based access."""

    def __init__(self, unzipdir: Path):
        self.md = read_model_description(unzipdir)
        self.v3 = self.md.fmiVersion.startswith("3")
        self.var = {v.name: v for v in self.md.modelVariables}
        cls = fmpy.fmi3.FMU3Model if self.v3 else fmpy.fmi2.FMU2Model
        self.fmu = cls(guid=self.md.guid, unzipDirectory=str(unzipdir),
                       modelIdentifier=self.md.modelExchange.modelIdentifier, instanceName="deps")
        self.fmu.instantiate()
        if self.v3:
            self.fmu.enterInitializationMode(tolerance=1e-9)
        else:
            self.fmu.setupExperiment(tolerance=1e-9)
            self.fmu.enterInitializationMode()
        self.phase = "init"

    def set(self, values: dict[str, float]) -> None:
        vrs = [self.var[n].valueReference for n in values]
        (self.fmu.setFloat64 if self.v3 else self.fmu.setReal)(vrs, list(values.values()))

    def get(self, names: list[str]) -> np.ndarray:
        vrs = [self.var[n].valueReference for n in names]
        return np.array((self.fmu.getFloat64 if self.v3 else self.fmu.getReal)(vrs))

    def start_continuous_time(self) -> None:
        self.fmu.exitInitializationMode()
        if self.v3:
            self.fmu.updateDiscreteStates()
        else:
            self.fmu.newDiscreteStates()
        self.fmu.enterContinuousTimeMode()
        self.phase = "continuous"

    def set_states(self, x: np.ndarray) -> None:
        self.fmu.setContinuousStates((ctypes.c_double * x.size)(*x), x.size)

    def set_parameters(self, values: dict[str, float]) -> None:
        """Tunable parameters after initialization: in event mode, as the standard allows."""
        self.fmu.enterEventMode()
        self.set(values)
        if self.v3:
            self.fmu.updateDiscreteStates()
        else:
            self.fmu.newDiscreteStates()
        self.fmu.enterContinuousTimeMode()


def perturbed(value: float) -> float:
    return value + 1e-3 * (1.0 + abs(value))


def measure(m: Model, knowns: dict[str, float], unknowns: list[str], setter) -> dict[str, set[str]]:
    """Set each known to a perturbed value and back; which unknowns changed (bit for bit)."""
    base = m.get(unknowns)
    found: dict[str, set[str]] = {u: set() for u in unknowns}
    for name, value in knowns.items():
        setter(name, perturbed(value))
        now = m.get(unknowns)
        setter(name, value)
        assert np.array_equal(m.get(unknowns), base)  # restored exactly: no hidden state
        for u, a, b in zip(unknowns, base, now):
            if a != b:
                found[u].add(name)
    return found


def all_knowns() -> dict[str, float]:
    return {**dict(zip(STATES, X0)), **dict(zip(INPUTS, U0)), **P0}


@pytest.mark.parametrize("version", [2, 3])
def test_initial_unknowns_match_the_xml_both_ways(fmus, version):
    """Initialization mode: knowns are the inputs and every variable with initial="exact"."""
    m = Model(fmus[version])
    xml = xml_dependencies(m.md)["initial"]
    exact = {v.name: float(v.start) for v in m.md.modelVariables
             if v.initial == "exact" and v.causality in ("parameter", "output")}
    knowns = {**exact, **all_knowns()}
    m.set(knowns)
    unknowns = list(xml)
    assert set(unknowns) == {f"der({s})" for s in STATES} | {"tip[0]", "tip[1]", "tip_angle[0]", "tip_angle[1]",
                                                           "tip_deflection[0]", "tip_deflection[1]"}
    found = measure(m, knowns, unknowns, lambda n, v: m.set({n: v}))
    assert found == xml
    # the case: every acceleration depends on every damping and friction parameter
    for s in STATES[6:]:
        assert set(TUNABLE) <= xml[f"der({s})"], s
    assert xml == {k: set(v) for k, v in model_dependencies(fmi_version=version).initial_unknowns.items()}


@pytest.mark.parametrize("version", [2, 3])
def test_outputs_and_derivatives_match_the_xml_both_ways(fmus, version):
    """Continuous-time mode: knowns are the states, the inputs, time (and the parameters in FMI 3)."""
    m = Model(fmus[version])
    m.set({**dict(zip(INPUTS, U0)), **P0})
    m.start_continuous_time()
    x = X0.copy()
    m.set_states(x)
    xml = xml_dependencies(m.md)
    outputs, derivatives = list(xml["outputs"]), list(xml["derivatives"])
    assert derivatives == [f"der({s})" for s in STATES]   # the order of the continuous states

    def set_known(name, value):
        if name in STATES:
            x[STATES.index(name)] = value
            m.set_states(x)
        elif name == "time":
            m.fmu.setTime(value)
        elif name in INPUTS:
            m.set({name: value})
        else:
            m.set_parameters({name: value})

    knowns = {**dict(zip(STATES, X0)), **dict(zip(INPUTS, U0)), "time": 0.0}
    if version == 3:
        knowns.update(P0)
        knowns.update({v.name: float(v.start) for v in m.md.modelVariables
                       if v.causality == "parameter" and v.name not in P0})
    found = measure(m, knowns, outputs + derivatives, set_known)
    assert {k: found[k] for k in outputs} == xml["outputs"]
    assert {k: found[k] for k in derivatives} == xml["derivatives"]
    assert "theta[0]" not in xml["derivatives"]["der(dtheta[0])"]   # a planar arm: no gravity
