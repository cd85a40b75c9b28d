"""Tests of the closed-loop metrics on signals whose answers are known."""

import math

import numpy as np
import pytest

import flexctl

from flexctl.loops import LoopResult
from flexctl.metrics import (Trajectory, compute_metrics, overshoot, precision, reference_rise_time,
                             rise_time, settling_time, total_variation, vibration_settling_time)
from flexctl.reference import trajectory

T = np.arange(0, 10, 1e-3)


def _traj(theta=None, tip=None, tau=None, status="ok"):
    pos, vel, _ = trajectory(T)
    z = np.zeros((T.size, 2))
    return Trajectory(T, pos.T if theta is None else theta, vel.T, pos.T, vel.T,
                      z if tip is None else tip, z if tau is None else tau, status)


def test_second_order_step_response_metrics():
    # unit step of a second-order system, zeta = 0.5: overshoot exp(-pi zeta/sqrt(1-zeta^2)) = 16.3 %
    zeta, wn = 0.5, 4.0
    wd = wn * math.sqrt(1 - zeta**2)
    y = 1 - np.exp(-zeta * wn * T) * (np.cos(wd * T) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * T))
    expected = 100 * math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2))
    assert overshoot(y, 0.0, 1.0) == pytest.approx(expected, rel=1e-4)
    # 2 % settling: the error envelope exp(-zeta wn t)/sqrt(1 - zeta^2) reaches 0.02
    # at t = -ln(0.02 sqrt(1 - zeta^2))/(zeta wn) = 2.03 s; the error itself earlier
    envelope = -math.log(0.02 * math.sqrt(1 - zeta**2)) / (zeta * wn)
    assert envelope - 0.5 < settling_time(T, y, 1.0, 0.02) <= envelope
    assert 0.2 < rise_time(T, y, 0.0, 1.0) < 0.5          # 10-90 % ~ 1.6/wn for zeta = 0.5


def test_reference_rise_time_and_perfect_tracking():
    assert reference_rise_time(3.0) == pytest.approx(1.45, abs=0.01)
    m = compute_metrics(_traj())
    assert m.status == "ok" and m.precision == 0.0 and m.rms_position_error == 0.0
    assert m.rise_time[0] == pytest.approx(reference_rise_time(3.0), abs=2e-3)
    assert m.overshoot == (0.0, 0.0)


def test_precision_is_max_error_after_tf_plus_one():
    pos = trajectory(T)[0].T.copy()
    pos[T < 3.9, 0] += 0.1                    # errors before tf + 1 s do not count
    pos[T > 7.0, 1] += 2e-4
    m = compute_metrics(_traj(theta=pos), tf=3.0)
    assert m.precision == pytest.approx(2e-4, rel=1e-9)
    assert precision(T, np.ones((T.size, 2)), 9.0) == 1.0


def test_tip_vibration_and_torque_metrics():
    tip = np.zeros((T.size, 2))
    tip[:, 0] = 0.05 * np.exp(-0.5 * T) * np.sin(2 * np.pi * T)   # decays below 10 % after ln(10)/0.5
    tip[:, 1] = 0.01 * np.sin(2 * np.pi * T)                        # never decays
    tau = np.zeros((T.size, 2))
    tau[::2, 1] = 1.0                                               # chattering +-1 N m
    m = compute_metrics(_traj(tip=tip, tau=tau))
    assert m.peak_tip_deflection[0] == pytest.approx(0.05 * np.max(np.exp(-0.5 * T) * np.sin(2 * np.pi * T)))
    assert m.vibration_settling_time[0] == pytest.approx(math.log(10) / 0.5, abs=0.3)
    assert m.vibration_settling_time[1] == math.inf
    assert m.peak_torque == (0.0, 1.0)
    assert m.chattering_index == (0.0, float(T.size - 1))
    assert vibration_settling_time(T, np.zeros(T.size)) == 0.0
    assert total_variation(np.array([[0.0], [2.0], [1.0]])).tolist() == [3.0]


def test_diverged_runs_are_flagged_with_nan_metrics():
    m = compute_metrics(_traj(status="diverged"))
    assert m.diverged and math.isnan(m.precision) and math.isnan(m.peak_torque[0])
    bad = trajectory(T)[0].T.copy()
    bad[-1, 0] = np.nan
    assert compute_metrics(_traj(theta=bad)).status == "diverged"
    tr = Trajectory.from_response(LoopResult("diverged", None, "ModelValidityError"), T)
    assert compute_metrics(tr).status == "diverged"
    assert "precision" in compute_metrics(_traj()).as_dict()


@pytest.mark.parametrize("kwargs, field", [
    (dict(tf=0.0), "tf"), (dict(tf=np.nan), "tf"), (dict(thetaF=0.0), "theta0"),
])
def test_bad_input_names_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        compute_metrics(_traj(), **kwargs)


def test_wrong_shape_names_the_signal():
    tr = _traj()
    bad = Trajectory(tr.t, tr.theta[:, :1], tr.dtheta, tr.theta_d, tr.dtheta_d, tr.tip_deflection, tr.tau)
    with pytest.raises(ValueError, match="theta"):
        compute_metrics(bad)
    with pytest.raises(ValueError, match="y0"):
        rise_time(T, T, 1.0, 1.0)


def test_rise_lag_is_the_delay_behind_the_reference():
    from flexctl.metrics import rise_lag

    t = np.linspace(0, 5, 5001)
    ref = trajectory(t)[0][0]
    late = np.interp(t - 0.2, t, ref)
    assert rise_lag(t, late, ref, 0.0, 0.5) == pytest.approx(0.2, abs=2e-3)
    assert np.isnan(rise_lag(t, 0.5 * late, ref, 0.0, 0.5))      # never reaches 90 %


