"""Controller FMUs (flexctl.fmu.build_controller, fmu/ctrl_instance.c) co-simulated with the plant FMU."""

from __future__ import annotations

import ctypes
import zipfile
from pathlib import Path

import numpy as np
import pytest

import fmpy
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from flexctl.controllers import nf_smc, smc, super_twisting
from flexctl.fmu import build_controller, controller_inputs
from flexctl.loops import simulate_batch

pytestmark = pytest.mark.needs_cc

TS, STOP = 1e-3, 10.0
FACTORIES = {"sta": super_twisting, "nfsmc": nf_smc, "smc": smc}
INPUTS = controller_inputs(2)


@pytest.fixture(scope="module")
def fmus(plant_fmus, controller_fmus):
    """Plant FMUs (FMI 2, 3) and controller FMUs (every law, FMI 2 and 3), with extracted copies
    (built once per run, conftest)."""
    assert set(FACTORIES) == {name for name, _ in controller_fmus}
    return {**{("arm", v): f for v, f in plant_fmus.items()}, **controller_fmus}


class Slave:
    """An fmpy co-simulation instance of either version, by variable name, with its log."""

    def __init__(self, unzipdir: Path, name: str, tolerance: float | None = 1e-12):
        md = read_model_description(unzipdir)
        self.v3 = md.fmiVersion.startswith("3")
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.messages: list[str] = []
        if self.v3:
            self.fmu = fmpy.fmi3.FMU3Slave(guid=md.guid, unzipDirectory=str(unzipdir),
                                           modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
            self.fmu.instantiate(logMessage=lambda env, status, cat, msg: self.messages.append(msg.decode()))
            self.fmu.enterInitializationMode(tolerance=tolerance)
        else:
            self.fmu = fmpy.fmi2.FMU2Slave(guid=md.guid, unzipDirectory=str(unzipdir),
                                           modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
            cb = fmpy.fmi2.fmi2CallbackFunctions()
            cb.logger = fmpy.fmi2.fmi2CallbackLoggerTYPE(
                lambda env, inst, status, cat, msg: self.messages.append(msg.decode()))
            cb.allocateMemory = fmpy.fmi2.fmi2CallbackAllocateMemoryTYPE(fmpy.calloc)
            cb.freeMemory = fmpy.fmi2.fmi2CallbackFreeMemoryTYPE(fmpy.free)
            from fmpy.logging import addLoggerProxy
            addLoggerProxy(ctypes.byref(cb))
            self._cb = cb
            self.fmu.instantiate(callbacks=cb)
            self.fmu.setupExperiment(tolerance=tolerance)
            self.fmu.enterInitializationMode()

    def set(self, values: dict[str, float]) -> None:
        (self.fmu.setFloat64 if self.v3 else self.fmu.setReal)([self.vr[n] for n in values], list(values.values()))

    def get(self, names: list[str]) -> list[float]:
        return (self.fmu.getFloat64 if self.v3 else self.fmu.getReal)([self.vr[n] for n in names])

    def step(self, t: float, h: float) -> None:
        self.fmu.doStep(t, h)


def cosimulate(plant: Slave, ctrl: Slave, stop: float = STOP, jacobi: bool = False,
               atol: float | None = 1e-14) -> dict[str, np.ndarray]:
    """A small master at Ts: plant outputs -> controller inputs -> torque -> plant, then both step.

    Gauss-Seidel (default): the controller reads y(t_k) and its torque tau_k drives the plant
    over [t_k, t_k+1), the sampled-data loop of flexctl.loops. ``jacobi=True``: every value is
    exchanged after both steps, as libcosim's fixed-step algorithm does.
    """
    if atol is not None:
        plant.set({"solver_atol": atol})
    plant.fmu.exitInitializationMode()
    ctrl.fmu.exitInitializationMode()
    n = int(round(stop / TS))
    theta, tau = np.empty((n + 1, 2)), np.empty((n + 1, 2))
    y = plant.get(INPUTS)
    ctrl.set(dict(zip(INPUTS, y)))
    u = ctrl.get(["tau[0]", "tau[1]"])
    for k in range(n + 1):
        theta[k] = y[:2]
        if not jacobi:
            ctrl.set(dict(zip(INPUTS, y)))
            u = ctrl.get(["tau[0]", "tau[1]"])
        tau[k] = u
        if k == n:
            break
        plant.set({"tau[0]": u[0], "tau[1]": u[1]})
        ctrl.step(k * TS, TS)
        plant.step(k * TS, TS)
        if jacobi:        # both outputs are read before either input is set
            u = ctrl.get(["tau[0]", "tau[1]"])
        y = plant.get(INPUTS)
        if jacobi:
            ctrl.set(dict(zip(INPUTS, y)))
    return {"theta": theta, "tau": tau}


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("controller", list(FACTORIES))
def test_controller_fmus_validate(fmus, controller, version):
    path, _ = fmus[controller, version]
    assert validate_fmu(str(path)) == []
    md = read_model_description(path)
    assert [v.name for v in md.modelVariables if v.causality == "input"] == INPUTS
    assert [v.name for v in md.modelVariables if v.causality == "output"] == ["tau[0]", "tau[1]", "s[0]", "s[1]"]
    tunable = {v.name for v in md.modelVariables if v.variability == "tunable"}
    assert {"theta0[0]", "thetaF[1]", "tf[0]", "lam[0]", "lam[1]"} <= tunable
    assert md.modelExchange is None and md.coSimulation is not None
    names = {Path(n).name for n in zipfile.ZipFile(path).namelist()}
    assert {"arm_control.c", "ctrl_instance.c", "fmi_common.c", f"fmi{version}.c"} <= names


@pytest.mark.parametrize("controller", list(FACTORIES))
def test_plant_and_controller_fmus_match_simulate_batch(fmus, controller):
    """10 s of the paper's move at 1 ms: fmpy master over the two FMUs against the batched loop."""
    got = cosimulate(Slave(fmus["arm", 2][1], "arm"), Slave(fmus[controller, 2][1], controller))
    T = np.arange(int(round(STOP / TS)) + 1) * TS
    ref = simulate_batch(FACTORIES[controller](dt=TS), T, np.zeros((2, T.size)), substeps=20)
    err = np.abs(got["theta"] - ref.theta[0]).max()
    assert err < 1e-9, err
    assert np.abs(got["tau"] - ref.tau[0]).max() < 1e-6
    assert abs(got["theta"][-1, 0] - 0.5) < 1e-3     # the move was made


def test_fmi3_plant_and_controller_match_fmi2(fmus):
    a = cosimulate(Slave(fmus["arm", 3][1], "arm"), Slave(fmus["sta", 3][1], "sta"), stop=2.0)
    b = cosimulate(Slave(fmus["arm", 2][1], "arm"), Slave(fmus["sta", 2][1], "sta"), stop=2.0)
    np.testing.assert_array_equal(a["theta"], b["theta"])


def test_gains_and_reference_are_tunable(fmus, tmp_path):
    """A gain and the reference set on the FMU act as the same values given to simulate_batch."""
    stop = 1.0
    plant, ctrl = Slave(fmus["arm", 2][1], "arm"), Slave(fmus["sta", 2][1], "sta")
    ctrl.set({"k1[0]": 12.0, "k1[1]": 9.0, "thetaF[0]": 0.3, "tf[1]": 2.0})
    got = cosimulate(plant, ctrl, stop=stop)
    T = np.arange(int(round(stop / TS)) + 1) * TS
    ref = simulate_batch(super_twisting(dt=TS), T, np.zeros((2, T.size)), thetaF=[0.3, 0.5], tf=[3.0, 2.0],
                         params={"sta_k1": [12.0, 9.0]}, substeps=20)
    assert np.abs(got["theta"] - ref.theta[0]).max() < 1e-9
    plain = simulate_batch(super_twisting(dt=TS), T, np.zeros((2, T.size)), substeps=20)
    assert np.abs(plain.theta[0] - ref.theta[0]).max() > 1e-3     # the changes matter
    # a scalar gain (NF-SMC's gamma) is one parameter for both joints
    md = read_model_description(fmus["nfsmc", 2][0])
    assert "gamma" in {v.name for v in md.modelVariables} and "gamma[0]" not in {v.name for v in md.modelVariables}


def test_sampling_holds_the_torque_between_samples(fmus):
    """Half-period steps: the law runs once per Ts, and the torque is held in between."""
    a, b = Slave(fmus["smc", 2][1], "a"), Slave(fmus["smc", 2][1], "b")
    y = {name: 0.0 for name in INPUTS}
    for s in (a, b):
        s.set(y)
        s.fmu.exitInitializationMode()
    a.step(0.0, TS)
    b.step(0.0, TS / 2)
    held = b.get(["tau[0]", "tau[1]"])
    b.set({"dtheta[0]": 0.1})                                # not a sample instant: no effect
    assert b.get(["tau[0]", "tau[1]"]) == held
    b.set({"dtheta[0]": 0.0})
    b.step(TS / 2, TS / 2)
    assert a.get(["tau[0]", "tau[1]", "s[0]", "s[1]"]) == b.get(["tau[0]", "tau[1]", "s[0]", "s[1]"])
    before = a.get(["tau[0]"])
    a.set({"dtheta[0]": -0.1})                               # a sample instant: direct feedthrough
    assert a.get(["tau[0]"]) != before


def test_bad_values_are_rejected_with_the_name(fmus, tmp_path):
    s = Slave(fmus["sta", 2][1], "sta")
    with pytest.raises(FMICallException):
        s.set({"lam[0]": 0.0})                               # lam must be > 0
    with pytest.raises(FMICallException):
        s.set({"k1[1]": -1.0})
    with pytest.raises(FMICallException):
        s.set({"tf[0]": 0.0})
    with pytest.raises(FMICallException):
        s.set({"theta0[0]": float("nan")})
    assert any("lam[0] must be > 0" in m for m in s.messages)
    assert any("k1[1] must be >= 0" in m for m in s.messages)
    s.fmu.exitInitializationMode()
    with pytest.raises(FMICallException):
        s.set({"Ts": 2e-3})                                  # fixed after initialization
    with pytest.raises(ValueError, match="controller"):
        build_controller(tmp_path / "x.fmu", "pid")
    with pytest.raises(ValueError, match="'k3'"):
        build_controller(tmp_path / "x.fmu", "sta", gains={"k3": 1.0})
    with pytest.raises(ValueError, match="k1"):
        build_controller(tmp_path / "x.fmu", "sta", gains={"k1": -1.0})
    with pytest.raises(ValueError, match="Ts"):
        build_controller(tmp_path / "x.fmu", "sta", Ts=0.0)
    with pytest.raises(ValueError, match="tf"):
        build_controller(tmp_path / "x.fmu", "sta", tf=-1.0)


def test_model_exchange_is_refused(fmus):
    md = read_model_description(fmus["sta", 2][1])
    fmu = fmpy.fmi2.FMU2Model(guid=md.guid, unzipDirectory=str(fmus["sta", 2][1]), modelIdentifier="flexarm",
                              instanceName="me")
    messages = []
    cb = fmpy.fmi2.fmi2CallbackFunctions()
    cb.logger = fmpy.fmi2.fmi2CallbackLoggerTYPE(lambda env, inst, status, cat, msg: messages.append(msg.decode()))
    cb.allocateMemory = fmpy.fmi2.fmi2CallbackAllocateMemoryTYPE(fmpy.calloc)
    cb.freeMemory = fmpy.fmi2.fmi2CallbackFreeMemoryTYPE(fmpy.free)
    from fmpy.logging import addLoggerProxy
    addLoggerProxy(ctypes.byref(cb))
    component = fmu.fmi2Instantiate(b"me", fmpy.fmi2.fmi2ModelExchange, md.guid.encode(), b"",
                                    ctypes.byref(cb), fmpy.fmi2.fmi2False, fmpy.fmi2.fmi2False)
    assert not component
    assert any("co-simulation only" in m for m in messages)


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_three_link_controller_fmu_has_per_joint_variables_and_the_engine_law(tmp_path, fmi_version):
    """A controller FMU for a three-link nominal arm: tau[0..2], s[0..2], per-joint gains and
    reference; at t = 0 its torque is the C law of the engine (CController) on the same inputs."""
    from flexctl import engine
    from flexctl.params import ArmParameters

    three = ArmParameters(n_links=3, model="exact")
    try:
        engine._library(three)
    except engine.EngineUnavailable as exc:          # the n-link C model is not in this build
        pytest.skip(f"no three-link model in this build: {exc}")
    k1, thF = [10.0, 11.0, 12.0], [0.1, -0.1, 0.1]
    out = build_controller(tmp_path / "sta3.fmu", "sta", gains={"k1": k1}, nominal=three, fmi_version=fmi_version,
                           thetaF=thF, tf=1.0)
    md = read_model_description(out)
    assert [v.name for v in md.modelVariables if v.causality == "output"] == \
        ["tau[0]", "tau[1]", "tau[2]", "s[0]", "s[1]", "s[2]"]
    names = [v.name for v in md.modelVariables]
    assert {"k1[0]", "k1[1]", "k1[2]", "thetaF[2]", "tf[2]"} <= set(names)
    inputs = [v.name for v in md.modelVariables if v.causality == "input"]
    assert inputs == controller_inputs(three.n_modes, 3)
    rng = np.random.default_rng(1)
    nq = 3 + three.n_delta
    q, dq = rng.normal(0, 0.1, nq), rng.normal(0, 0.1, nq)
    q[3:] *= 1e-3
    dq[3:] *= 1e-2
    law = super_twisting(three, dt=TS, k1=k1).law
    tau, s, _ = engine.CController(law).evaluate(np.zeros(3), q, dq, engine.reference(0.0, 0.0, thF, 1.0, arm=three),
                                                 law.validate({**law.defaults, "k1": k1}))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = fmpy.instantiate_fmu(extract(out, unzipdir=tmp_path / "x"), md)
    try:
        if fmi_version == 2:
            fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        values = dict(zip(inputs, np.r_[q[:3], dq[:3], q[3:], dq[3:]]))     # theta, dtheta, delta, ddelta
        fmu.setFloat64([vr[n] for n in values], list(values.values())) if fmi_version == 3 else \
            fmu.setReal([vr[n] for n in values], list(values.values()))
        fmu.exitInitializationMode()
        refs = [vr[f"tau[{i}]"] for i in range(3)] + [vr[f"s[{i}]"] for i in range(3)]
        y = fmu.getFloat64(refs) if fmi_version == 3 else fmu.getReal(refs)
    finally:
        fmu.terminate()
        fmu.freeInstance()
    np.testing.assert_array_equal(y[:3], tau)
    np.testing.assert_array_equal(y[3:], s)


@pytest.mark.parametrize("key, factory", [("sta", super_twisting), ("nfsmc", nf_smc), ("smc", smc)])
def test_law_block_is_the_key_s_factory_at_the_sample_period(key, factory):
    """`law_block` maps a key to the block whose law the FMU runs: the factory's law, dt = Ts (the
    equivalent control looks Ts/2 ahead, as the sampled-data block does)."""
    from flexctl import ArmParameters
    from flexctl.fmi.controller import CONTROLLERS, law_block

    nominal = ArmParameters(mp=0.2)
    law, ref = law_block(key, nominal, 2e-3).law, factory(nominal, dt=2e-3).law
    assert key in CONTROLLERS and type(law) is type(ref)
    assert law.prediction == ref.prediction == pytest.approx(1e-3)
    assert law.model.params == nominal
    assert {g: np.asarray(v).tolist() for g, v in law.defaults.items()} == \
        {g: np.asarray(v).tolist() for g, v in ref.defaults.items()}


@pytest.mark.parametrize("args, words", [(("pid",), "'pid'"), (("sta", None, 0.0), "Ts"), (("sta", None, True), "Ts")])
def test_law_block_names_the_bad_argument(args, words):
    from flexctl.fmi.controller import law_block

    with pytest.raises(ValueError, match=words):
        law_block(*args)
