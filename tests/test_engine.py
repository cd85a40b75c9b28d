"""The compiled engine against the python-control blocks (the specification).

The C laws are held to the Python laws point by point (random states, every
law and option), and whole 10 s closed loops at 1 kHz are held to the Python
path to 1e-12 rad / 1e-12 m, including where and why a run diverges.
"""

import itertools

import numpy as np
import pytest

import flexctl
from flexctl import engine
from flexctl.native import packing
from flexctl.arm import FlexibleArm, ModelValidityError
from flexctl.controllers import nf_smc, smc, super_twisting
from flexctl.controllers.block import Signals
from flexctl.loops import closed_loop, simulate, simulate_batch
from flexctl.params import ArmParameters
from flexctl.paper import PaperSetup, make_controller
from flexctl.reference import disturbance, trajectory

pytestmark = pytest.mark.needs_cc

SETUP = PaperSetup()
T10 = SETUP.T                                   # 10 s at 1 kHz
NAMES = ("STA", "NF-SMC", "SMC")


def _d(sigma, seed=0, T=T10):
    return disturbance(T, sigma, seed=seed, Tw=1e-3, scaling="acceleration")


# ------------------------------------------------------------ law by law
def _laws():
    """One block per law and option the engine covers."""
    nom = ArmParameters(mp=0.12, zeta1=0.02, viscous1=0.01, coulomb2=0.02)
    yield super_twisting(dt=1e-3, k1=[10.0, 12.0], k2=[50.0, 70.0], phi=0.0)
    yield super_twisting(dt=1e-3, phi=0.05, kappa=[2.0, 0.0], decoupling="rigid", nominal=nom)
    yield super_twisting(form="saturated", dt=1e-3, rho=[0.5, 0.7], s0=0.3, v_max=50.0)
    yield super_twisting(form="saturated", dt=1e-3, phi=0.02, W=3.0, lam_u=[4.0, 5.0], tau_max=0.3)
    yield smc(dt=1e-3, K=3.0, kc=[2.0, 4.0], phi=[0.0, 0.1], nominal=nom)
    yield smc(dt=1e-3, kappa=1.5, decoupling="rigid", midpoint=False, tau_max=[0.5, 0.2])
    yield nf_smc(dt=1e-3)
    yield nf_smc(dt=1e-3, inputs="e", nu=[0.1, 0.2], singletons=(-1, -0.8, 0, 0.8, 1), kappa=2.0)
    yield nf_smc(dt=1e-3, inputs="de", decoupling="rigid", spread=[0.2, 0.4], nominal=nom, tau_max=1.0)


@pytest.mark.parametrize("block", list(_laws()), ids=lambda b: f"{type(b.law).__name__}")
def test_c_law_equals_python_law_point_by_point(block):
    law = block.law
    rng = np.random.default_rng(7)
    c = engine.CController(law)
    g = law.defaults
    nq = law.model.n_q
    for _ in range(40):
        q = rng.normal(0, 0.5, nq)
        q[2:] *= 2e-3                                   # modal coordinates ~ mm
        dq = rng.normal(0, 1.0, nq)
        dq[2:] *= 2e-2
        r = rng.normal(0, 0.5, 6)
        z = rng.normal(0, 1.0, len(law.state_names))
        if type(law).__name__ == "SaturatedSTALaw":
            z *= 0.8                                    # both branches of eqs. 8-9 (|u| <> 1)
        tau_p, s_p, rate_p = law.evaluate(z[None], Signals(q[None], dq[None], r[None, :2], r[None, 2:4],
                                                           r[None, 4:]), g)
        tau_c, s_c, rate_c = c.evaluate(z, q, dq, r, g)
        np.testing.assert_allclose(s_c, s_p[0], rtol=1e-13, atol=1e-14)
        np.testing.assert_allclose(tau_c, tau_p[0], rtol=1e-11, atol=1e-12)
        np.testing.assert_allclose(rate_c, rate_p[0], rtol=1e-12, atol=1e-12)
        assert np.all(np.abs(tau_c) <= law.tau_max)


def test_c_reference_equals_eq41():
    for t in np.r_[-0.1, np.linspace(0, 3.5, 36)]:
        pos, vel, acc = trajectory(t, [0.0, 0.1], [0.5, -0.3], [3.0, 2.0])
        np.testing.assert_allclose(engine.reference(t, [0.0, 0.1], [0.5, -0.3], [3.0, 2.0]),
                                   np.r_[pos, vel, acc], rtol=1e-14, atol=1e-15)


def test_c_plant_equals_flexible_arm_and_raises_its_error():
    arm = FlexibleArm(ArmParameters(mp=0.2, zeta1=0.02, viscous2=0.01))
    cp = engine.CPlant(arm)
    rng = np.random.default_rng(1)
    for _ in range(20):
        x = np.r_[rng.normal(0, 0.5, 2), rng.normal(0, 2e-3, 4), rng.normal(0, 1, 2), rng.normal(0, 2e-2, 4)]
        u = rng.normal(0, 0.3, 4)
        np.testing.assert_allclose(cp.rhs(x, u)[6:], arm.forward_dynamics(x[:6], x[6:], u[:2] + u[2:]),
                                   rtol=1e-11, atol=1e-12)
    x = np.zeros(12)
    x[2] = 0.3 * arm.params.l1 / arm.phi1[0]               # link 1 tip at 30 % of l1
    with pytest.raises(ModelValidityError) as c_err:
        cp.rhs(x, np.zeros(4))
    with pytest.raises(ModelValidityError) as py_err:
        arm.forward_dynamics(x[:6], x[6:], np.zeros(2))
    assert str(c_err.value) == str(py_err.value)


