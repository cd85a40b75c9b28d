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
from flexctl.arm import FlexibleArm, ModelValidityError
from flexctl.controllers import nf_smc, smc, super_twisting
from flexctl.controllers.block import Signals
from flexctl.loops import closed_loop, simulate, simulate_batch
from flexctl.params import ArmParameters
from flexctl.paper import PaperSetup, make_controller
from flexctl.reference import disturbance, trajectory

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


# --------------------------------------------------- whole closed loops
@pytest.mark.parametrize("name,decoupling,midpoint",
                         list(itertools.product(NAMES, ("reduced", "rigid"), (True, False))))
def test_engine_equals_python_path_over_10_s(name, decoupling, midpoint):
    """10 s at 1 kHz, sigma = 6 (rad/s^2 axis): theta and tips to 1e-12, adaptive weights equal."""
    ctrl = make_controller(name, SETUP, decoupling=decoupling, midpoint=midpoint)
    d = _d(6.0)
    c = simulate_batch(ctrl, T10, d)
    p = simulate_batch(ctrl, T10, d, backend="numpy")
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
    p = simulate_batch(ctrl, T10, d, backend="numpy")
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
        cb = simulate(closed_loop(make_controller(name, SETUP, backend="c"), flexctl.arm_plant(backend="c")), T, d)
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
    from flexctl import fmu

    def no_compiler():
        raise fmu.BuildError("flexctl.fmu: no C compiler found (looked for $CC, cc, gcc, clang)")

    monkeypatch.setenv("FLEXCTL_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(fmu, "require_compiler", no_compiler, raising=False)
    monkeypatch.setattr(fmu, "_compiler", no_compiler)
    engine.engine_library.cache_clear()
    try:
        with pytest.raises(engine.EngineUnavailable) as err:
            simulate_batch(smc(dt=1e-3), T10[:10], np.zeros((2, 10)))
        msg = str(err.value)
        assert "C compiler" in msg and "backend='numpy'" in msg and "\n" not in msg
        simulate_batch(smc(dt=1e-3), T10[:10], np.zeros((2, 10)), backend="numpy")   # the fallback works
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
    p = simulate_batch(ctrl, T, np.zeros((2, T.size)), arm=nominal, backend="numpy")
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
