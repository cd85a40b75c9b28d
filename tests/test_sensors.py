"""Sensor and actuator models in the loop (flexctl.sensors), on the engine, the fallback and the blocks."""

import ctypes

import numpy as np
import pytest

import flexctl
from flexctl import engine
from flexctl.native import packing
from flexctl.controllers import smc
from flexctl.loops import closed_loop, simulate, simulate_batch
from flexctl.paper import PaperSetup, make_controller
from flexctl.reference import disturbance, trajectory
from flexctl.sensors import SensorModel, delay_block, sensor_block, sensor_noise

SETUP = PaperSetup()
TS = 1e-3
NOISY = SensorModel(delta_noise=2e-5, ddelta_noise=1e-3, delay=True)


def _d(T, sigma=6.0, seed=0):
    return disturbance(T, sigma, seed=seed, Tw=1e-3, scaling="acceleration")


def _signals(res, base, n=2):
    return np.column_stack([res.signal(f"{base}[{i}]") for i in range(n)])


# ------------------------------------------------------------ the model itself
def test_quantisation_error_is_at_most_half_a_count_and_zero_on_the_grid():
    s = SensorModel()                                   # 2**16 counts per revolution
    delta = 2 * np.pi / 2 ** 16
    assert s.quantum == delta
    rng = np.random.default_rng(0)
    q = np.zeros((5000, 6))
    q[:, :2] = rng.uniform(-4, 4, (5000, 2))
    qm, dqm = s.measure(q, q)
    err = np.abs(qm[:, :2] - q[:, :2])
    assert err.max() <= delta / 2 * (1 + 1e-9) and err.max() > 0.49 * delta    # the bound is reached
    np.testing.assert_allclose(qm[:, :2] / delta, np.round(qm[:, :2] / delta), rtol=0, atol=1e-6)
    assert np.array_equal(dqm, q) and np.array_equal(qm[:, 2:], q[:, 2:])    # rates and deltas exact
    on_grid = np.zeros((11429, 6))
    on_grid[:, :2] = delta * np.arange(-40000, 40000, 7.0)[:, None]        # multiples of Delta
    assert np.array_equal(s.measure(on_grid, on_grid)[0], on_grid)
    assert np.array_equal(SensorModel(encoder_counts=None).measure(q, q)[0], q)


@pytest.mark.needs_cc
def test_c_measurement_equals_the_python_model_bit_for_bit():
    lib = engine.engine_library(2)
    rng = np.random.default_rng(1)
    for sm in (SensorModel(), SensorModel(encoder_counts=1000, delta_noise=1e-3, ddelta_noise=0.1)):
        st = packing.EngineSensors(sm.quantum, 0)
        for _ in range(50):
            x = rng.normal(0, 1.0, 12)
            noise = rng.normal(0, 1e-3, 8)
            qm, dqm = np.zeros(6), np.zeros(6)
            lib.engine_measure(ctypes.addressof(st), x.ctypes.data, noise.ctypes.data, qm.ctypes.data,
                               dqm.ctypes.data)
            pq, pdq = sm.measure(x[None, :6], x[None, 6:], noise[None])
            assert np.array_equal(qm, pq[0]) and np.array_equal(dqm, pdq[0])


def test_noise_statistics_and_reproducibility():
    # 10^4 samples x 4 coordinates = N = 4e4 draws: the sample std has a relative standard
    # error 1/sqrt(2N) = 0.35 %, the mean a standard error std/sqrt(N), the lag-1
    # autocorrelation 1/sqrt(N) = 0.5 %; every bound below is 5 standard errors.
    s = SensorModel(encoder_counts=None, delta_noise=3e-5, ddelta_noise=2e-3)
    n = s.noise(10_000, 4, seed=11)
    N = n.shape[0] * 4
    for block, std in ((n[:, :4], 3e-5), (n[:, 4:], 2e-3)):
        assert abs(block.std() / std - 1) < 5 / np.sqrt(2 * N)
        assert abs(block.mean()) < 5 * std / np.sqrt(N)
        lag1 = np.mean(block[1:] * block[:-1]) / block.var()
        assert abs(lag1) < 5 / np.sqrt(N)
    assert np.array_equal(n, s.noise(10_000, 4, seed=11))                     # reproducible
    assert np.array_equal(n[:100], s.noise(100, 4, seed=11))                  # prefix property
    assert not np.array_equal(n, s.noise(10_000, 4, seed=12))
    assert SensorModel().noise(10, 4) is None
    # one seed for all runs (common random numbers), or one per run
    b = sensor_noise(s, 3, 50, 4, noise_seed=5)
    assert np.array_equal(b[0], b[2]) and np.array_equal(b[1], s.noise(50, 4, 5))
    assert not np.array_equal(sensor_noise(s, 2, 50, 4, [5, 6])[1], b[1])


