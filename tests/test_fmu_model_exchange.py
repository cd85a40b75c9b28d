"""FMI 3 Model Exchange of the plant FMU (fmu/fmi3.c) under fmpy, against the Python plant."""

from __future__ import annotations

import ctypes
from pathlib import Path

import numpy as np
import pytest
import control as ct

import fmpy
from fmpy import read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException

from flexctl import ArmParameters, arm_plant, plant_signals
from flexctl.fmu import nominal_values

pytestmark = pytest.mark.needs_cc

STATES = plant_signals(2).names("states")
FRICTION = {"viscous1": 0.1, "coulomb2": 0.02, "coulomb_velocity": 0.05, "zeta1": 0.03}


@pytest.fixture(scope="module")
def fmu3(plant_fmus):
    """The FMI 3 plant FMU and its extracted copy (built once per run, conftest)."""
    return plant_fmus[3]


def test_fmi3_model_exchange_under_cvode_matches_the_python_plant(fmu3):
    """Step torques, friction and damping on; CVode at rtol 1e-12 against RK (DOP853) at rtol 1e-13."""
    T = np.linspace(0.0, 1.0, 101)
    U = np.zeros((4, T.size))
    U[0], U[1] = 0.05, 0.02
    x0 = {"delta[0]": 0.005, "dtheta[1]": 0.2}
    X0 = np.zeros(12)
    for k, v in x0.items():
        X0[STATES.index(k)] = v
    plant = arm_plant(ArmParameters().replace(**FRICTION))
    ref = ct.input_output_response(plant, T, U, X0, solve_ivp_method="DOP853",
                                   solve_ivp_kwargs=dict(rtol=1e-13, atol=1e-15))
    res = simulate_fmu(str(fmu3[0]), fmi_type="ModelExchange", stop_time=1.0, output_interval=0.01,
                       relative_tolerance=1e-12, start_values={"tau[0]": 0.05, "tau[1]": 0.02, **x0, **FRICTION},
                       output=["theta[0]", "theta[1]", "tip_deflection[0]", "tip_deflection[1]"])
    idx = np.searchsorted(res["time"], T - 1e-9)
    assert np.allclose(res["time"][idx], T, atol=1e-9)
    for name in ("theta[0]", "theta[1]"):
        err = np.abs(res[name][idx] - ref.outputs[name]).max()
        assert err < 1e-9, (name, err)
    for name in ("tip_deflection[0]", "tip_deflection[1]"):
        assert np.abs(res[name][idx] - ref.outputs[name]).max() < 1e-10
    assert np.abs(ref.outputs["theta[0]"]).max() > 0.05          # the arm moved


class ME3:
    """A raw FMI 3 model-exchange instance, in continuous-time mode at a given state."""

    def __init__(self, unzipdir: Path, x: np.ndarray, u: dict[str, float]):
        self.md = read_model_description(unzipdir)
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.fmu = fmpy.fmi3.FMU3Model(guid=self.md.guid, unzipDirectory=str(unzipdir),
                                       modelIdentifier="flexarm", instanceName="me")
        self.fmu.instantiate()
        self.fmu.enterInitializationMode()
        self.fmu.setFloat64([self.vr[k] for k in u], list(u.values()))
        self.fmu.exitInitializationMode()
        self.fmu.updateDiscreteStates()
        self.fmu.enterContinuousTimeMode()
        self.set_states(x)

    def set_states(self, x: np.ndarray) -> None:
        self.fmu.setContinuousStates((ctypes.c_double * x.size)(*x), x.size)

    def derivatives(self) -> np.ndarray:
        dx = (ctypes.c_double * 12)()
        self.fmu.getContinuousStateDerivatives(dx, 12)
        return np.array(dx)


X = np.array([0.3, -0.7, 0.01, -0.002, 0.004, 0.001, 0.5, -0.2, 0.1, 0.3, -0.05, 0.2])


def test_fmi3_me_derivatives_nominals_and_directional_derivatives(fmu3):
    me = ME3(fmu3[1], X, {"tau[0]": 0.05, "tau[1]": -0.02, **FRICTION})
    plant = arm_plant(ArmParameters().replace(**FRICTION))
    u = np.array([0.05, -0.02, 0.0, 0.0])
    f = plant.updfcn(0.0, X, u, plant.params)
    np.testing.assert_allclose(me.derivatives(), f, rtol=1e-11, atol=1e-12 * np.abs(f).max())
    n = ctypes.c_size_t()
    me.fmu.fmi3GetNumberOfContinuousStates(me.fmu.component, ctypes.byref(n))
    assert n.value == 12
    nom = (ctypes.c_double * 12)()
    me.fmu.getNominalsOfContinuousStates(nom, 12)
    assert list(nom) == [nominal_values()[s] for s in STATES]
    # the Jacobian of der(x) wrt x by directional derivatives, against central differences
    ders = [me.vr[f"der({s})"] for s in STATES]
    J = np.column_stack([me.fmu.getDirectionalDerivative(ders, [me.vr[s]], [1.0]) for s in STATES])
    J_fd = np.empty((12, 12))
    for j in range(12):
        e = np.zeros(12)
        e[j] = 1e-6 * (1 + abs(X[j]))
        J_fd[:, j] = (plant.updfcn(0, X + e, u, plant.params) - plant.updfcn(0, X - e, u, plant.params)) / (2 * e[j])
    scale = np.abs(J_fd).max(axis=1, keepdims=True) + 1e-12
    assert np.all(np.abs(J - J_fd) <= 1e-6 * scale)


def test_fmi3_me_fmu_state_round_trip(fmu3):
    me = ME3(fmu3[1], X, {"tau[0]": 0.05})
    before = me.derivatives()
    state = me.fmu.getFMUState()
    blob = me.fmu.serializeFMUState(state)
    me.set_states(X * 1.1)
    me.fmu.setFloat64([me.vr["tau[0]"]], [0.0])
    assert not np.array_equal(me.derivatives(), before)
    me.fmu.setFMUState(state)
    assert np.array_equal(me.derivatives(), before)
    me.set_states(X * 0.9)
    me.fmu.setFMUState(me.fmu.deserializeFMUState(blob))
    assert np.array_equal(me.derivatives(), before)


def test_fmi3_me_rejects_co_simulation_calls_and_wrong_order(fmu3):
    me = ME3(fmu3[1], X, {})
    with pytest.raises(FMICallException):
        me.fmu.fmi3DoStep(me.fmu.component, 0.0, 1e-3, True, None, None, None, None)
    with pytest.raises(FMICallException):
        me.fmu.updateDiscreteStates()                 # continuous-time mode, not event mode
    me.fmu.enterEventMode()
    me.fmu.updateDiscreteStates()
    me.fmu.enterContinuousTimeMode()
    me.fmu.terminate()
    with pytest.raises(FMICallException):
        me.fmu.setContinuousStates((ctypes.c_double * 12)(*X), 12)
