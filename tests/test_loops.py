"""Tests of the closed loops: ZOH plant, interconnect, fast path, divergence flag."""


import numpy as np
import pytest
import control as ct

import flexctl
from flexctl.controllers import nf_smc, smc, super_twisting
from flexctl.loops import closed_loop, simulate, simulate_batch, zoh_plant
from flexctl.reference import disturbance, reference

TS = 1e-3
CONTROLLERS = {
    "smc": lambda **k: smc(**k),
    "sta": lambda **k: super_twisting(**k),
    "nfsmc": lambda **k: nf_smc(**k),
}


def _theta(res):
    return np.column_stack([res.signal("theta[0]"), res.signal("theta[1]")])


def test_zoh_plant_matches_the_continuous_plant_under_a_held_input():
    # RK4 with h = 1 ms on modes up to 29 Hz (h omega = 0.18): the relative error
    # of the fastest (29 Hz) component is O((h omega)^4) ~ 1e-3, and that component
    # is < 1e-4 rad here, so the ZOH plant agrees with a tight RK45 solution
    # (the input is constant, so the hold is exact) to < 1e-7 (measured 2.3e-8).
    plant = flexctl.arm_plant()
    T = np.arange(0, 1.0, TS)
    U = np.zeros((4, T.size))
    U[0], U[1] = 0.05, -0.01
    cont = ct.input_output_response(plant, T, U, solve_ivp_kwargs=dict(rtol=1e-11, atol=1e-13))
    disc = ct.input_output_response(zoh_plant(plant, TS), T, U)
    for name in ("theta[0]", "theta[1]", "tip_deflection[0]"):
        np.testing.assert_allclose(disc.outputs[name], cont.outputs[name], atol=1e-7, rtol=0)


def test_zoh_plant_rejects_bad_input():
    with pytest.raises(ValueError, match="Ts"):
        zoh_plant(Ts=0.0)
    with pytest.raises(ValueError, match="substeps"):
        zoh_plant(substeps=0)
    with pytest.raises(ValueError, match="plant"):
        zoh_plant(zoh_plant())


def test_closed_loop_is_wired_by_name():
    loop = closed_loop(nf_smc(dt=TS))
    assert loop.input_labels == ["d[0]", "d[1]"]
    assert loop.dt == TS
    for name in ("theta[0]", "delta[3]", "tip_deflection[1]", "theta_d[1]", "dtheta_d[0]", "tau[1]", "s[0]"):
        assert name in loop.output_labels
    assert "nfsmc_gamma" in loop.params and "arm_mp" in loop.params and "ref_tf" in loop.params


def test_manual_three_line_wiring_equals_closed_loop():
    ctrl = super_twisting(dt=TS)
    plant, ref = zoh_plant(flexctl.arm_plant(), TS), reference()
    manual = ct.interconnect([ref, ctrl, plant], inputs=["d[0]", "d[1]"],
                             outputs=["theta[0]", "theta[1]", "tau[0]"], check_unused=False)
    T = np.arange(0, 0.5, TS)
    d = disturbance(T, 6.0, seed=2, scaling="acceleration")
    a = ct.input_output_response(manual, T, d)
    b = simulate(closed_loop(ctrl), T, d).response
    for name in ("theta[0]", "theta[1]", "tau[0]"):
        np.testing.assert_array_equal(a.outputs[name], b.outputs[name])


@pytest.mark.parametrize("kind", CONTROLLERS)
def test_fast_path_agrees_with_interconnect(kind):
    # Same equations; only the linear solver differs (LAPACK dposv vs numpy solve),
    # so the trajectories agree to round-off amplified by the loop: << 1e-6 rad.
    ctrl = CONTROLLERS[kind](dt=TS)
    T = np.arange(0, 1.5, TS)
    d = disturbance(T, 6.0, seed=5, scaling="acceleration")
    ref = simulate(closed_loop(ctrl), T, d)
    fast = simulate_batch(ctrl, T, d)
    np.testing.assert_allclose(fast.theta[0], _theta(ref), atol=1e-6, rtol=0)
    np.testing.assert_allclose(fast.tau[0, :, 0], ref.signal("tau[0]"), atol=1e-6 * 100, rtol=0)