def test_tip_noise_is_the_mode_shape_norm_times_delta_noise():
    arm = flexctl.FlexibleArm()
    s = SensorModel(delta_noise=1e-3)
    rng = np.random.default_rng(2)
    delta = rng.standard_normal((200_000, 4)) * 1e-3
    w = np.column_stack([delta[:, :2] @ arm.phi1, delta[:, 2:] @ arm.phi2])      # tip deflections
    np.testing.assert_allclose(w.std(axis=0), s.tip_noise(arm), rtol=5 / np.sqrt(2 * 200_000))
    t = SensorModel.from_tip_noise(2e-3, arm, delay=True)
    assert t.tip_noise(arm).max() == pytest.approx(2e-3, rel=1e-12) and t.delay


@pytest.mark.parametrize("kw, field", [
    (dict(encoder_counts=0), "encoder_counts"), (dict(encoder_counts=2.5), "encoder_counts"),
    (dict(encoder_counts=True), "encoder_counts"), (dict(delta_noise=np.nan), "delta_noise"),
    (dict(delta_noise=-1e-3), "delta_noise"), (dict(ddelta_noise=np.inf), "ddelta_noise"),
    (dict(ddelta_noise="0.1"), "ddelta_noise"), (dict(delay=1), "delay")])
def test_bad_fields_raise_value_error_naming_them(kw, field):
    with pytest.raises(ValueError, match=field) as err:
        SensorModel(**kw)
    assert repr(next(iter(kw.values())))[:3] in str(err.value)


def test_bad_loop_arguments_raise_value_error():
    T = np.arange(0, 0.01, TS)
    d = np.zeros((2, 2, T.size))
    with pytest.raises(ValueError, match="noise_seed"):
        simulate_batch(smc(), T, d, sensors=NOISY, noise_seed=-1)
    with pytest.raises(ValueError, match="noise_seed must be one int or a sequence of 2"):
        simulate_batch(smc(), T, d, sensors=NOISY, noise_seed=[1, 2, 3])
    with pytest.raises(ValueError, match="sensors must be a SensorModel"):
        simulate_batch(smc(), T, d, sensors={"delay": True})
    with pytest.raises(ValueError, match="sampled-data"):
        closed_loop(smc(dt=0.0, phi=0.1), sensors=NOISY)
    with pytest.raises(ValueError, match="dt"):
        sensor_block(NOISY, dt=0.0)
    with pytest.raises(ValueError, match="dt"):
        delay_block(dt=-1e-3)


# ----------------------------------------------------------- in the loop
def test_delay_shifts_the_applied_torque_by_exactly_one_sample():
    """SMC has no states: its torque is a function of the measured state, so recompute it."""
    T = np.arange(0, 1.0, TS)
    ctrl = smc(dt=TS)
    sm = SensorModel(delay=True)
    d = _d(T)
    b = simulate_batch(ctrl, T, d, sensors=sm)
    assert np.array_equal(b.tau[0, 0], [0.0, 0.0])                      # nothing over [t_0, t_1)
    c = engine.CController(ctrl.law)
    pos, vel, acc = trajectory(T)
    q = np.concatenate((b.theta[0], b.delta[0]), axis=1)
    dq = np.concatenate((b.dtheta[0], b.ddelta[0]), axis=1)
    qm, dqm = sm.measure(q, dq)
    for k in range(0, T.size - 1, 37):
        tau_k, _, _ = c.evaluate(np.zeros(0), qm[k], dqm[k], np.r_[pos[:, k], vel[:, k], acc[:, k]],
                                 ctrl.law.defaults)
        np.testing.assert_allclose(b.tau[0, k + 1], tau_k, rtol=1e-13, atol=1e-13)
    # the interconnect: applied tau is the command tau_c one sample late
    res = simulate(closed_loop(ctrl, sensors=sm), T[:300], d[:, :300])
    tc, ta = _signals(res, "tau_c"), _signals(res, "tau")
    assert np.array_equal(ta[1:], tc[:-1]) and np.array_equal(ta[0], [0.0, 0.0])
    np.testing.assert_allclose(ta, b.tau[0, :300], rtol=0, atol=1e-12)