def test_per_joint_metrics_are_named_like_the_signals():
    d = compute_metrics(_traj()).as_dict()
    assert {"chattering_index[0]", "chattering_index[1]", "rise_lag[1]", "peak_torque[0]"} <= set(d)
    assert not any(k.endswith("_0") for k in d)


# ------------------------------------------------------------------ n joints
def test_metrics_of_a_three_joint_run_are_per_joint():
    from flexctl.metrics import overshoot, rise_time
    from flexctl.loops import joint_trajectory

    t = np.arange(0, 5, 1e-3)
    th0, thF = np.array([0.0, 0.1, -0.2]), np.array([0.5, 0.3, 0.1])
    pos, vel, _ = joint_trajectory(t, th0, thF, 3.0, n=3)
    lag = np.interp(t - 0.05, t, pos[2])                   # joint 2 lags its reference by 50 ms
    theta = np.column_stack([pos[0], pos[1] * 1.0, lag])
    w = np.zeros((t.size, 3))
    w[:, 1] = 1e-3 * np.sin(3 * t)
    tau = np.column_stack([np.clip(2 * np.sin(t), -1, 1), 0.5 * np.sin(t), np.clip(-3 * np.sin(t), -2.5, 2.5)])
    m = compute_metrics(Trajectory(t, theta, vel.T, pos.T, vel.T, w, tau, tau_max=[1.0, 1.0, 2.5]), th0, thF, 3.0)
    assert m.status == "ok" and len(m.rise_time) == len(m.saturation_fraction) == 3
    for i in range(3):
        assert m.rise_time[i] == rise_time(t, theta[:, i], th0[i], thF[i])
        assert m.overshoot[i] == overshoot(theta[:, i], th0[i], thF[i])
    np.testing.assert_allclose(m.peak_torque, (1.0, 0.5, 2.5), rtol=1e-6)
    assert m.peak_tip_deflection[0] == 0 and m.peak_tip_deflection[1] > 9.9e-4
    assert m.saturation_fraction[0] > 0.3 and m.saturation_fraction[1] == 0 and m.saturation_fraction[2] > 0.3
    assert m.rise_lag[0] == 0 and m.rise_lag[2] > 0.04
    assert "rise_time[2]" in m.as_dict()
    nan = compute_metrics(Trajectory(t, theta * np.nan, vel.T, pos.T, vel.T, w, tau, "diverged"), th0, thF)
    assert nan.status == "diverged" and len(nan.peak_torque) == 3
    with pytest.raises(ValueError, match=r"thetaF must be a scalar or have shape \(3,\)"):
        compute_metrics(Trajectory(t, theta, vel.T, pos.T, vel.T, w, tau), th0, [0.5, 0.3])


def test_tip_path_of_a_three_link_exact_arm_is_the_last_link_tip(rng):
    from flexctl.metrics import rigid_tip_path, tip_metrics, tip_path

    p = flexctl.ArmParameters.uniform(3, model="exact").replace(l2=0.3)
    arm = flexctl.FlexibleArm(p)
    theta = rng.uniform(-2, 2, (5, 3))
    delta = rng.normal(scale=0.01, size=(5, 6))
    xy = tip_path(p, theta, delta)
    for k in range(5):
        np.testing.assert_allclose(xy[k], arm.link_tips(np.r_[theta[k], delta[k]])[2], atol=1e-15)
    straight = rigid_tip_path(p, np.zeros((1, 3)))
    np.testing.assert_allclose(straight, [[1.3, 0.0]], atol=1e-15)
    t = np.arange(0, 9, 1e-2)
    tm = tip_metrics(t, np.zeros((t.size, 3)), np.zeros((t.size, 6)), np.zeros((t.size, 3)), arm=p)
    assert tm.residual_vibration == (0.0, 0.0, 0.0) and tm.path_error_max == 0.0


def test_tip_path_of_a_first_order_arm_with_per_link_mode_counts(rng):
    """The first-order tip path reads link 0's modal slice, whatever the links' mode counts."""
    from flexctl import ArmParameters, FlexibleArm
    from flexctl.metrics import tip_path

    arm = FlexibleArm(ArmParameters(n_modes=(2, 3)))
    q = 0.01 * rng.normal(size=(4, arm.n_q))
    np.testing.assert_allclose(tip_path(arm, q[:, :2], q[:, 2:]), [arm.tip_position(x) for x in q], atol=1e-15)


@pytest.mark.parametrize("params", [dict(model="first_order"), dict(), dict(n_links=3, model="exact")])
def test_tip_path_and_tip_metrics_are_the_arms_one_tip_kinematics(rng, params):
    """`tip_path` is `FlexibleArm.tip_position` on the batch, and the metrics' deflections its `tip_deflections`,
    bit for bit; the batch agrees with one state at a time (a straight arm reaches the summed link lengths)."""
    from flexctl import ArmParameters, FlexibleArm
    from flexctl.metrics import tip_path

    arm = FlexibleArm(ArmParameters(**params))
    q = 0.01 * rng.normal(size=(6, arm.n_q))
    q[:, :arm.n_links] = rng.uniform(-2, 2, (6, arm.n_links))
    np.testing.assert_array_equal(tip_path(arm, q[:, :arm.n_links], q[:, arm.n_links:]), arm.tip_position(q))
    np.testing.assert_allclose(arm.tip_position(q), [arm.tip_position(x) for x in q], rtol=0, atol=1e-15)
    np.testing.assert_allclose(arm.tip_position(np.zeros(arm.n_q)), [arm.lengths.sum(), 0.0], atol=1e-15)