@pytest.mark.parametrize("kind", list(CONTROLLERS) + ["sta_saturated"])
def test_tracks_at_sigma_zero_and_deflection_decays_at_the_structural_rate(kind):
    T = np.arange(0, 10, TS)
    make = CONTROLLERS.get(kind, lambda **k: super_twisting(form="saturated", **k))
    b = simulate_batch(make(dt=TS), T, np.zeros((2, T.size)))
    e = b.theta[0] - b.theta_d
    assert np.max(np.abs(e[T >= 4.0])) <= 1e-3               # tf + 1 s = 4 s
    # Joint tracking leaves link 1's first clamped mode (0.44 Hz, zeta = 0.01)
    # with structural damping only: its envelope decays by exp(-zeta w dt).
    w = np.abs(b.tip_deflection[0, :, 0])
    ratio = w[T >= 8].max() / w[(T >= 4) & (T < 6)].max()
    structural = np.exp(-0.01 * 2 * np.pi * 0.438 * 4.0)      # 0.896
    assert ratio < 0.95 and ratio == pytest.approx(structural, abs=0.04)


@pytest.mark.parametrize("kind, kw", [("smc", dict(kc=5.0, phi=0.05)), ("sta", dict(phi=0.05)),
                                      ("nfsmc", {})])
def test_sampled_data_agrees_with_continuous(kind, kw):
    # Continuous exact decoupling keeps theta = theta_d to ~1e-11 rad. The 1 kHz
    # sampled-data loop differs by the ZOH effect, O(Ts) through the ~2e-4 kg m^2
    # reduced inertia of joint 2: measured <= 2.5e-4 rad over 4 s; tolerance 5e-4
    # rad (1e-3 of the 0.5 rad move) on joint 2 and 1e-5 rad on joint 1.
    T = np.arange(0, 1.5, TS)
    cont = simulate(closed_loop(CONTROLLERS[kind](**kw)), T,
                    solve_ivp_kwargs=dict(max_step=TS, rtol=1e-8, atol=1e-10))
    disc = simulate_batch(CONTROLLERS[kind](dt=TS, **kw), T, np.zeros((2, T.size)))
    assert cont.status == "ok"
    diff = np.abs(_theta(cont) - disc.theta[0]).max(axis=0)
    assert diff[0] <= 1e-5 and diff[1] <= 5e-4


def test_nf_smc_rejects_a_disturbance_it_can_reject():
    # sigma = 2 rad/s^2 at acceleration level (d = M_r(q0) w sin 2 pi t), Tw = 1 ms.
    # Per-step kicks of sigma Ts into s' = -K s + ... give a stationary rms of about
    # sigma sqrt(Ts / (2 K)) / sqrt(2) = 0.01 rad/s (K = 10 1/s, sin^2 averages 1/2;
    # measured 0.007). The band is 20x that: the peaks, during the move, are ~12x.
    # Starting joint 2 0.1 rad off (s(0) = 0.5 rad/s; a joint-1 error that large
    # bends link 1 past the model's range), s must enter the band within 1 s
    # and stay in it for the rest of the 10 s; the weights T stay bounded.
    T = np.arange(0, 10, TS)
    seeds = range(3)
    d = np.array([disturbance(T, 2.0, seed=s, Tw=1e-3, scaling="acceleration") for s in seeds])
    x0 = np.zeros(12)
    x0[1] = 0.1
    b = simulate_batch(nf_smc(dt=TS), T, d, x0=x0)
    assert not b.diverged.any()
    band = 0.2
    assert np.all(np.abs(b.s[:, 0, 1]) >= 0.49)                       # started outside
    assert np.all(np.abs(b.s[:, T >= 1.0, :]) <= band)
    assert np.sqrt(np.mean(b.s[:, T >= 1.0, :] ** 2)) < 0.02
    assert np.all(np.abs(b.controller_states) < 1.0)                 # T bounded [rad/s^2]


def test_a_diverging_run_is_flagged_not_raised_and_does_not_hang():
    T = np.arange(0, 1.0, TS)
    d = disturbance(T, 5.0, seed=0, scaling="torque")   # 5 N m on joint 2: the deflection leaves the range at 0.5 s
    res = simulate(closed_loop(super_twisting(dt=TS)), T, d)   # returns (no hang: the test ends)
    assert res.status == "diverged" and "ModelValidityError" in res.message
    fast = simulate_batch(super_twisting(dt=TS), T, np.array([d, np.zeros_like(d)]))
    assert fast.diverged.tolist() == [True, False]
    assert np.isnan(fast.theta[0, -1]).all() and np.isfinite(fast.theta[1]).all()


