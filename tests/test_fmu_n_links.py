"""The plant FMU of an arm of n links with the exact model (FMI 2 and 3 co-simulation).

The two-link first-order FMU of the paper is tested by test_fmu.py and the
other test_fmu_*.py files; here: a three-link arm with 1, 2 and 3 modes per
link, the same arm foreshortened and with the curvature energy, and a
two-link arm with the exact model. The FMU validates, its
variables are the plant's signals and the arm's parameters, an fmpy
simulation with driven torques equals the Python plant (`FlexibleArm`,
scipy DOP853) to 1e-9, and its directional derivatives equal differences of
the Python plant.
"""

from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.validation import validate_fmu
from scipy.integrate import solve_ivp

from flexctl import ArmParameters, FlexibleArm, arm_plant
from flexctl.fmu import build, tunable
from flexctl.plant import plant_signals

from conftest import check_directional_derivatives
from test_fmu import Slave

pytestmark = pytest.mark.needs_cc

THREE = ArmParameters(n_links=3, model="exact", n_modes=(1, 2, 3), mp=0.05, zeta2=0.02, viscous3=0.01)
TWO_EXACT = ArmParameters(model="exact")
THREE_FC = THREE.replace(foreshortening=True, curvature=True)      # the C twin of both second-order terms
ARMS = {"3-2": THREE, "3-3": THREE, "3fc-2": THREE_FC, "2x-2": TWO_EXACT}
STOP, H, HOLD = 1.5, 1e-3, 0.1   # horizon, communication step, input hold [s]


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    """FMI 2 and 3 FMUs of the three-link arm and FMI 2 of the exact two-link arm, with extracted copies."""
    d = tmp_path_factory.mktemp("fmu_n")
    out = {}
    for key, p, v in (("3-2", THREE, 2), ("3-3", THREE, 3), ("3fc-2", THREE_FC, 2), ("2x-2", TWO_EXACT, 2)):
        path = build(d / f"arm{key}.fmu", p, fmi_version=v)
        out[key] = (path, Path(extract(path, unzipdir=d / f"x{key}")))
    return out


@pytest.mark.parametrize("key", ["3-2", "3-3", "3fc-2", "2x-2"])
def test_fmu_validates(fmus, key):
    assert validate_fmu(str(fmus[key][0])) == []


@pytest.mark.parametrize("key", ["3-2", "3-3"])
def test_variables_are_the_plant_signals_and_the_arm_parameters(fmus, key):
    md = read_model_description(str(fmus[key][0]))
    sig = plant_signals(THREE.n_modes, 3)
    by = {c: [v.name for v in md.modelVariables if v.causality == c] for c in ("input", "output", "parameter")}
    assert by["input"] == sig.names("inputs") == [f"tau[{i}]" for i in range(3)] + [f"d[{i}]" for i in range(3)]
    assert set(by["output"]) == set(sig.names("outputs"))
    assert by["parameter"][:10] == list(tunable(3))
    constants = {v.name: float(v.start) for v in md.modelVariables if v.variability == "constant"}
    assert set(constants) | set(tunable(3)) == set(THREE.field_names())
    assert constants["mp"] == 0.05 and constants["l3"] == THREE.l3 and constants["mh3"] == THREE.mh3


def _held_torques(t: np.ndarray) -> np.ndarray:
    """Torque steps on the three joints, held for HOLD [N m]."""
    return np.vstack([0.05 * np.sin(2.0 * t + 0.3), -0.02 * np.cos(3.0 * t), 0.01 * np.sin(5.0 * t)])


def _python_reference(p: ArmParameters, tk: np.ndarray, uk: np.ndarray) -> dict:
    """The Python plant over each hold interval (scipy DOP853 at 1e-13), outputs at t = k HOLD and STOP."""
    arm, plant = FlexibleArm(p), arm_plant(p)
    n, nl = arm.n_q, arm.n_links
    x = np.zeros(2 * n)
    states = [x]
    for k in range(tk.size):
        u = uk[:, k]
        f = lambda t, z: np.concatenate((z[n:], arm.forward_dynamics(z[:n], z[n:], u)))  # noqa: E731
        sol = solve_ivp(f, (tk[k], tk[k] + HOLD), x, method="DOP853", rtol=1e-13, atol=1e-15)
        x = sol.y[:, -1]
        states.append(x)
    names = plant.output_labels
    ys = np.array([plant.outfcn(0.0, s, np.zeros(2 * nl), plant.params) for s in states])
    return {name: ys[:, i] for i, name in enumerate(names)}


