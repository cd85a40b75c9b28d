"""The native plant FMU (flexctl.fmu, fmu/*.c) against the Python plant and the FMI rules."""

from __future__ import annotations

import ctypes
import math
import os
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
import control as ct

import fmpy
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from flexctl import ArmParameters, FlexibleArm, arm_plant, plant_signals
from flexctl.fmu import TUNABLE, BuildError, ModelProbe, build, fmi_headers_dir, main

from conftest import check_directional_derivatives

pytestmark = pytest.mark.needs_cc

STOP, H, HOLD = 5.0, 1e-3, 1e-2   # test horizon, communication step, input hold [s]


# ----------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def fmus(plant_fmus):
    """FMI 2 and FMI 3 FMUs of the default arm with extracted copies (built once per run, conftest)."""
    return plant_fmus


def held_torques(t: np.ndarray) -> np.ndarray:
    """Chirp (0.2 Hz rising at 0.48 Hz/s) plus torque steps at 1 s and 2.5 s, on both joints [N m]."""
    f = 0.2 + 0.48 * t
    return np.vstack([0.05 * np.sin(2 * np.pi * f * t) + 0.03 * (t >= 1.0),
                      0.02 * np.sin(2 * np.pi * 1.3 * f * t) - 0.01 * (t >= 2.5)])


@pytest.fixture(scope="module")
def chirp():
    """The test input, sampled every HOLD and held: an fmpy input table and the Python reference.

    A co-simulation master holds inputs over a communication step; the
    Python plant sees the same staircase through a 1 ns ramp at each switch.
    """
    tk = np.arange(round(STOP / HOLD)) * HOLD
    uk = held_torques(tk)
    t_tab = np.ravel(np.column_stack([tk, tk + HOLD - H]))  # fmpy samples at multiples of H only
    table = np.zeros(t_tab.size, dtype=[("time", float), ("tau[0]", float), ("tau[1]", float),
                                        ("d[0]", float), ("d[1]", float)])
    table["time"] = t_tab
    table["tau[0]"], table["tau[1]"] = np.repeat(uk, 2, axis=1)
    T = np.append(np.ravel(np.column_stack([tk, tk + HOLD - 1e-9])), STOP)
    U = np.zeros((4, T.size))
    U[:2, :-1] = np.repeat(uk, 2, axis=1)
    U[:2, -1] = uk[:, -1]
    # The block with its C twin (equal to the Python model to 1e-12, tests/test_arm_model_c.py): the
    # 500 input switches restart the integrator, 7 s here against 2 min with the Python backend.
    ref = ct.input_output_response(arm_plant(backend="c"), T, U, solve_ivp_method="RK45",
                                   solve_ivp_kwargs=dict(rtol=1e-10, atol=1e-12))
    keep = np.append(np.arange(0, T.size - 1, 2), T.size - 1)   # t = k HOLD and STOP
    return table, T[keep], {name: ref.outputs[name][keep] for name in ref.output_labels}


def sample(result, times):
    """Rows of an fmpy result at the given times."""
    idx = np.searchsorted(result["time"], times - 1e-9)
    assert np.allclose(result["time"][idx], times, atol=1e-9)
    return result[idx]