def test_simulate_batch_rejects_bad_input():
    T = np.arange(0, 0.1, TS)
    with pytest.raises(ValueError, match="d must"):
        simulate_batch(smc(), T, np.zeros((3, T.size)))
    with pytest.raises(ValueError, match="dt"):
        simulate_batch(smc(dt=2e-3), T, np.zeros((2, T.size)))
    with pytest.raises(ValueError, match="T must"):
        simulate_batch(smc(), T + 1.0, np.zeros((2, T.size)))
    with pytest.raises(ValueError, match="x0"):
        simulate_batch(smc(), T, np.zeros((2, T.size)), x0=np.zeros(5))
    with pytest.raises(ValueError, match="flexctl controller"):
        simulate_batch(flexctl.arm_plant(), T, np.zeros((2, T.size)))
    with pytest.raises(ValueError, match="d must"):
        simulate(closed_loop(smc(dt=TS)), T, np.zeros((3, T.size)))


def test_wire_your_own_example_runs(capsys):
    import runpy
    from pathlib import Path
    runpy.run_path(str(Path(__file__).resolve().parents[1] / "examples" / "wire_your_own.py"))
    out = capsys.readouterr().out
    err = float(out.split(":")[-1].split()[0])
    assert err < 1e-3


@pytest.mark.parametrize("make", [smc, super_twisting, nf_smc])
def test_every_factory_default_simulates_1_s_through_closed_loop(make):
    """No hard-sign continuous block by default: the defaults are the 1 kHz sampled-data blocks."""
    T = np.arange(0, 1.0, 1e-3)
    res = simulate(closed_loop(make()), T)
    assert res.status == "ok"
    assert abs(res.signal("theta[0]")[-1] - res.signal("theta_d[0]")[-1]) < 0.05


def test_simulate_batch_refuses_params_it_would_ignore():
    T = np.arange(0, 0.01, TS)
    with pytest.raises(ValueError, match=r"params key 'lam' is not a param of controller 'sta'.*did you mean sta_lam"):
        simulate_batch(super_twisting(), T, np.zeros((2, T.size)), params={"lam": 3.0})
    with pytest.raises(ValueError, match=r"'arm_mp'.*the true plant is set by arm="):
        simulate_batch(super_twisting(), T, np.zeros((2, T.size)), params={"arm_mp": 0.2})


# ------------------------------------------------------------------ n links
THREE = flexctl.ArmParameters.uniform(3, model="exact")
MOVE3 = dict(theta0=[0.1, 0.0, -0.2], thetaF=[0.5, 0.2, -0.1], tf=[0.2, 0.3, 0.25])


def test_three_link_interconnect_and_batch_fallback_run_the_same_equations():
    from nlink_toy import pd_block, reference_block

    c = pd_block(THREE, kp=0.3, kd=0.05)
    T = np.arange(0, 0.4, TS)
    d = np.zeros((3, T.size))
    d[2, 100:] = 0.002
    loop = closed_loop(c, flexctl.arm_plant(THREE), reference_block(3, **MOVE3))
    assert loop.input_labels == ["d[0]", "d[1]", "d[2]"]
    x0 = np.zeros(loop.nstates)
    x0[:3] = MOVE3["theta0"]
    res = simulate(loop, T, d, x0=x0)
    batch = simulate_batch(c, T, np.stack([d, 0 * d]), arm=THREE, backend="python", **MOVE3)
    assert res.status == "ok" and batch.status == ["ok", "ok"]
    theta = np.column_stack([res.signal(f"theta[{i}]") for i in range(3)])
    w = np.column_stack([res.signal(f"tip_deflection[{i}]") for i in range(3)])
    tau = np.column_stack([res.signal(f"tau[{i}]") for i in range(3)])
    assert batch.theta.shape == (2, T.size, 3) and batch.delta.shape == (2, T.size, 6)
    np.testing.assert_allclose(batch.theta[0], theta, atol=1e-12)
    np.testing.assert_allclose(batch.tip_deflection[0], w, atol=1e-12)
    np.testing.assert_allclose(batch.tau[0], tau, atol=1e-12)
    assert np.abs(batch.theta[0] - batch.theta[1]).max() > 1e-5          # the disturbance acted
    moved = (batch.theta[1, -1] - MOVE3["theta0"]) / (np.array(MOVE3["thetaF"]) - MOVE3["theta0"])
    assert np.all((moved > 0.1) & (moved < 1.5))        # every joint on its way (a weak PD, 0.4 s)