def test_c_model_fails_where_the_python_validity_rule_does_and_says_the_same():
    """One validity rule: `FlexibleArm.failure` (batch), `check_validity`, the engine's messages and the C model."""
    arm = FlexibleArm()
    cp = engine.CPlant(arm)
    w = np.linspace(0.05, 0.35, 12) * arm.params.l1          # link 1's tip at 5 ... 35 % of l1 (none at 20 %)
    Q = np.zeros((w.size, 6))
    Q[:, 2] = w / arm.phi1[0]
    Q[:, 1] = 0.4
    codes = arm.failure(Q)
    assert codes.tolist() == [0 if x <= 0.2 * arm.params.l1 else 1 for x in w]
    for q, code in zip(Q, codes):
        assert arm.beyond_range(q) == bool(code)
        if not code:
            cp.rhs(np.r_[q, np.zeros(6)], np.zeros(4))             # the C model accepts it too
            continue
        with pytest.raises(ModelValidityError) as c_err:
            cp.rhs(np.r_[q, np.zeros(6)], np.zeros(4))
        assert str(c_err.value) == arm.failure_message(1, q) == engine.failure_message(1, np.r_[q, q], arm)
    assert engine.failure_message(17, np.r_[Q[-1], Q[-1]], arm) == "controller's nominal model: " + \
        arm.failure_message(1, Q[-1])


# --------------------------------------------------- whole closed loops
@pytest.mark.parametrize("name,decoupling,midpoint",
                         list(itertools.product(NAMES, ("reduced", "rigid"), (True, False))))
def test_engine_equals_python_path_over_10_s(name, decoupling, midpoint):
    """10 s at 1 kHz, sigma = 6 (rad/s^2 axis): theta and tips to 1e-12, adaptive weights equal."""
    ctrl = make_controller(name, SETUP, decoupling=decoupling, midpoint=midpoint)
    d = _d(6.0)
    c = simulate_batch(ctrl, T10, d)
    p = simulate_batch(ctrl, T10, d, backend="python")
    assert c.diverged.tolist() == p.diverged.tolist()
    np.testing.assert_allclose(c.t_diverged, p.t_diverged)
    np.testing.assert_allclose(c.theta, p.theta, rtol=0, atol=1e-12, equal_nan=True)
    np.testing.assert_allclose(c.tip_deflection, p.tip_deflection, rtol=0, atol=1e-12, equal_nan=True)
    np.testing.assert_allclose(c.tau, p.tau, rtol=1e-9, atol=1e-11, equal_nan=True)
    if name == "NF-SMC":
        np.testing.assert_allclose(c.controller_states, p.controller_states, rtol=1e-9, atol=1e-12)
    if decoupling == "reduced":
        assert not c.diverged[0]


@pytest.mark.parametrize("name", NAMES)
def test_same_divergence_time_and_reason_at_sigma_180(name):
    ctrl = make_controller(name, SETUP)
    d = np.stack([_d(180.0, seed) for seed in range(3)])
    c = simulate_batch(ctrl, T10, d)
    p = simulate_batch(ctrl, T10, d, backend="python")
    assert c.diverged.all() and p.diverged.all()
    np.testing.assert_array_equal(c.t_diverged, p.t_diverged)
    assert c.message == p.message
    for m in c.message:
        assert m.startswith(("FlexibleArm: tip deflection beyond the model's range",
                             "FlexibleArm: B(q) is not positive definite"))
    # records stop at the divergence: NaN after, finite up to it
    k = int(round(c.t_diverged[0] / 1e-3))
    assert np.isfinite(c.theta[0, k]).all() and np.isnan(c.theta[0, k + 1:]).all()


def test_python_blocks_in_interconnect_equal_engine():
    """The python-control loop of the Python blocks is the specification the engine runs."""
    T = T10[:4000]
    d = _d(6.0, T=T)
    for name in NAMES:
        ctrl = make_controller(name, SETUP)
        res = simulate(closed_loop(ctrl), T, d)
        b = simulate_batch(ctrl, T, d)
        th = np.vstack([res.signal("theta[0]"), res.signal("theta[1]")]).T
        tip = np.vstack([res.signal("tip_deflection[0]"), res.signal("tip_deflection[1]")]).T
        np.testing.assert_allclose(th, b.theta[0], rtol=0, atol=1e-12)
        np.testing.assert_allclose(tip, b.tip_deflection[0], rtol=0, atol=1e-12)


def test_c_backed_blocks_in_closed_loop_equal_python_blocks():
    T = T10[:3000]
    d = _d(6.0, T=T)
    for name in NAMES:
        py = simulate(closed_loop(make_controller(name, SETUP)), T, d)
        cb = simulate(closed_loop(make_controller(name, SETUP, backend="c"), flexctl.arm_plant(SETUP.arm, backend="c")),
                      T, d)
        for sig in ("theta[0]", "theta[1]", "tip_deflection[0]", "tip_deflection[1]", "tau[0]"):
            atol = 1e-9 if sig.startswith("tau") else 1e-12
            np.testing.assert_allclose(cb.signal(sig), py.signal(sig), rtol=0, atol=atol)