@pytest.mark.parametrize("key", ["3-2", "3-3", "3fc-2"])
def test_simulate_fmu_matches_python_plant(fmus, key):
    stop = 0.6 if key == "3fc-2" else STOP      # the foreshortened Python reference is ~4x slower
    tk = np.arange(round(stop / HOLD)) * HOLD
    uk = _held_torques(tk)
    t_tab = np.ravel(np.column_stack([tk, tk + HOLD - H]))   # held inputs (fmpy samples at multiples of H)
    table = np.zeros(t_tab.size, dtype=[("time", float)] + [(f"tau[{i}]", float) for i in range(3)])
    table["time"] = t_tab
    for i in range(3):
        table[f"tau[{i}]"] = np.repeat(uk[i], 2)
    res = simulate_fmu(str(fmus[key][0]), stop_time=stop, output_interval=H, input=table,
                       relative_tolerance=1e-12, start_values={"solver_atol": 1e-15})
    ref = _python_reference(ARMS[key], tk, uk)
    times = np.append(tk, stop)
    idx = np.searchsorted(res["time"], times - 1e-9)
    assert np.allclose(res["time"][idx], times, atol=1e-9)
    got = res[idx]
    for name in ("theta[0]", "theta[1]", "theta[2]", "tip[0]", "tip[1]"):
        assert np.abs(got[name] - ref[name]).max() < 1e-9, name
    for name in ("tip_deflection[0]", "tip_deflection[1]", "tip_deflection[2]"):
        assert np.abs(got[name] - ref[name]).max() < 1e-9 * np.abs(ref[name]).max(), name
    assert np.abs(ref["theta[0]"]).max() > 0.02 and np.abs(ref["tip_deflection[2]"]).max() > 1e-4   # it moved


@pytest.mark.parametrize("key", ["3-2", "3-3", "3fc-2"])
def test_directional_derivatives_match_differences_of_the_python_plant(fmus, key):
    """fmiXGetDirectionalDerivative (forward mode in C) against central differences of arm_plant()."""
    version = int(key[-1])
    friction = {"viscous1": 0.1, "coulomb3": 0.02, "coulomb_velocity": 0.05}
    p = ARMS[key].replace(**friction)
    plant = arm_plant(p)
    sig = plant_signals(p.n_modes, 3)
    rng = np.random.default_rng(4)
    x = np.r_[rng.normal(0, 0.5, 3), 1e-3 * rng.normal(size=6), rng.normal(0, 0.5, 3), 1e-2 * rng.normal(size=6)]
    u = rng.normal(0, 0.05, 6)
    s = Slave(fmus[key][1])
    s.init(**dict(zip(sig.names("states"), x)), **dict(zip(sig.names("inputs"), u)), **friction)
    check_directional_derivatives(s, plant, sig, x, u, version)


@pytest.mark.parametrize("key", ["3-2", "3-3", "3fc-2"])
def test_dependencies_match_the_binary_both_ways(fmus, key):
    """Continuous-time mode: perturbing each state and input changes exactly the unknowns the XML lists."""
    from test_fmu_dependencies import Model, measure, xml_dependencies

    version = int(key[-1])
    sig = plant_signals(THREE.n_modes, 3)
    states, inputs = sig.names("states"), sig.names("inputs")
    rng = np.random.default_rng(8)
    x = np.r_[rng.normal(0, 0.5, 3), 1e-3 * rng.normal(size=6), rng.normal(0, 0.5, 3), 1e-2 * rng.normal(size=6)]
    u = rng.normal(0, 0.05, 6)
    p0 = {f: 0.01 * (k + 1) for k, f in enumerate(tunable(3))}      # every friction and damping term on
    m = Model(fmus[key][1])
    m.set({**dict(zip(inputs, u)), **p0})
    m.start_continuous_time()
    m.set_states(x)
    xml = xml_dependencies(m.md)
    outputs, derivatives = list(xml["outputs"]), list(xml["derivatives"])
    assert derivatives == [f"der({s})" for s in states]

    def set_known(name, value):
        if name in states:
            x[states.index(name)] = value
            m.set_states(x)
        elif name in inputs:
            m.set({name: value})
        else:
            m.set_parameters({name: value})

    knowns = {**dict(zip(states, x)), **dict(zip(inputs, u))}
    if version == 3:
        knowns.update(p0)
    found = measure(m, knowns, outputs + derivatives, set_known)
    assert {k: found[k] for k in outputs} == xml["outputs"]
    diff = {k: (found[k] ^ xml["derivatives"][k], found[k] - xml["derivatives"][k]) for k in derivatives
            if found[k] != xml["derivatives"][k]}
    assert not diff, diff
    assert "theta[0]" not in xml["derivatives"]["der(dtheta[0])"] and "theta[2]" in xml["outputs"]["tip[0]"]