def test_three_link_shapes_are_checked_and_named():
    from nlink_toy import pd_block

    c = pd_block(THREE)
    T = np.arange(0, 0.01, TS)
    with pytest.raises(ValueError, match=r"d must have shape \(nb, 3, 10\)"):
        simulate_batch(c, T, np.zeros((2, T.size)), arm=THREE, backend="python")
    with pytest.raises(ValueError, match=r"thetaF must be a finite scalar or have shape \(3,\)"):
        simulate_batch(c, T, np.zeros((3, T.size)), arm=THREE, backend="python", thetaF=[0.1, 0.2])
    with pytest.raises(ValueError, match="controller model has 3 links"):
        simulate_batch(c, T, np.zeros((3, T.size)), arm=flexctl.ArmParameters(), backend="python")
    loop = closed_loop(c, flexctl.arm_plant(THREE), _ref3())
    with pytest.raises(ValueError, match=r"d must have shape \(3, 10\)"):
        simulate(loop, T, np.zeros((2, T.size)))


def _ref3():
    from nlink_toy import reference_block

    return reference_block(3)


def test_a_diverging_three_link_run_is_flagged_with_the_link_that_left_the_range():
    from nlink_toy import pd_block

    T = np.arange(0, 0.1, TS)
    batch = simulate_batch(pd_block(THREE, kp=4.0, kd=1.0), T, np.zeros((3, T.size)), arm=THREE,
                           backend="python")
    assert batch.diverged.tolist() == [True] and 0 < batch.t_diverged[0] < 0.1
    assert "tip_deflection[2]" in batch.message[0] and "exact model" in batch.message[0]
    assert np.isnan(batch.theta[0, -1]).all()


def test_zoh_plant_knows_the_arm_interface_of_any_number_of_links():
    from flexctl.loops import has_arm_interface, n_joints

    for p in (THREE, flexctl.ArmParameters(n_links=3, n_modes=(1, 3, 2)), flexctl.ArmParameters()):
        plant = flexctl.arm_plant(p)
        assert has_arm_interface(plant) and n_joints(plant) == p.n_links
    assert not has_arm_interface(ct.nlsys(lambda t, x, u, p: -x, None, states=2, inputs=1, outputs=2))


def test_joint_trajectory_is_eq41_per_joint():
    from flexctl.loops import joint_trajectory
    from flexctl.reference import trajectory

    T = np.linspace(0, 4, 9)
    for a, b in zip(joint_trajectory(T, 0.0, 0.5, 3.0), trajectory(T, 0.0, 0.5, 3.0)):
        np.testing.assert_array_equal(a, b)
    pos, vel, acc = joint_trajectory(T, **MOVE3, n=3)
    for i in range(3):
        one = trajectory(T, MOVE3["theta0"][i], MOVE3["thetaF"][i], MOVE3["tf"][i])
        np.testing.assert_array_equal(np.array([pos[i], vel[i], acc[i]]), [r[0] for r in one])


@pytest.mark.needs_cc
@pytest.mark.parametrize("arm", [flexctl.ArmParameters(model="exact", foreshortening=True, curvature=True),
                                 flexctl.ArmParameters(n_links=3, n_modes=(2, 1, 3), foreshortening=True,
                                                       curvature=True, mp=0.05)], ids=["2x2", "2x1x3"])
def test_the_engine_runs_the_foreshortened_arm_with_curvature_as_numpy_does(arm):
    """The compiled engine's closed loop (true plant and controller model: exact + foreshortening +
    curvature) equals the batched Python model's to 1e-9 on a 0.3 s move with a disturbance."""
    T = np.arange(0, 0.3, TS)
    n = arm.n_links
    move = dict(theta0=[0.0] * n, thetaF=[0.2] * n, tf=[0.3] * n)
    d = np.zeros((n, T.size))
    d[0] = 0.5 * np.sin(40 * T)
    ctrl = smc(arm, dt=TS)
    c = simulate_batch(ctrl, T, d, arm=arm, **move)
    p = simulate_batch(ctrl, T, d, arm=arm, backend="python", **move)
    assert c.status == p.status == ["ok"]
    assert np.max(np.abs(c.tip_deflection)) > 1e-3           # the links do bend
    np.testing.assert_allclose(c.theta, p.theta, rtol=0, atol=1e-9)
    np.testing.assert_allclose(c.tip_deflection, p.tip_deflection, rtol=0, atol=1e-9)
    np.testing.assert_allclose(c.tau, p.tau, rtol=1e-9, atol=1e-9)
