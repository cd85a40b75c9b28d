"""Tests of the eq. 41 reference block and the eq. 42 disturbance."""

import numpy as np
import pytest
import control as ct

from flexctl.reference import disturbance, disturbance_gain, reference, trajectory


def test_endpoints_and_hold_after_tf():
    t = np.array([-1.0, 0.0, 3.0, 3.5, 10.0])
    pos, vel, acc = trajectory(t, [0.0, 0.1], [0.5, -0.2], [3.0, 2.0])
    np.testing.assert_allclose(pos[0], [0.0, 0.0, 0.5, 0.5, 0.5], atol=1e-15)
    np.testing.assert_allclose(pos[1, 3:], -0.2, atol=1e-15)     # joint 2 ends at tf = 2 s
    assert np.all(vel[:, [0, 1, 3, 4]] == 0) and np.all(acc[:, [0, 1, 3, 4]] == 0)


def test_midpoint_velocity_is_twice_the_mean_velocity():
    # eq. 41: dtheta = (thF - th0)/tf (1 - cos(2 pi t/tf)), peak 2 (thF - th0)/tf at tf/2
    _, vel, acc = trajectory(1.5, 0.0, 0.5, 3.0)
    assert vel[0] == pytest.approx(2 * 0.5 / 3.0, rel=1e-14)
    assert acc[0] == pytest.approx(0.0, abs=1e-14)


def test_derivatives_match_finite_differences():
    # Central differences have truncation error h^2/6 max|f'''|; with h = 1e-5 and
    # |d^3 theta/dt^3| <= 0.5 (2 pi/3)^3 < 5 that is < 1e-9; round-off eps/h ~ 1e-11.
    t = np.linspace(0.05, 2.95, 59)
    h = 1e-5
    p_plus, v_plus, _ = trajectory(t + h)
    p_minus, v_minus, _ = trajectory(t - h)
    _, vel, acc = trajectory(t)
    np.testing.assert_allclose((p_plus - p_minus) / (2 * h), vel, atol=1e-8)
    np.testing.assert_allclose((v_plus - v_minus) / (2 * h), acc, atol=1e-8)


def test_reference_block_contract_and_values():
    ref = reference(theta0=0.0, thetaF=0.5, tf=3.0, name="r")
    assert ref.output_labels == ["theta_d[0]", "theta_d[1]", "dtheta_d[0]", "dtheta_d[1]",
                                 "ddtheta_d[0]", "ddtheta_d[1]"]
    assert ref.ninputs == 0 and ref.nstates == 0
    assert set(ref.params) == {"r_theta0", "r_thetaF", "r_tf"}
    y1 = ref.outfcn(1.2, np.zeros(0), np.zeros(0), ref.params).copy()
    y2 = ref.outfcn(1.2, np.zeros(0), np.zeros(0), ref.params)
    np.testing.assert_array_equal(y1, y2)
    np.testing.assert_allclose(y1, np.concatenate(trajectory(1.2)), rtol=1e-15)
    T = np.linspace(-0.5, 4, 46)
    r = ct.input_output_response(ref, T, params={"r_thetaF": np.array([1.0, 0.5])})
    for j, name in enumerate(("theta_d", "dtheta_d", "ddtheta_d")):
        want = trajectory(T, 0.0, [1.0, 0.5])[j]
        for i in range(2):
            np.testing.assert_allclose(r.outputs[f"{name}[{i}]"], want[i], rtol=1e-13, atol=1e-15)


def test_disturbance_reproducible_by_seed_and_zero_at_sigma_zero():
    T = np.arange(0, 2, 1e-3)
    d = lambda sigma, seed: disturbance(T, sigma, seed=seed, scaling="torque")  # noqa: E731
    np.testing.assert_array_equal(d(6.0, 3), d(6.0, 3))
    assert not np.array_equal(d(6.0, 3), d(6.0, 4))
    assert np.all(d(0.0, 3) == 0)


def test_disturbance_defaults_to_the_papers_acceleration_axis():
    """The trap of issue 12: the default is the paper's axis (as on the command line), so one unspoken word
    no longer makes a 10x (joint 0) to 3400x (joint 1) difference."""
    import warnings

    T = np.arange(0, 1, 1e-3)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        acc = disturbance(T, 6.0, seed=1)
    np.testing.assert_array_equal(acc, disturbance(T, 6.0, seed=1, scaling="acceleration"))
    d = disturbance(T, 6.0, seed=1, scaling="torque")
    assert 9 < np.std(d[0]) / np.std(acc[0]) < 11 and np.std(d[1]) / np.std(acc[1]) > 1000