class Slave:
    """A low-level fmpy co-simulation instance with a vr lookup and captured log messages."""

    def __init__(self, unzipdir: Path, name: str = "arm", logging_on: bool = False):
        self.md = read_model_description(unzipdir)
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.v3 = self.md.fmiVersion.startswith("3")
        self.messages: list[tuple[int, str, str]] = []
        cls = fmpy.fmi3.FMU3Slave if self.v3 else fmpy.fmi2.FMU2Slave
        self.fmu = cls(guid=self.md.guid, unzipDirectory=str(unzipdir),
                       modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        if self.v3:
            def log3(env, status, category, message):
                self.messages.append((status, category.decode(), message.decode()))
            self.fmu.instantiate(loggingOn=logging_on, logMessage=log3)
        else:
            def log2(env, inst, status, category, message):
                self.messages.append((status, category.decode(), message.decode()))
            cb = fmpy.fmi2.fmi2CallbackFunctions()
            cb.logger = fmpy.fmi2.fmi2CallbackLoggerTYPE(log2)
            cb.allocateMemory = fmpy.fmi2.fmi2CallbackAllocateMemoryTYPE(fmpy.calloc)
            cb.freeMemory = fmpy.fmi2.fmi2CallbackFreeMemoryTYPE(fmpy.free)
            from fmpy.logging import addLoggerProxy
            addLoggerProxy(ctypes.byref(cb))
            self._cb = cb
            self.fmu.instantiate(callbacks=cb, loggingOn=logging_on)
        self.t = 0.0

    def init(self, **start):
        if self.v3:
            self.fmu.enterInitializationMode(tolerance=1e-9)
        else:
            self.fmu.setupExperiment(tolerance=1e-9)
            self.fmu.enterInitializationMode()
        if start:
            self.set_named(start)
        self.fmu.exitInitializationMode()

    def set_named(self, values: dict):
        vrs = [self.vr[n] for n in values]
        (self.fmu.setFloat64 if self.v3 else self.fmu.setReal)(vrs, list(values.values()))

    def get(self, names):
        return np.array((self.fmu.getFloat64 if self.v3 else self.fmu.getReal)([self.vr[n] for n in names]))

    def step(self, h=H):
        self.fmu.doStep(self.t, h)
        self.t += h

    def errors(self):
        return [m for m in self.messages if m[0] >= 3]


OUT = ["theta[0]", "theta[1]", "tip_deflection[0]", "tip_deflection[1]", "tip[0]", "dtheta[1]"]


def run(slave: Slave, n: int, seed: int) -> np.ndarray:
    """n communication steps with random held torques; the outputs after each."""
    rng = np.random.default_rng(seed)
    rows = []
    for _ in range(n):
        slave.set_named({"tau[0]": rng.uniform(-0.05, 0.05), "tau[1]": rng.uniform(-0.02, 0.02)})
        slave.step()
        rows.append(slave.get(OUT))
    return np.array(rows)


# ------------------------------------------------------------ build + XML
@pytest.mark.parametrize("version", [2, 3])
def test_fmu_builds_and_validates(fmus, version):
    path, unz = fmus[version]
    assert validate_fmu(str(path)) == []
    names = zipfile.ZipFile(path).namelist()
    plat = "linux64" if version == 2 else "x86_64-linux"
    assert f"binaries/{plat}/flexarm.so" in names
    for f in ("arm_model.c", "arm_model.h", "arm_config.h", "arm_data.h", f"fmi{version}.c"):
        assert f"sources/{f}" in names
    assert ("sources/buildDescription.xml" in names) == (version == 3)
    md = read_model_description(path)
    assert md.coSimulation is not None
    assert md.modelExchange is not None


@pytest.mark.parametrize("version", [2, 3])
def test_model_description_is_the_plant_signal_table(fmus, version):
    md = read_model_description(fmus[version][0])
    sig = plant_signals(2)
    var = {v.name: v for v in md.modelVariables}
    assert [v.name for v in md.modelVariables if v.causality == "input"] == sig.names("inputs")
    assert sorted(v.name for v in md.modelVariables if v.causality == "output") == sorted(sig.names("outputs"))
    for s in sig.inputs + sig.outputs:
        assert var[s.name].unit == s.unit, s.name
        assert var[s.name].description == s.description, s.name
    tunable = {v.name for v in md.modelVariables if v.variability == "tunable" and v.causality == "parameter"}
    assert tunable == set(TUNABLE) | {"solver_atol", "solver_h_max"}
    p = ArmParameters()
    assert float(var["mp"].start) == p.mp and var["mp"].variability == "constant"


def test_tunable_bounds_agree_with_arm_parameters(fmus):
    """Every tunable's range in the FMU is the ArmParameters rule: edge accepted, just outside rejected."""
    s = Slave(fmus[2][1])
    for f, (lo, lo_strict, hi, hi_strict) in TUNABLE.items():
        inside = lo + 1e-3 if lo_strict else lo
        ArmParameters().replace(**{f: inside})
        s.set_named({f: inside})
        outside = lo if lo_strict else lo - 1e-3
        with pytest.raises(ValueError):
            ArmParameters().replace(**{f: outside})
        with pytest.raises(FMICallException):
            s.set_named({f: outside})
        if math.isfinite(hi):
            with pytest.raises(ValueError):
                ArmParameters().replace(**{f: hi})
            with pytest.raises(FMICallException):
                s.set_named({f: hi})
    assert any("zeta1 must be >= 0 and < 1" in m[2] for m in s.errors())


# ------------------------------------------------- the C model vs arm.py
@pytest.fixture(scope="module")
def probes(tmp_path_factory, plant_fmus):
    """C model probes for the default arm and for a 3-mode arm with friction and a heavier payload."""
    d = tmp_path_factory.mktemp("probe")
    cases = {"default": ArmParameters(),
             "3 modes": ArmParameters(n_modes=3, mp=0.25, Jp=1e-3, zeta1=0.03, viscous1=0.05,
                                      coulomb2=0.02, coulomb_velocity=0.05, viscous2=0.01)}
    return {k: (p, ModelProbe(plant_fmus[2][0] if k == "default" else build(d / f"{i}.fmu", p), d / f"p{i}"))
            for i, (k, p) in enumerate(cases.items())}


@pytest.mark.parametrize("case", ["default", "3 modes"])
def test_c_model_matches_arm_py_function_by_function(probes, case):
    p, probe = probes[case]
    arm = FlexibleArm(p)
    rng = np.random.default_rng(7)
    n = arm.n_q
    for _ in range(50):
        q = np.concatenate([rng.uniform(-np.pi, np.pi, 2), rng.uniform(-0.02, 0.02, n - 2)])
        dq = rng.uniform(-2, 2, n)
        u = rng.uniform(-1, 1, 2)
        B = arm.mass_matrix(q)
        np.testing.assert_allclose(probe.mass_matrix(q), B, rtol=0, atol=1e-14 * np.abs(B).max())
        h = arm.bias_forces(q, dq)
        np.testing.assert_allclose(probe.bias_forces(q, dq), h, rtol=0, atol=1e-13 * np.abs(h).max())
        code, ddq = probe.forward_dynamics(p, q, dq, u)
        assert code == 0
        ref = arm.forward_dynamics(q, dq, u)
        # B ddq = rhs is solved to rounding (backward error), and so both solutions agree to
        # the forward-error bound of a backward-stable solve, cond(B) * eps.
        rhs = arm.generalized_forces(q, dq, u)
        residual = np.abs(B @ ddq - rhs).max()
        assert residual <= 1e-14 * (np.abs(B).max() * np.abs(ddq).max() + np.abs(rhs).max())
        bound = 10 * np.linalg.cond(B) * np.finfo(float).eps
        np.testing.assert_allclose(ddq, ref, rtol=0, atol=bound * np.abs(ref).max())
        assert bound < 1e-9  # the comparison stays meaningful
        x = np.concatenate([q, dq])
        tips, w = arm.link_tips(q), arm.tip_deflections(q)
        y = probe.outputs(x)
        np.testing.assert_allclose(y[-6:], np.concatenate([tips[1], arm.tip_angles(q), w]), rtol=0, atol=1e-15)


def test_c_model_rejects_states_the_python_model_rejects(probes):
    p, probe = probes["default"]
    arm = FlexibleArm(p)
    q = np.zeros(arm.n_q)
    q[2] = 1.1 * 0.2 * p.l1 / arm.phi1[0]       # 110 % of the allowed tip deflection of link 1
    with pytest.raises(ValueError, match="tip deflection beyond"):
        arm.forward_dynamics(q, np.zeros(arm.n_q), [0.0, 0.0])
    code, ddq = probe.forward_dynamics(p, q, np.zeros(arm.n_q), [0.0, 0.0])
    assert code == 1 and np.all(np.isnan(ddq))  # ARM_DEFLECTION_OUT_OF_RANGE, nothing written


# -------------------------------------------------- trajectories vs Python
@pytest.mark.parametrize("version", [2, 3])
def test_simulate_fmu_matches_python_plant(fmus, chirp, version):
    table, times, ref = chirp
    res = simulate_fmu(str(fmus[version][0]), stop_time=STOP, output_interval=H, input=table,
                       relative_tolerance=1e-10)
    got = sample(res, times)
    for name in ("theta[0]", "theta[1]"):
        assert np.abs(got[name] - ref[name]).max() < 1e-6, name
    for name in ("tip_deflection[0]", "tip_deflection[1]"):
        assert np.abs(got[name] - ref[name]).max() < 1e-7, name
    assert np.abs(ref["theta[0]"]).max() > 0.5          # the arm really moved
    assert np.abs(ref["tip_deflection[0]"]).max() > 1e-2


def test_model_exchange_matches_python_plant(fmus):
    """FMI 2 model exchange, integrated by fmpy's CVode, against the Python plant (step torque)."""
    T = np.linspace(0, 1.0, 101)
    U = np.zeros((4, T.size))
    U[0] = 0.05
    # The block with its C twin (equal to the Python model to 1e-12, tests/test_arm_model_c.py): the
    # 500 input switches restart the integrator, 7 s here against 2 min with the Python backend.
    ref = ct.input_output_response(arm_plant(backend="c"), T, U, solve_ivp_method="RK45",
                                   solve_ivp_kwargs=dict(rtol=1e-10, atol=1e-12))
    res = simulate_fmu(str(fmus[2][0]), fmi_type="ModelExchange", stop_time=1.0, output_interval=0.01,
                       relative_tolerance=1e-10, start_values={"tau[0]": 0.05})
    got = sample(res, T)
    assert np.abs(got["theta[0]"] - ref.outputs["theta[0]"]).max() < 1e-7
    assert np.abs(got["tip_deflection[0]"] - ref.outputs["tip_deflection[0]"]).max() < 1e-8


def test_tunable_damping_and_friction_match_python_plant(fmus):
    changes = {"zeta1": 0.05, "zeta2": 0.02, "viscous1": 0.1, "coulomb2": 0.01, "coulomb_velocity": 0.05}
    T = np.linspace(0, 1.0, 101)
    U = np.zeros((4, T.size))
    U[0], U[1] = 0.05, 0.02
    ref = ct.input_output_response(arm_plant(), T, U, params={f"arm_{k}": v for k, v in changes.items()},
                                   solve_ivp_method="RK45", solve_ivp_kwargs=dict(rtol=1e-10, atol=1e-12))
    plain = ct.input_output_response(arm_plant(), T, U, solve_ivp_method="RK45",
                                     solve_ivp_kwargs=dict(rtol=1e-10, atol=1e-12))
    res = simulate_fmu(str(fmus[3][0]), stop_time=1.0, output_interval=H, relative_tolerance=1e-10,
                       start_values={**changes, "tau[0]": 0.05, "tau[1]": 0.02})
    got = sample(res, T)
    for name in ("theta[0]", "theta[1]"):
        assert np.abs(got[name] - ref.outputs[name]).max() < 1e-8
    assert np.abs(plain.outputs["theta[1]"] - ref.outputs["theta[1]"]).max() > 1e-3  # parameters matter


def test_energy_is_conserved_without_damping(fmus):
    """Free vibration of the undamped, frictionless arm: kinetic + elastic energy stays constant."""
    arm = FlexibleArm(ArmParameters(zeta1=0.0, zeta2=0.0))
    res = simulate_fmu(str(fmus[2][0]), stop_time=2.0, output_interval=0.01, relative_tolerance=1e-10,
                       start_values={"zeta1": 0.0, "zeta2": 0.0, "delta[0]": 0.02, "delta[2]": 0.01,
                                     "dtheta[1]": 0.5})
    sig = plant_signals(2)
    q = np.column_stack([res[n] for n in sig.names("states")[:6]])
    dq = np.column_stack([res[n] for n in sig.names("states")[6:]])
    e = np.array([arm.energy(a, b).total for a, b in zip(q, dq)])
    assert abs(e[0]) > 1e-3
    assert np.abs(e - e[0]).max() < 1e-8 * e[0]


def test_one_long_step_equals_many_short_steps(fmus):
    """doStep integrates accurately inside any communication step (error control, not a fixed h)."""
    a, b = Slave(fmus[2][1], "a"), Slave(fmus[2][1], "b")
    for s in (a, b):
        s.init()
        s.set_named({"tau[0]": 0.05, "tau[1]": -0.02})
    a.step(0.5)
    for _ in range(500):
        b.step(1e-3)
    np.testing.assert_allclose(a.get(OUT), b.get(OUT), rtol=0, atol=1e-9)


@pytest.mark.parametrize("version", [2, 3])
def test_directional_derivatives_match_finite_differences_of_the_python_plant(fmus, version):
    """fmiXGetDirectionalDerivative (exact, forward mode in C) against central differences of arm_plant()."""
    friction = {"viscous1": 0.1, "coulomb2": 0.02, "coulomb_velocity": 0.05}
    plant = arm_plant(ArmParameters().replace(**friction))
    sig = plant_signals(2)
    x = np.array([0.3, -0.7, 0.01, -0.002, 0.004, 0.001, 0.5, -0.2, 0.1, 0.3, -0.05, 0.2])
    u = np.array([0.05, -0.02, 0.01, 0.0])
    s = Slave(fmus[version][1])
    s.init(**dict(zip(sig.names("states"), x)), **dict(zip(sig.names("inputs"), u)), **friction)
    check_directional_derivatives(s, plant, sig, x, u, version)
    with pytest.raises(FMICallException):           # a parameter is not a known
        s.fmu.getDirectionalDerivative([s.vr[sig.names("outputs")[0]]], [s.vr["zeta1"]], [1.0])


# --------------------------------------------------- state, instances
@pytest.mark.parametrize("version", [2, 3])
def test_restored_state_reproduces_trajectory_bit_for_bit(fmus, version):
    s = Slave(fmus[version][1])
    s.init()
    run(s, 200, seed=1)
    state = s.fmu.getFMUstate() if version == 2 else s.fmu.getFMUState()
    blob = s.fmu.serializeFMUstate(state) if version == 2 else s.fmu.serializeFMUState(state)
    t0 = s.t
    first = run(s, 300, seed=2)
    # restore the in-memory copy
    (s.fmu.setFMUstate if version == 2 else s.fmu.setFMUState)(state)
    s.t = t0
    again = run(s, 300, seed=2)
    # and a de-serialized copy
    restored = s.fmu.deSerializeFMUstate(blob) if version == 2 else s.fmu.deserializeFMUState(blob)
    (s.fmu.setFMUstate if version == 2 else s.fmu.setFMUState)(restored)
    s.t = t0
    third = run(s, 300, seed=2)
    assert np.array_equal(first, again) and np.array_equal(first, third)
    assert np.abs(first[:, 0]).max() > 1e-4   # the arm moved


def test_deserialize_rejects_foreign_bytes(fmus):
    s = Slave(fmus[2][1])
    s.init()
    blob = s.fmu.serializeFMUstate(s.fmu.getFMUstate())
    with pytest.raises(FMICallException):
        s.fmu.deSerializeFMUstate(b"x" * len(blob))
    assert any("not a state of this FMU" in m[2] for m in s.errors())


@pytest.mark.parametrize("version", [2, 3])
def test_two_instances_stay_independent(fmus, version):
    a, b = Slave(fmus[version][1], "a"), Slave(fmus[version][1], "b")
    a.init()
    b.init(**{"theta[1]": 0.3})
    rows_a, rows_b = [], []
    ra, rb = np.random.default_rng(3), np.random.default_rng(4)
    for _ in range(200):       # interleaved
        a.set_named({"tau[0]": ra.uniform(-0.05, 0.05), "tau[1]": ra.uniform(-0.02, 0.02)})
        b.set_named({"tau[0]": rb.uniform(-0.05, 0.05), "tau[1]": rb.uniform(-0.02, 0.02)})
        a.step()
        b.step()
        rows_a.append(a.get(OUT))
        rows_b.append(b.get(OUT))
    solo_a = Slave(fmus[version][1], "solo a")
    solo_a.init()
    solo_b = Slave(fmus[version][1], "solo b")
    solo_b.init(**{"theta[1]": 0.3})
    assert np.array_equal(np.array(rows_a), run(solo_a, 200, seed=3))
    assert np.array_equal(np.array(rows_b), run(solo_b, 200, seed=4))
    assert not np.allclose(rows_a, rows_b)


# ------------------------------------------------------- binary hygiene
def declared_functions(version: int) -> set[str]:
    text = (fmi_headers_dir() / f"fmi{version}Functions.h").read_text()
    return set(re.findall(rf"FMI{version}_Export\s+fmi{version}\w+TYPE\s+(fmi{version}\w+)\s*;", text))


@pytest.mark.skipif(shutil.which("nm") is None, reason="needs nm")
@pytest.mark.parametrize("version", [2, 3])
def test_nm_lists_exactly_the_unprefixed_fmi_symbols(fmus, version):
    so = next((fmus[version][1] / "binaries").glob("*/flexarm.so"))
    out = subprocess.run(["nm", "-D", "--defined-only", str(so)], capture_output=True, text=True, check=True).stdout
    text_symbols = {line.split()[-1] for line in out.splitlines() if line.split()[1] == "T"}
    expected = declared_functions(version)
    assert len(expected) == (44 if version == 2 else 75)
    assert text_symbols == expected


@pytest.mark.skipif(shutil.which("ldd") is None, reason="needs ldd")
@pytest.mark.parametrize("version", [2, 3])
def test_ldd_lists_only_libc_and_libm(fmus, version):
    so = next((fmus[version][1] / "binaries").glob("*/flexarm.so"))
    out = subprocess.run(["ldd", str(so)], capture_output=True, text=True, check=True).stdout
    libs = {line.split()[0] for line in out.splitlines() if line.strip()}
    libs = {lib for lib in libs if not lib.startswith("linux-vdso") and "ld-linux" not in lib}
    assert libs == {"libc.so.6", "libm.so.6"}


# ------------------------------------------------------ errors, call order
@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("bad", [float("nan"), float("inf")])
def test_non_finite_input_is_an_error_and_leaves_the_state(fmus, version, bad):
    s = Slave(fmus[version][1])
    s.init()
    s.set_named({"tau[0]": 0.05})
    for _ in range(10):
        s.step()
    before = s.get(["tau[0]", "tau[1]"] + OUT)
    with pytest.raises(FMICallException) as info:
        s.set_named({"tau[1]": 0.01, "tau[0]": bad})
    assert "failed with status 3" in str(info.value)
    assert any("not finite" in m[2] and m[1] == "logStatusError" for m in s.errors())
    assert np.array_equal(s.get(["tau[0]", "tau[1]"] + OUT), before)   # tau[1] not set either
    s.step()                                                             # still usable
    assert np.all(np.isfinite(s.get(OUT)))


@pytest.mark.parametrize("version", [2, 3])
def test_wrong_call_order_is_an_error_not_a_crash(fmus, version):
    s = Slave(fmus[version][1])
    with pytest.raises(FMICallException):
        s.fmu.doStep(0.0, H)                          # before initialization
    with pytest.raises(FMICallException):
        s.fmu.exitInitializationMode()                # without entering it
    s.init()
    with pytest.raises(FMICallException):
        s.fmu.enterInitializationMode() if version == 2 else s.fmu.enterInitializationMode(tolerance=1e-6)
    with pytest.raises(FMICallException):
        s.set_named({"tip[0]": 1.0})                  # an output
    with pytest.raises(FMICallException):
        s.set_named({"theta[0]": 1.0})                # a state after initialization
    with pytest.raises(FMICallException):
        s.set_named({"mp": 1.0})                      # fixed at build time
    for h in (0.0, -1e-3, float("nan")):
        with pytest.raises(FMICallException):
            s.fmu.doStep(0.0, h)
    with pytest.raises(FMICallException):
        s.fmu.doStep(1.0, H)                          # not the FMU's time
    assert len(s.errors()) == 10
    assert any("not allowed in state" in m[2] for m in s.errors())
    assert any("communicationStepSize must be > 0" in m[2] for m in s.errors())
    s.step()                                          # the instance still works
    s.fmu.terminate()
    with pytest.raises(FMICallException):
        s.fmu.doStep(s.t, H)


@pytest.mark.parametrize("version", [2, 3])
def test_leaving_the_model_range_stops_with_a_message(fmus, version):
    """A torque that bends link 1 beyond 20 % of its length: error, state kept at the last good point."""
    s = Slave(fmus[version][1])
    s.init()
    s.set_named({"tau[0]": 5.0})
    last = None
    with pytest.raises(FMICallException):
        for _ in range(2000):
            s.step(1e-2)
            last = s.get(OUT + ["tau[0]"])
    assert last is not None
    assert any("tip deflection beyond the model's range" in m[2] for m in s.errors())
    assert np.array_equal(s.get(OUT + ["tau[0]"]), last)
    with pytest.raises(FMICallException):
        s.step()                                      # error state until reset / restore
    s.fmu.reset()


def test_debug_logging_honours_categories(fmus):
    s = Slave(fmus[2][1], logging_on=True)
    assert any(m[1] == "logCalls" for m in s.messages)   # all categories on at instantiation
    s.fmu.setDebugLogging(True, ["logSolver"])
    n = len(s.messages)
    s.init()
    s.step()
    cats = {m[1] for m in s.messages[n:]}
    assert "logSolver" in cats and "logCalls" not in cats
    with pytest.raises(FMICallException):
        s.fmu.setDebugLogging(True, ["noSuchCategory"])
    s.fmu.setDebugLogging(False, [])
    n = len(s.messages)
    s.step()
    assert len(s.messages) == n


# -------------------------------------------------- rebuild from sources
@pytest.mark.skipif(shutil.which("cmake", path=f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}")
                    is None, reason="needs cmake")
@pytest.mark.parametrize("version", [2, 3])
def test_rebuild_from_sources_gives_the_same_results(fmus, tmp_path, version, monkeypatch):
    from fmpy.build import build_platform_binary

    monkeypatch.setenv("PATH", f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}")
    path, _ = fmus[version]
    unz = Path(extract(path, unzipdir=tmp_path / "src"))
    shutil.rmtree(unz / "binaries")
    (tmp_path / "build").mkdir()
    build_platform_binary(unz, build_dir=tmp_path / "build")
    assert next((unz / "binaries").glob("*/flexarm.so")).is_file()
    kw = dict(stop_time=1.0, output_interval=H, start_values={"tau[0]": 0.05, "delta[0]": 0.01})
    a = simulate_fmu(str(path), **kw)
    b = simulate_fmu(str(unz), **kw)
    assert validate_fmu(str(unz)) == []
    for name in OUT:
        assert np.array_equal(a[name], b[name]), name


# -------------------------------------------------------- API and CLI
def test_build_rejects_bad_arguments(tmp_path, monkeypatch):
    with pytest.raises(ValueError, match="fmi_version"):
        build(tmp_path / "a.fmu", fmi_version=4)
    with pytest.raises(ValueError, match="EI1"):
        build(tmp_path / "a.fmu", {"EI1": -1.0})
    with pytest.raises(ValueError, match=r"\.fmu"):
        build(tmp_path / "a.zip")
    monkeypatch.delenv("CC", raising=False)
    monkeypatch.setenv("PATH", str(tmp_path))
    with pytest.raises(BuildError, match="no C compiler"):
        build(tmp_path / "a.fmu")


def test_command_line_builds_and_reports_user_errors(tmp_path, capsys):
    pfile = tmp_path / "p.json"
    pfile.write_text(ArmParameters(mp=0.3).to_json())
    assert main(["build", "--fmi-version", "3", "--params", str(pfile), "-o", str(tmp_path / "c.fmu")]) == 0
    md = read_model_description(tmp_path / "c.fmu")
    assert float(next(v for v in md.modelVariables if v.name == "mp").start) == 0.3
    pfile.write_text('{"mp": -1}')
    assert main(["build", "--params", str(pfile), "-o", str(tmp_path / "d.fmu")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "mp" in err and "Traceback" not in err
    proc = subprocess.run([sys.executable, "-m", "flexctl.fmu", "build", "--params", str(tmp_path / "none.json"),
                           "-o", str(tmp_path / "e.fmu")], capture_output=True, text=True)
    assert proc.returncode == 2 and "none.json" in proc.stderr and "Traceback" not in proc.stderr
    assert proc.stderr.count("\n") == 1 and "RuntimeWarning" not in proc.stderr    # python -m: no runpy warning
    assert not (tmp_path / "e.fmu").exists()


def test_cosimulation_example_runs_and_agrees(tmp_path, capsys):
    import runpy

    example = runpy.run_path(str(Path(__file__).resolve().parents[1] / "examples" / "fmu_cosim.py"))
    png = example["main"](tmp_path, stop=0.5)
    assert png.stat().st_size > 10_000
    out = capsys.readouterr().out
    d_theta = float(re.search(r"theta_python\|\s*=\s*(\S+) rad", out).group(1))
    d_w = float(re.search(r"tip_defl_python\|\s*=\s*(\S+) m", out).group(1))
    assert d_theta < 1e-9 and d_w < 1e-10