@pytest.mark.needs_cc
@pytest.mark.parametrize("name", ["STA", "NF-SMC", "SMC"])
def test_engine_equals_numpy_fallback_with_sensors_over_5_s(name):
    """5 s at 1 kHz (the move and 2 s of settling), two noise seeds, delay and quantisation on.

    (With the delay on a mismatched plant, mp = 0.12, STA's loop is close to unstable and
    amplifies round-off by ~10x per second: 4e-14 rad at 5 s, 3.5e-12 at 10 s; the nominal
    plant stays at 1e-15 over 10 s. The nominal plant keeps the 1e-12 check meaningful.)"""
    ctrl = make_controller(name, SETUP)
    T = SETUP.T[:5000]
    d = np.stack([_d(T, 6.0, s) for s in range(2)])
    arms = SETUP.arm                            # the controllers' nominal arm (the paper's): no mismatch
    c = simulate_batch(ctrl, T, d, arm=arms, sensors=NOISY, noise_seed=[3, 4])
    p = simulate_batch(ctrl, T, d, arm=arms, sensors=NOISY, noise_seed=[3, 4], backend="python")
    assert c.diverged.tolist() == p.diverged.tolist() == [False, False]
    np.testing.assert_allclose(c.theta, p.theta, rtol=0, atol=1e-12)
    np.testing.assert_allclose(c.tip_deflection, p.tip_deflection, rtol=0, atol=1e-12)
    np.testing.assert_allclose(c.tau, p.tau, rtol=1e-9, atol=1e-11)
    ideal = simulate_batch(ctrl, T, d, arm=arms)
    assert np.abs(ideal.theta - c.theta).max() > 1e-5        # the sensors do act on the loop


@pytest.mark.needs_cc
@pytest.mark.parametrize("name", ["STA", "NF-SMC"])
@pytest.mark.parametrize("backend", ["python", "c"])
def test_interconnect_with_sensor_blocks_equals_engine(name, backend):
    T = SETUP.T[:800]
    d = _d(T)
    ctrl = make_controller(name, SETUP, backend=backend)
    plant = flexctl.arm_plant(SETUP.arm, backend=backend)
    res = simulate(closed_loop(ctrl, plant, sensors=NOISY, noise_seed=9), T, d)
    b = simulate_batch(ctrl, T, d, sensors=NOISY, noise_seed=9)
    np.testing.assert_allclose(_signals(res, "theta"), b.theta[0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(_signals(res, "tip_deflection"), b.tip_deflection[0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(_signals(res, "tau"), b.tau[0], rtol=0, atol=1e-10)
    # what the controller read: quantised angles, the true rates, noisy deflections
    th_m = _signals(res, "theta_m")
    assert np.array_equal(th_m, NOISY.quantum * np.round(th_m / NOISY.quantum))
    assert np.array_equal(_signals(res, "dtheta_m"), _signals(res, "dtheta"))
    noise = NOISY.noise(T.size, 4, 9)
    np.testing.assert_allclose(_signals(res, "delta_m", 4) - _signals(res, "delta", 4), noise[:, :4],
                               rtol=1e-6, atol=1e-15)


def test_no_sensors_is_todays_loop_bit_for_bit():
    """sensors=None takes the entry points of before; an exact SensorModel the new one: the same bits."""
    T = SETUP.T[:3000]
    d = _d(T, 20.0)
    ctrl = make_controller("NF-SMC", SETUP)
    spec = ctrl.law
    today = simulate_batch(ctrl, T, d)
    exact = SensorModel(encoder_counts=None)
    for kw in (dict(sensors=exact), dict(sensors=exact, noise_seed=[4])):
        b = simulate_batch(ctrl, T, d, **kw)
        for f in ("theta", "delta", "tau", "s", "controller_states"):
            assert np.array_equal(getattr(b, f), getattr(today, f), equal_nan=True), f
    p_today = simulate_batch(ctrl, T[:500], d[:, :500], backend="python")
    p_exact = simulate_batch(ctrl, T[:500], d[:, :500], backend="python", sensors=exact)
    assert np.array_equal(p_today.theta, p_exact.theta)
    a = simulate(closed_loop(ctrl), T[:200], d[:, :200])
    e = simulate(closed_loop(ctrl, sensors=exact), T[:200], d[:, :200])
    assert np.array_equal(_signals(a, "theta"), _signals(e, "theta"))
    assert spec is ctrl.law and ctrl.input_labels[0] == "theta[0]"     # the block itself is not rewired


def test_one_seed_is_common_random_numbers_across_runs():
    T = SETUP.T[:2000]
    ctrl = make_controller("STA", SETUP)
    d = np.zeros((3, 2, T.size))
    sm = SensorModel(delta_noise=5e-5)
    same = simulate_batch(ctrl, T, d, sensors=sm, noise_seed=7)
    assert np.array_equal(same.theta[0], same.theta[1]) and np.array_equal(same.theta[0], same.theta[2])
    per = simulate_batch(ctrl, T, d, sensors=sm, noise_seed=[7, 8, 7])
    assert np.array_equal(per.theta[0], same.theta[0]) and np.array_equal(per.theta[2], same.theta[0])
    assert not np.array_equal(per.theta[1], per.theta[0])