def test_disturbance_is_held_per_Tw_and_has_std_sigma():
    T = np.arange(0, 20, 1e-3)
    sigma, Tw = 2.0, 0.01
    d = disturbance(T, sigma, seed=0, Tw=Tw, scaling="torque")
    carrier = np.sin(2 * np.pi * T)
    ok = np.abs(carrier) > 0.1
    w = d[:, ok] / carrier[ok]
    k = np.floor(T[ok] / Tw + 1e-9).astype(int)
    for j in range(2):                       # w constant inside each hold interval
        starts = np.r_[0, np.flatnonzero(np.diff(k)) + 1]
        np.testing.assert_allclose(w[j], np.repeat(w[j, starts], np.diff(np.r_[starts, k.size])), rtol=1e-12)
    # 2000 independent draws per joint: std estimate within 3 standard errors (sigma/sqrt(2N))
    n = int(20 / Tw)
    per_interval = w[:, np.r_[0, np.flatnonzero(np.diff(k)) + 1]]
    assert np.std(per_interval) == pytest.approx(sigma, abs=3 * sigma / np.sqrt(2 * 2 * n))


@pytest.mark.parametrize("move", [dict(), dict(theta0=0.1, thetaF=-0.3, tf=2.5),
                                  dict(theta0=[0.0, 0.1, 0.2], thetaF=[0.2, -0.3, 0.0], tf=[2.0, 3.5, 1.0], n_links=3)])
def test_block_trajectory_and_shaper_share_the_one_eq41_profile(move):
    """The block, `trajectory` and the input shapers evaluate `profile`: equal bit for bit, hold included."""
    from flexctl.shaping import Shaper, shaped_trajectory
    from flexctl.signals.reference import profile

    n = move.get("n_links", 2)
    T = np.linspace(-0.5, 4.0, 91)
    r = ct.input_output_response(reference(**move), T)
    pos, vel, acc = trajectory(T, **move)
    np.testing.assert_array_equal(r.outputs, np.vstack([pos, vel, acc]))
    for k in (0, 45, 90):           # one time at a time, as the block calls it
        y = reference(**move).output(T[k], np.zeros(0), np.zeros(0))
        np.testing.assert_array_equal(y, np.concatenate([a[:, k] for a in (pos, vel, acc)]))
    identity = Shaper(np.array([1.0]), np.array([0.0]), "none")
    for a, b in zip(shaped_trajectory(T, identity, **move), (pos, vel, acc)):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-15)
    th0, thF, tf = (np.broadcast_to(np.asarray(move.get(k, d), float), (n,)) for k, d in
                    (("theta0", 0.0), ("thetaF", 0.5), ("tf", 3.0)))
    np.testing.assert_array_equal(profile(T, th0, thF, tf)[0], pos)


def test_disturbance_gain_is_the_arms_reduced_inertia():
    """One Schur decoupling: the acceleration scaling is `FlexibleArm.reduced_inertia` itself."""
    from flexctl import ArmParameters, FlexibleArm

    for p, th in ((ArmParameters(), 0.0), (ArmParameters(n_links=3), 0.2)):
        q = np.zeros(FlexibleArm(p).n_q)
        q[:p.n_links] = th
        np.testing.assert_array_equal(disturbance_gain("acceleration", p, th), FlexibleArm(p).reduced_inertia(q))


def test_acceleration_scaling_uses_reduced_inertia():
    G = disturbance_gain("acceleration")
    assert np.allclose(G, G.T) and np.all(np.linalg.eigvalsh(G) > 0)
    # joint 2's instantaneous inertia is tiny next to its rigid block (0.134 kg m^2)
    assert 1e-4 < G[1, 1] < 1e-3 and 0.05 < G[0, 0] < 0.2
    T = np.arange(0, 1, 1e-3)
    np.testing.assert_allclose(disturbance(T, 6.0, seed=1, scaling="acceleration"),
                               G @ disturbance(T, 6.0, seed=1, scaling="torque"), rtol=1e-12)


@pytest.mark.parametrize("kwargs, field", [
    (dict(tf=0.0), "tf"), (dict(tf=-1.0), "tf"), (dict(tf=[3.0, 0.0]), "tf"),
    (dict(theta0=[0.0, 0.0, 0.0]), "theta0"), (dict(thetaF=np.nan), "thetaF"),
])
def test_trajectory_bad_input_names_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        trajectory(1.0, **kwargs)
    with pytest.raises(ValueError, match=field):
        reference(**kwargs)


@pytest.mark.parametrize("kwargs, field", [
    (dict(sigma=-1.0), "sigma"), (dict(sigma=np.nan), "sigma"), (dict(Tw=0.0), "Tw"),
    (dict(Tw=-1e-3), "Tw"), (dict(scaling="joules"), "scaling"), (dict(gain=np.eye(3)), "gain"),
])
def test_disturbance_bad_input_names_field(kwargs, field):
    args = {"T": np.arange(0, 1, 1e-3), "sigma": 1.0, "scaling": "torque", **kwargs}
    with pytest.raises(ValueError, match=field):
        disturbance(**args)