def test_c_backed_plant_follows_params_overrides():
    # The right-hand side itself, at states along a driven run: an adaptive solver's step choice
    # turns 1e-16 differences into 1e-11 ones, so trajectories are not the place for 1e-12.
    import control as ct

    plant = flexctl.arm_plant(backend="c")
    ref = flexctl.arm_plant()
    T = np.linspace(0, 0.5, 51)
    U = np.zeros((4, T.size))
    U[0] = 0.1
    states = ct.input_output_response(ref, T, U, params={"arm_mp": 0.2}).states
    for k in range(0, T.size, 5):
        x, u = states[:, k], U[:, k]
        a = plant.dynamics(T[k], x, u, params={"arm_mp": 0.2})
        b = ref.dynamics(T[k], x, u, params={"arm_mp": 0.2})
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)
        if k:                                   # the override is used: the default payload differs
            assert np.max(np.abs(plant.dynamics(T[k], x, u, params={}) - a)) > 1e-6


@pytest.mark.parametrize("p", [ArmParameters(model="exact", mp=0.2),
                               ArmParameters(n_links=3, model="exact", n_modes=(1, 2, 3), coulomb2=0.01)],
                         ids=["exact-2-links", "exact-3-links"])
def test_c_backed_plant_of_n_links_equals_the_python_plant(p):
    """arm_plant(backend="c") for the exact model: the right-hand side and outputs along a driven run."""
    import control as ct

    plant, ref = flexctl.arm_plant(p, backend="c"), flexctl.arm_plant(p)
    nl = p.n_links
    T = np.linspace(0, 0.5, 51)
    U = np.zeros((2 * nl, T.size))
    U[0], U[nl - 1] = 0.1, -0.05
    states = ct.input_output_response(ref, T, U).states
    assert np.abs(states[nl:plant.nstates // 2]).max() > 1e-5           # the links bend
    for k in range(0, T.size, 5):
        x, u = states[:, k], U[:, k]
        a, b = plant.dynamics(T[k], x, u), ref.dynamics(T[k], x, u)
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12 * np.abs(b).max())
        np.testing.assert_allclose(plant.output(T[k], x, u), ref.output(T[k], x, u), rtol=1e-13, atol=1e-15)


# ----------------------------------------------- batches of different runs
def test_per_run_mismatch_and_gains_equal_single_runs():
    T = T10[:5000]
    ctrl = make_controller("NF-SMC", SETUP)
    arms = [ArmParameters(mp=0.08), ArmParameters(mp=0.12), ArmParameters(EI1=0.95, EI2=0.95)]
    params = [{"nfsmc_K": 5.0}, {"nfsmc_K": 10.0, "nfsmc_gamma": 20.0}, {"nfsmc_lam": [4.0, 6.0]}]
    d = np.stack([_d(6.0, s, T) for s in range(3)])
    x0 = np.zeros((3, 12))
    x0[:, 6] = [0.0, 0.01, -0.01]
    batch = simulate_batch(ctrl, T, d, arm=arms, params=params, x0=x0)
    for b in range(3):
        one = simulate_batch(ctrl, T, d[b], arm=arms[b], params=params[b], x0=x0[b])
        np.testing.assert_array_equal(batch.theta[b], one.theta[0])
        np.testing.assert_array_equal(batch.tau[b], one.tau[0])
        np.testing.assert_array_equal(batch.controller_states[b], one.controller_states[0])
    assert not np.array_equal(batch.theta[0], batch.theta[1])


def test_per_run_lists_are_checked():
    T = T10[:10]
    with pytest.raises(ValueError, match="arm must be one value or a sequence of 2"):
        simulate_batch(smc(dt=1e-3), T, np.zeros((2, 2, 10)), arm=[None, None, None])
    with pytest.raises(ValueError, match="params"):
        simulate_batch(smc(dt=1e-3), T, np.zeros((2, 2, 10)), params=[{"smc_kc": -1.0}, {}])
    with pytest.raises(ValueError, match="backend"):
        simulate_batch(smc(dt=1e-3), T, np.zeros((2, 10)), backend="fortran")


def test_torque_limit_holds_on_the_engine():
    ctrl = make_controller("STA", SETUP, tau_max=0.4)
    b = simulate_batch(ctrl, T10[:4000], _d(20.0, T=T10[:4000]))
    assert np.nanmax(np.abs(b.tau)) <= 0.4
    assert np.nanmax(np.abs(b.tau)) == pytest.approx(0.4)     # the limit is reached


# ------------------------------------------------------------- building
def test_missing_compiler_is_one_clear_error(monkeypatch, tmp_path):
    from flexctl.native import toolchain

    def no_compiler():
        raise toolchain.BuildError("flexctl.fmu: no C compiler found (looked for $CC, cc, gcc, clang)")

    monkeypatch.setenv("FLEXCTL_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(toolchain, "_compiler", no_compiler)
    engine.engine_library.cache_clear()
    try:
        with pytest.raises(engine.EngineUnavailable) as err:
            simulate_batch(smc(dt=1e-3), T10[:10], np.zeros((2, 10)))
        msg = str(err.value)
        assert "C compiler" in msg and "backend='python'" in msg and "\n" not in msg
        simulate_batch(smc(dt=1e-3), T10[:10], np.zeros((2, 10)), backend="python")   # the fallback works
    finally:
        engine.engine_library.cache_clear()


def test_library_is_cached_and_rebuilt_only_for_new_sources(monkeypatch, tmp_path):
    monkeypatch.setenv("FLEXCTL_CACHE_DIR", str(tmp_path))
    engine.engine_library.cache_clear()
    try:
        engine.engine_library(1)
        libs = sorted((tmp_path / "flexctl").glob("engine-1modes-*.so"))
        engine.engine_library.cache_clear()
        engine.engine_library(1)
        assert sorted((tmp_path / "flexctl").glob("engine-1modes-*.so")) == libs and len(libs) == 1
    finally:
        engine.engine_library.cache_clear()


@pytest.mark.parametrize("n_modes", [1, 3])
def test_other_mode_counts(n_modes):
    nominal = ArmParameters(n_modes=n_modes)
    ctrl = super_twisting(nominal, dt=1e-3, phi=0.01)
    T = T10[:1500]
    c = simulate_batch(ctrl, T, np.zeros((2, T.size)), arm=nominal)
    p = simulate_batch(ctrl, T, np.zeros((2, T.size)), arm=nominal, backend="python")
    np.testing.assert_allclose(c.theta, p.theta, rtol=0, atol=1e-12)


def test_lanes_threads_and_batch_composition_do_not_change_a_run():
    """Runs advance in lockstep lanes (ARM_LANES per thread) and a lane whose run diverges takes the
    next run: every run's records equal the same run alone (one lane), bit for bit."""
    T = T10[:3000]
    ctrl = make_controller("STA", SETUP)
    sig = [6.0, 180.0, 6.0, 60.0, 180.0, 6.0, 20.0]
    d = np.stack([_d(s, seed, T) for seed, s in enumerate(sig)])
    arms = [ArmParameters(mp=0.08 + 0.01 * b) for b in range(len(sig))]
    batches = [simulate_batch(ctrl, T, d, arm=arms, threads=n) for n in (1, 2, 3)]
    assert batches[0].diverged.any() and not batches[0].diverged.all()     # lanes are refilled
    for b in range(len(sig)):
        one = simulate_batch(ctrl, T, d[b], arm=arms[b])
        for batch in batches:
            for f in ("theta", "delta", "tau", "s", "controller_states", "t_diverged"):
                assert np.array_equal(getattr(batch, f)[b], getattr(one, f)[0], equal_nan=True), f
            assert batch.message[b] == one.message[0]


# ------------------------------------------------ the C laws for three joints
# The arm model of this build has two links, so the C laws are compiled for ARM_NL = 3 against a
# test model (tests/control_model_double.c: constant B, quadratic h, diagonal K and D, viscous
# friction) and checked against the laws written out here by hand from the paper's equations.
_NL3, _ND3 = 3, 3                          # three links, one mode each
_NQ3 = _NL3 + _ND3


@pytest.fixture(scope="module")
def laws3(tmp_path_factory):
    import ctypes
    import re
    import subprocess
    from pathlib import Path

    from flexctl import fmu

    cc = fmu.require_compiler()
    tmp = tmp_path_factory.mktemp("laws3")
    (tmp / "arm_config.h").write_text(
        "#define ARM_N_MODES 1\n#define ARM_NQ 6\n#define ARM_NL 3\n#define ARM_ND 3\n#define ARM_NX 12\n"
        "#define ARM_NU 6\n#define ARM_NY 1\n#define ARM_NP 1\n#ifndef M_PI\n#define M_PI 3.14159265358979323846\n"
        "#endif\n#define ARM_NDD 3\n#define ARM_ND3 3\n#define ARM_ND4 3\n")
    src = fmu.source_dir()
    for name in ("arm_control.h", "arm_control.c"):
        (tmp / name).write_bytes((src / name).read_bytes())
    from flexctl.native.codegen import control_headers

    for name, data in control_headers().items():      # the generated constants arm_control.h includes
        (tmp / name).write_bytes(data)
    # the per-link arrays of the model header sized ARM_NL, as the n-link model declares them (a no-op then)
    header = re.sub(r"\b(length|w_max|link_mass|f|w|wp|angles)\[2\]", r"\1[ARM_NL]",
                    (src / "arm_model.h").read_text())
    (tmp / "arm_model.h").write_text(header.replace("3 * ARM_ND + 6)", "3 * ARM_ND + 3 * ARM_NL)"))
    for name in ("arm_engine.h", "arm_engine.c"):
        (tmp / name).write_bytes((src / name).read_bytes())
    lib = tmp / "laws3.so"
    cmd = [cc, "-std=c99", "-Wall", "-Wextra", "-Werror", "-fPIC", "-O2", "-D_DEFAULT_SOURCE", "-pthread", "-shared",
           f"-I{tmp}", "-o", str(lib), str(tmp / "arm_control.c"), str(tmp / "arm_engine.c"),
           str(Path(__file__).with_name("control_model_double.c")), "-lm"]
    subprocess.run(cmd, check=True, capture_output=True, text=True)
    so = ctypes.CDLL(str(lib))
    so.double_step.argtypes = [ctypes.c_int] * 3 + [ctypes.c_double] + [ctypes.c_void_p] * 8 + \
        [ctypes.c_double, ctypes.c_void_p, ctypes.c_void_p]
    so.double_set.argtypes = [ctypes.c_void_p] * 4
    so.double_reference.argtypes = [ctypes.c_double, ctypes.c_void_p, ctypes.c_void_p]
    so.double_data.argtypes = [ctypes.c_void_p]
    vp, ip = ctypes.c_void_p, ctypes.c_int
    so.arm_engine_run_sensed.argtypes = [ip, ip, vp, ctypes.c_double, ip, vp] + [vp] * 20 + [ip]
    rng = np.random.default_rng(3)
    A = rng.normal(size=(_NQ3, _NQ3))
    model = {"B": A @ A.T + _NQ3 * np.eye(_NQ3), "c": rng.uniform(0.1, 1.0, _NQ3),
             "Kd": np.r_[0.0, 0.0, 0.0, rng.uniform(50.0, 200.0, _ND3)],
             "G": rng.normal(size=(_ND3, _NQ3, _NQ3)), "viscous": 0.3,
             "Dd": 0.01 * np.arange(1, _NQ3 + 1)}
    model["G"] = model["G"] + model["G"].transpose(0, 2, 1)
    keep = [np.ascontiguousarray(model[k], dtype=float) for k in ("B", "c", "Kd", "G")]
    so.double_set(*(a.ctypes.data for a in keep))
    so.keep, so.model = keep, model
    return so


def _step3(so, kind, gains, z, q, dq, r, decoupling=0, inputs=0, prediction=0.0, tau_max=np.inf,
           singletons=(0.0,) * 5, Ts=1e-3):
    arrs = [np.array(a, dtype=float) for a in            # copies: z is updated in place
            (np.broadcast_to(tau_max, (_NL3,)), singletons, gains, [so.model["viscous"]], z, q, dq, r)]
    tau, s = np.zeros(_NL3), np.zeros(_NL3)
    code = so.double_step(kind, decoupling, inputs, prediction, *(a.ctypes.data for a in arrs), Ts,
                          tau.ctypes.data, s.ctypes.data)
    assert code == 0
    return tau, s, arrs[4]          # z after the step


def _hand_equivalent(model, q, dq, decoupling):
    """M and h of the three decouplings, from the block equations of the test model."""
    nl = _NL3

    def forces(q, dq):
        n = model["c"] * dq ** 2 + model["Dd"] * dq + model["Kd"] * q
        n[:nl] += model["viscous"] * dq[:nl]
        return n

    B = model["B"]
    if decoupling in ("rigid", "collocated"):
        q, dq = np.r_[q[:nl], np.zeros(_ND3)], np.r_[dq[:nl], np.zeros(_ND3)]
    n = forces(q, dq)
    if decoupling == "rigid":
        return B[:nl, :nl], n[:nl]
    X = np.linalg.solve(B[nl:, nl:], np.c_[B[nl:, :nl], n[nl:]])
    M = B[:nl, :nl] - B[:nl, nl:] @ X[:, :nl]
    h = n[:nl] if decoupling == "collocated" else n[:nl] - B[:nl, nl:] @ X[:, nl]
    return M, h


def _point3(seed):
    rng = np.random.default_rng(seed)
    q = np.r_[rng.normal(0, 0.5, _NL3), rng.normal(0, 2e-3, _ND3)]
    dq = np.r_[rng.normal(0, 1.0, _NL3), rng.normal(0, 2e-2, _ND3)]
    return q, dq, rng.normal(0, 0.5, 3 * _NL3)


def test_c_gain_layout_for_three_joints(laws3):
    # per joint: lam, k1, k2, phi, kappa (STA), + W, lam_u, rho, s0, v_max (saturated), composite + G (NL x ND), K
    assert [laws3.double_n_gains(k) for k in range(5)] == [15, 15, 24, 24, 3 * (6 + _ND3)]
    assert [laws3.double_n_states(k) for k in range(5)] == [0, 3, 3, 3 * 27, 6]


def test_c_reference_is_eq41_per_joint_for_three_joints(laws3):
    ref = np.array([0.1, -0.2, 0.0, 0.6, 0.3, -0.4, 2.0, 3.0, 4.0])
    r = np.zeros(9)
    for t in (0.7, 2.5):
        laws3.double_reference(t, ref.ctypes.data, r.ctypes.data)
        th, dth, ddth = trajectory(t, ref[:2], ref[3:5], ref[6:8])   # joints 0, 1 of the two-joint eq. 41
        th2, dth2, ddth2 = trajectory(t, ref[2], ref[5], ref[8])      # joint 2 alone
        np.testing.assert_allclose(r, np.r_[th, th2[0], dth, dth2[0], ddth, ddth2[0]], rtol=0, atol=1e-15)


@pytest.mark.parametrize("decoupling", ["reduced", "rigid", "collocated"])
@pytest.mark.parametrize("phi", [0.0, 0.05])
def test_c_sta_for_three_joints_equals_hand_computation(laws3, decoupling, phi):
    lam, k1, k2 = np.array([3.0, 4.0, 5.0]), np.array([10.0, 12.0, 14.0]), np.array([50.0, 60.0, 70.0])
    gains = np.r_[lam, k1, k2, np.full(3, phi), np.zeros(3)]
    pred, Ts = 5e-4, 1e-3
    for seed in range(10):
        q, dq, r = _point3(seed)
        z = np.random.default_rng(100 + seed).normal(size=3)
        tau, s, z1 = _step3(laws3, 1, gains, z, q, dq, r, decoupling=_DECOUPLING3[decoupling], prediction=pred,
                            Ts=Ts)
        e, de = q[:3] - r[:3], dq[:3] - r[3:6]
        s_hand = de + lam * e
        sw = np.sign(s_hand) if phi == 0.0 else np.clip(s_hand / phi, -1.0, 1.0)
        v = -k1 * np.sqrt(np.abs(s_hand)) * sw + z
        M, h = _hand_equivalent(laws3.model, q + pred * dq, dq, decoupling)
        np.testing.assert_allclose(s, s_hand, rtol=1e-13, atol=1e-15)
        np.testing.assert_allclose(tau, M @ (r[6:] - lam * de + v) + h, rtol=1e-11, atol=1e-12)
        np.testing.assert_allclose(z1, z + Ts * (-k2 * sw), rtol=1e-13, atol=1e-15)


_DECOUPLING3 = {"reduced": 0, "rigid": 1, "collocated": 2}


def test_c_smc_and_torque_limit_for_three_joints(laws3):
    lam, K, kc, phi = np.array([2.0, 3.0, 4.0]), np.array([1.0, 2.0, 3.0]), np.array([4.0, 5.0, 6.0]), 0.1
    gains = np.r_[lam, K, kc, np.full(3, phi), np.zeros(3)]
    tau_max = np.array([np.inf, 0.5, 0.2])
    for seed in range(10):
        q, dq, r = _point3(seed)
        tau, _, _ = _step3(laws3, 0, gains, np.zeros(0), q, dq, r, tau_max=tau_max)
        e, de = q[:3] - r[:3], dq[:3] - r[3:6]
        sh = de + lam * e
        M, h = _hand_equivalent(laws3.model, q, dq, "reduced")
        t = M @ (r[6:] - lam * de - K * sh - kc * np.clip(sh / phi, -1, 1)) + h
        np.testing.assert_allclose(tau, np.clip(t, -tau_max, tau_max), rtol=1e-11, atol=1e-12)


def test_c_saturated_sta_for_three_joints(laws3):
    lam, W, lam_u = np.array([3.0, 3.5, 4.0]), np.array([2.0, 3.0, 4.0]), np.array([4.0, 5.0, 6.0])
    rho, s0, v_max = np.array([0.5, 0.6, 0.7]), np.array([0.3, 0.2, 0.1]), np.array([50.0, 40.0, 30.0])
    gains = np.r_[lam, W, lam_u, rho, s0, v_max, np.zeros(3), np.zeros(3)]
    for seed in range(10):
        q, dq, r = _point3(seed)
        z = np.random.default_rng(seed).uniform(-1.5, 1.5, 3)     # |u| > 1 and < 1 both occur
        tau, _, z1 = _step3(laws3, 2, gains, z, q, dq, r)
        sh = dq[:3] - r[3:6] + lam * (q[:3] - r[:3])
        u = z - lam_u * np.minimum(np.abs(sh), s0) ** rho * np.sign(sh)
        rate = np.where(np.abs(u) > 1.0, -u, -W * np.sign(sh))
        M, h = _hand_equivalent(laws3.model, q, dq, "reduced")
        np.testing.assert_allclose(tau, M @ (r[6:] - lam * (dq[:3] - r[3:6]) + v_max * u) + h, rtol=1e-11,
                                   atol=1e-12)
        np.testing.assert_allclose(z1, z + 1e-3 * rate, rtol=1e-13, atol=1e-15)


@pytest.mark.parametrize("inputs", [0, 1, 2])
def test_c_nfsmc_for_three_joints_has_27_product_rules(laws3, inputs):
    lam, K, gamma, nu = np.array([2.0, 3.0, 4.0]), np.array([1.0, 1.5, 2.0]), 5.0, np.array([0.1, 0.0, 0.2])
    spread, kf, phi_f = np.array([0.5, 0.7, 0.9]), np.array([0.3, 0.4, 0.5]), np.array([0.2, 0.3, 0.4])
    sing = np.array([-1.0, -0.7, 0.0, 0.6, 1.0])
    gains = np.r_[lam, K, np.full(3, gamma), nu, spread, kf, phi_f, np.zeros(3)]
    for seed in range(6):
        q, dq, r = _point3(seed)
        T = np.random.default_rng(seed).normal(size=(3, 27))
        tau, _, z1 = _step3(laws3, 3, gains, T.ravel(), q, dq, r, inputs=inputs, singletons=sing)
        e, de = q[:3] - r[:3], dq[:3] - r[3:6]
        sh = de + lam * e
        x = np.clip((sh, e, de)[inputs] / spread, -1, 1)
        mu = np.stack([np.maximum(-x, 0), 1 - np.abs(x), np.maximum(x, 0)], axis=1)     # (joint, N/Z/P)
        W = np.einsum("i,j,k->ijk", mu[0], mu[1], mu[2]).ravel()      # rule (i, j, k) = 9 i + 3 j + k
        Z = np.tanh(0.5 * W / W.sum())
        fuzzy = kf * np.interp(sh / phi_f, [-1, -0.5, 0, 0.5, 1], sing)
        v = T @ Z - K * sh - fuzzy
        M, h = _hand_equivalent(laws3.model, q, dq, "reduced")
        np.testing.assert_allclose(tau, M @ (r[6:] - lam * de + v) + h, rtol=1e-11, atol=1e-12)
        np.testing.assert_allclose(z1.reshape(3, 27), T - 1e-3 * gamma * (np.outer(sh, Z) + nu[:, None] * T),
                                   rtol=1e-12, atol=1e-14)


def test_c_composite_for_three_joints(laws3):
    lam, k1, k2, phi = np.array([3.0, 4.0, 5.0]), np.array([10.0, 11.0, 12.0]), np.array([50, 55, 60.0]), 0.05
    G = np.random.default_rng(9).normal(size=(3, _ND3))
    Klin = np.array([1.0, 2.0, 3.0])
    gains = np.r_[lam, k1, k2, np.full(3, phi), np.zeros(3), G.T.ravel(), Klin]     # G by columns
    m = laws3.model
    for seed in range(6):
        q, dq, r = _point3(seed)
        z = np.random.default_rng(seed).normal(size=6)
        tau, s, z1 = _step3(laws3, 4, gains, z, q, dq, r)
        dc = 0.5 * np.sin(q[1]) * np.einsum("i,kij,j->k", dq, m["G"], dq) / m["Kd"][3:]
        gd, gdd = G @ (q[3:] - dc), G @ dq[3:]
        de = dq[:3] - r[3:6]
        sh = de + lam * (q[:3] - r[:3]) - gd - lam * z[3:]
        a_r = r[6:] - lam * de + gdd + lam * gd
        sw = np.clip(sh / phi, -1, 1)
        v = -k1 * np.sqrt(np.abs(sh)) * sw + z[:3] - Klin * sh
        M, h = _hand_equivalent(m, q, dq, "reduced")
        np.testing.assert_allclose(s, sh, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(tau, M @ (a_r + v) + h, rtol=1e-11, atol=1e-12)
        np.testing.assert_allclose(z1, z + 1e-3 * np.r_[-k2 * sw, gd], rtol=1e-12, atol=1e-15)


def _hand_zoh_loop3(model, T, d, ref, lam, K, substeps, delay, quantum=0.0, noise=None):
    """The sampled-data loop of the test model with the computed-torque PD law, in numpy.

    At t_k: the measurement (joint angles rounded to `quantum`, noise[k] added to delta and
    ddelta), eq. 41 per joint, tau_k = M (theta_d'' - lam e' - K s) + h (reduced decoupling, no
    prediction); tau_k (or tau_k-1 with a delay) + d_k held over the period, `substeps` RK4 steps.
    """
    nl, nq = _NL3, _NQ3
    B = model["B"]

    def rhs(x, u):
        q, dq = x[:nq], x[nq:]
        F = -model["c"] * dq ** 2 - model["Dd"] * dq - model["Kd"] * q
        F[:nl] += u - model["viscous"] * dq[:nl]
        return np.r_[dq, np.linalg.solve(B, F)]

    x = np.zeros(2 * nq)
    h = (T[1] - T[0]) / substeps
    held = np.zeros(nl)
    qs, taus = [], []
    for k, t in enumerate(T):
        per = [[float(v[0]) for v in trajectory(t, ref[j], ref[nl + j], ref[2 * nl + j])] for j in range(nl)]
        r = np.array(per).T.ravel()           # theta_d[0..2], dtheta_d[0..2], ddtheta_d[0..2]
        xm = x.copy()
        if quantum:
            xm[:nl] = quantum * np.rint(x[:nl] / quantum)
        if noise is not None:
            xm[nl:nq] += noise[k, :nq - nl]
            xm[nq + nl:] += noise[k, nq - nl:]
        e, de = xm[:nl] - r[:nl], xm[nq:nq + nl] - r[nl:2 * nl]
        s = de + lam * e
        M, hh = _hand_equivalent(model, xm[:nq], xm[nq:], "reduced")
        tau = M @ (r[2 * nl:] - lam * de - K * s) + hh
        if delay:
            tau, held = held, tau
        qs.append(x[:nq].copy())
        taus.append(tau)
        u = tau + d[:, k]
        for _ in range(substeps):
            k1 = rhs(x, u)
            k2 = rhs(x + h / 2 * k1, u)
            k3 = rhs(x + h / 2 * k2, u)
            k4 = rhs(x + h * k3, u)
            x = x + h / 6 * (k1 + 2 * (k2 + k3) + k4)
    return np.array(qs), np.array(taus)


@pytest.mark.parametrize("delay, quantum, noisy", [(0, 0.0, False), (1, 0.0, False), (0, 2e-3, True)])
def test_engine_loop_for_three_joints_equals_hand_zoh_loop(laws3, delay, quantum, noisy):
    """The engine's sample loop for NL = 3 (eq. 41 and disturbance per joint, two runs in one batch,
    torque delay, encoder quantization, modal noise) against the same loop written in numpy, on the
    test model."""
    import ctypes

    nl, nq, nb = _NL3, _NQ3, 2
    T = np.arange(1501) * 1e-3
    lam, K = np.array([4.0, 5.0, 6.0]), np.array([8.0, 10.0, 12.0])
    gains = np.r_[lam, K, np.zeros(3), np.zeros(3), np.zeros(3)]          # SMC with kc = 0: the PD law
    ref = np.array([0.0, 0.1, -0.2, 0.5, -0.3, 0.4, 1.0, 1.2, 0.8])
    d = np.random.default_rng(5).normal(0.0, 0.5, (nb, nl, T.size))
    size = laws3.double_data_size()
    assert size == laws3.engine_data_size()
    data = np.zeros(size)
    laws3.double_data(data.ctypes.data)
    st = packing.engine_law_type(nl)()
    st.kind, st.decoupling, st.inputs, st.prediction = 0, 0, 0, 0.0
    for i in range(nl):
        st.tau_max[i] = np.inf

    class Sensors(ctypes.Structure):
        _fields_ = [("quantum", ctypes.c_double), ("delay", ctypes.c_int)]

    sens = Sensors(quantum, delay)
    noise = np.random.default_rng(6).normal(0.0, 1e-4, (nb, T.size, 2 * _ND3)) if noisy else None
    c = np.ascontiguousarray
    plant_data, plant_p, p = c(np.tile(data, (nb, 1))), c(np.full((nb, 1), laws3.model["viscous"])), \
        np.array([laws3.model["viscous"]])
    G, x0, z0 = c(np.tile(gains, (nb, 1))), np.zeros((nb, 2 * nq)), np.zeros((nb, 1))
    q, dq = np.empty((nb, T.size, nq)), np.empty((nb, T.size, nq))
    tau, s = np.empty((nb, T.size, nl)), np.empty((nb, T.size, nl))
    z, status, k_fail, x_fail = np.empty((nb, 1)), np.zeros(nb, np.intc), np.zeros(nb, np.intc), np.empty((nb, 12))
    failed = laws3.arm_engine_run_sensed(
        nb, T.size, T.ctypes.data, 1e-3, 2, ctypes.addressof(st), plant_data.ctypes.data, plant_p.ctypes.data,
        data.ctypes.data, p.ctypes.data, G.ctypes.data, ref.ctypes.data, None, ctypes.addressof(sens),
        None if noise is None else noise.ctypes.data,
        x0.ctypes.data, z0.ctypes.data, c(d).ctypes.data, q.ctypes.data, dq.ctypes.data, tau.ctypes.data,
        s.ctypes.data, z.ctypes.data, status.ctypes.data, k_fail.ctypes.data, x_fail.ctypes.data, 2)
    assert failed == 0 and status.tolist() == [0, 0]
    for b in range(nb):
        q_hand, tau_hand = _hand_zoh_loop3(laws3.model, T, d[b], ref, lam, K, 2, delay, quantum,
                                           None if noise is None else noise[b])
        np.testing.assert_allclose(tau[b], tau_hand, rtol=0, atol=1e-9)
        np.testing.assert_allclose(q[b], q_hand, rtol=0, atol=1e-11)
    assert abs(q[0, -1, 1] - ref[4]) < 0.05          # the move is made: joint 1 near thetaF[1]
    assert np.max(np.abs(q[0] - q[1])) > 1e-5        # the runs saw their own disturbance


# ------------------------------------- three links on the arm model of the build
def _three_link_engine_or_skip(p):
    try:
        engine._library(p)
    except engine.EngineUnavailable as exc:          # the n-link C model is not in this build
        pytest.skip(f"no three-link engine in this build: {exc}")


@pytest.mark.parametrize("name", ["STA", "SMC", "NF-SMC", "composite"])
def test_engine_equals_interconnect_for_three_links(name):
    """The engine's closed loop of the three-link exact arm against the python-control loop
    (Python law blocks, ZOH plant), eq. 41 per joint: the same run to rounding. The composite
    SMC's centrifugal deflection is the exact kinetic energy's gradient there."""
    import control as ct

    from flexctl.controllers import composite_smc
    from flexctl.loops import zoh_plant
    from flexctl.plant import arm_plant
    from flexctl.reference import reference

    three = ArmParameters(n_links=3, model="exact")
    _three_link_engine_or_skip(three)
    ctrl = {"STA": lambda: super_twisting(three), "SMC": lambda: smc(three, kc=1.0, phi=0.05),
            "NF-SMC": lambda: nf_smc(three), "composite": lambda: composite_smc(three)}[name]()
    thF, tf = np.array([0.1, -0.1, 0.1]), 0.5
    T = np.arange(0, 0.6, 1e-3)
    outputs = [f"theta[{i}]" for i in range(3)] + [f"tau[{i}]" for i in range(3)]
    loop = ct.interconnect([reference(0.0, thF, tf, n_links=3), ctrl, zoh_plant(arm_plant(three), 1e-3)],
                           inputs=[f"d[{i}]" for i in range(3)], outputs=outputs, check_unused=False)
    y = ct.input_output_response(loop, T, np.zeros((3, T.size))).outputs
    law = ctrl.law
    spec = engine.law_spec(law)
    gains = law.validate({k[len(ctrl.name) + 1:]: v for k, v in ctrl.params.items()})     # the block's gains
    nq = 3 + three.n_delta
    out = engine.run(spec, T, engine.pack_gains(spec, gains)[None], np.zeros((1, 3, T.size)),
                     np.zeros((1, 2 * nq)), np.asarray(law.initial_state(), dtype=float)[None], [three],
                     engine.reference_vector(0.0, thF, tf, 3), threads=1)
    assert out.status.tolist() == [0]
    np.testing.assert_allclose(out.q[0, :, :3].T, y[:3], rtol=0, atol=1e-12)
    np.testing.assert_allclose(out.tau[0].T, y[3:6], rtol=0, atol=1e-11)
    assert np.all(y[:3, -1] * np.sign(thF) > 0.2 * np.abs(thF))          # every joint moved towards thetaF
