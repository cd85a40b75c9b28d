"""Input shapers and the shaped reference (flexctl.shaping).

Shapers are checked against their published closed forms (Singer & Seering
1990; Singhose, Seering & Singer 1994; Singhose et al. 1997 for the damped EI
curve fit) and as physics: an undamped oscillator driven by a shaped move is
integrated exactly (``scipy.signal.lsim`` is exact for a piecewise-linear
input, and the sampled move is smooth at 1 ms), so its residual vibration
after the move is the shaper's residual to rounding.
"""

import math

import numpy as np
import control as ct
import pytest
import scipy.optimize as so
import scipy.signal as ss

import flexctl
from flexctl.controllers import super_twisting
from flexctl.loops import closed_loop, simulate
from flexctl.modal import modal_analysis
from flexctl.shaping import (Shaper, convolve, ei, modal_shaper, plot_sensitivity, residual_vibration,
                             shaped_reference, shaped_trajectory, simulate_shaped, zv, zvd)

W = 2 * math.pi                       # a 1 Hz mode [rad/s]


@pytest.mark.parametrize("zeta", [0.0, 0.01, 0.1, 0.3])
@pytest.mark.parametrize("omega", [0.5, 2.75, 40.0])
def test_amplitudes_sum_to_one(omega, zeta):
    for s in (zv(omega, zeta), zvd(omega, zeta), ei(omega, zeta), zv(omega, zeta) * zvd(3 * omega, zeta)):
        assert abs(s.amplitudes.sum() - 1.0) < 1e-14
        assert np.all(s.amplitudes > 0) and s.times[0] == 0 and np.all(np.diff(s.times) > 0)


def test_published_amplitudes_and_times():
    # zeta = 0.1, omega = 2 rad/s: K = exp(-0.1 pi / sqrt(0.99)) = 0.729248, omega_d = 1.989975 rad/s
    K, Td2 = 0.7292477, math.pi / (2 * math.sqrt(0.99))
    s = zv(2.0, 0.1)
    np.testing.assert_allclose(s.amplitudes, [1 / (1 + K), K / (1 + K)], rtol=1e-6)
    np.testing.assert_allclose(s.times, [0.0, Td2], rtol=1e-12)
    s = zvd(2.0, 0.1)
    np.testing.assert_allclose(s.amplitudes, np.array([1, 2 * K, K * K]) / (1 + K) ** 2, rtol=1e-6)
    np.testing.assert_allclose(s.times, [0.0, Td2, 2 * Td2], rtol=1e-12)
    # undamped: ZV [1/2, 1/2] at [0, T/2]; ZVD [1/4, 1/2, 1/4] at [0, T/2, T]; EI [(1+V)/4, (1-V)/2, (1+V)/4]
    assert zv(W).amplitudes.tolist() == [0.5, 0.5] and zv(W).times.tolist() == [0.0, 0.5]
    assert zvd(W).amplitudes.tolist() == [0.25, 0.5, 0.25] and zvd(W).times.tolist() == [0.0, 0.5, 1.0]
    V = 0.05
    np.testing.assert_allclose(ei(W, 0.0, V).amplitudes, [(1 + V) / 4, (1 - V) / 2, (1 + V) / 4], rtol=1e-15)
    np.testing.assert_allclose(ei(W, 0.0, V).times, [0.0, 0.5, 1.0], rtol=1e-15)


@pytest.mark.parametrize("zeta", [0.01, 0.05, 0.1])
def test_damped_ei_matches_the_published_curve_fit(zeta):
    """Singhose et al. 1997 curve fit of A1 and t2/T (a fit, good to ~1e-3 for small zeta)."""
    V = 0.05
    a1 = 0.24968 + 0.24961 * V + 0.80008 * zeta + 1.23328 * V * zeta + 0.49599 * zeta**2 + 3.17316 * V * zeta**2
    t2 = 0.49999 + 0.46159 * V * zeta + 4.26169 * V * zeta**2 + 1.75601 * V**3 * zeta + 8.57843 * V**3 * zeta**2
    s = ei(W, zeta, V)                              # T = 1 s
    assert abs(s.amplitudes[0] - a1) < 1e-3
    assert abs(s.times[1] - t2) < 1e-3
    # its defining property: V at the design frequency, a hump there, zeros on either side
    assert abs(residual_vibration(s, W, zeta) - V) < 1e-10
    r = np.linspace(0.7, 1.3, 601)
    res = residual_vibration(s, r * W, zeta)
    assert res[300] == pytest.approx(res[250:351].max(), abs=1e-9)
    for lo, hi in ((0.7, 0.99), (1.01, 1.3)):          # a zero on each side of the hump
        zero = so.minimize_scalar(lambda x: float(residual_vibration(s, x * W, zeta)), bounds=(lo, hi),
                                  method="bounded", options={"xatol": 1e-10})
        assert zero.fun < 1e-7


def _oscillator_residual(shaper, omega, zeta=0.0, tf=1.3):
    """Residual amplitude of x'' + 2 zeta w x' + w^2 x = w^2 u after the shaped move u (0 -> 1 in tf)."""
    T = np.arange(0, tf + shaper.duration + 6.0, 1e-3)
    u = shaped_trajectory(T, shaper, 0.0, 1.0, tf)[0][0]
    _, y, _ = ss.lsim(ss.lti([omega**2], [1, 2 * zeta * omega, omega**2]), u, T)
    return np.abs(y[T > tf + shaper.duration + 0.1] - 1).max()


def test_zv_and_zvd_leave_no_residual_on_an_undamped_oscillator():
    unshaped = _oscillator_residual(Shaper([1.0], [0.0]), W)
    assert unshaped > 0.2                               # the move alone rings (0.287)
    for s in (zv(W), zvd(W)):
        assert _oscillator_residual(s, W) < 1e-12 * 1e3 * unshaped     # 1e-9 relative: exact to rounding


def test_zvd_is_less_sensitive_than_zv():
    for ratio in (0.9, 1.1):
        assert residual_vibration(zvd(W), ratio * W) < residual_vibration(zv(W), ratio * W)
        # and on the oscillator, whose residual is V times the unshaped one
        assert _oscillator_residual(zvd(W), ratio * W) < _oscillator_residual(zv(W), ratio * W)
    # the textbook numbers at +10 %: ZV |cos(0.55 pi)| = 0.156, ZVD cos^2(0.55 pi) = 0.0245
    assert residual_vibration(zv(W), 1.1 * W) == pytest.approx(abs(math.cos(0.55 * math.pi)), rel=1e-12)
    assert residual_vibration(zvd(W), 1.1 * W) == pytest.approx(math.cos(0.55 * math.pi) ** 2, rel=1e-12)


def test_convolution_cancels_both_modes():
    s = convolve(zv(W), zv(3.3 * W))
    assert s.duration == pytest.approx(0.5 + 0.5 / 3.3)
    assert residual_vibration(s, W) < 1e-15 and residual_vibration(s, 3.3 * W) < 1e-15


def test_modal_shaper_uses_the_locked_joint_modes_and_their_schedule():
    res0, res5 = modal_analysis(theta2=0.0, joints="locked"), modal_analysis(theta2=0.5, joints="locked")
    s = modal_shaper("ZV", theta2=0.0)
    assert s.duration == pytest.approx(0.5 / (res0.frequencies_hz[0] * math.sqrt(1 - res0.damping_ratios[0] ** 2)))
    f_move = 0.5 / modal_shaper("ZV", theta2="move").duration
    f0, f5 = (0.5 / modal_shaper("ZV", theta2=t).duration for t in (0.0, 0.5))
    assert f0 < f_move < f5                              # 0.438 .. 0.4425 Hz over the move
    assert modal_shaper("ZVD", modes=(0, 1)).times.size == 9
    assert len(modal_shaper("ZV", theta2=[0.0, 0.5]).times) == 2


def test_shaped_reference_reaches_the_same_final_angle():
    s = modal_shaper("ZVD", modes=(0, 1))
    ref = shaped_reference(s, theta0=[0.1, -0.2], thetaF=[0.6, 0.3], tf=3.0)
    t_end = 3.0 + s.duration
    r = ct.input_output_response(ref, np.array([0.0, t_end - 0.5, t_end, t_end + 2.0]))
    assert r.outputs["theta_d[0]"][0] == 0.1 and r.outputs["theta_d[1]"][0] == -0.2
    assert r.outputs["theta_d[0]"][-1] == pytest.approx(0.6, abs=1e-15)
    assert r.outputs["theta_d[1]"][-1] == pytest.approx(0.3, abs=1e-15)
    for name in ("dtheta_d[0]", "dtheta_d[1]", "ddtheta_d[0]", "ddtheta_d[1]"):
        assert r.outputs[name][-1] == 0.0
    assert ref.output_labels == flexctl.reference.reference().output_labels


def test_shaped_trajectory_derivatives_are_consistent():
    s = modal_shaper("EI", modes=(0, 1))
    t = np.linspace(0.05, 5.0, 2001)
    h = 1e-6
    pos_p, vel_p, _ = shaped_trajectory(t + h, s)
    pos_m, vel_m, _ = shaped_trajectory(t - h, s)
    _, vel, acc = shaped_trajectory(t, s)
    # central differences: error h^2/6 |jerk'| < 1e-12, rounding 1e-16/h = 1e-10
    np.testing.assert_allclose((pos_p - pos_m) / (2 * h), vel, atol=1e-8)
    np.testing.assert_allclose((vel_p - vel_m) / (2 * h), acc, atol=1e-7)


@pytest.mark.needs_cc
def test_engine_with_shaped_reference_equals_the_python_block_loop():
    """python-control interconnect (0.3 s) and the batched Python law (10 s) against the engine."""
    s = modal_shaper("ZV", modes=(0, 1))
    c = super_twisting(dt=1e-3)
    T = np.arange(0, 0.3, 1e-3)
    loop = simulate(closed_loop(c, reference=shaped_reference(s)), T)
    eng = simulate_shaped(c, s, T, np.zeros((2, T.size)))
    for i in range(2):
        np.testing.assert_allclose(eng.theta[0, :, i], loop.signal(f"theta[{i}]"), rtol=0, atol=1e-12)
        np.testing.assert_allclose(eng.theta_d[:, i], loop.signal(f"theta_d[{i}]"), rtol=0, atol=1e-15)
    T10 = np.arange(0, 10, 1e-3)
    d = flexctl.disturbance(T10, 6.0, seed=1, scaling="acceleration")
    a = simulate_shaped(c, s, T10, d)
    b = simulate_shaped(c, s, T10, d, backend="python")
    np.testing.assert_allclose(a.theta, b.theta, rtol=0, atol=1e-12)
    np.testing.assert_allclose(a.tip_deflection, b.tip_deflection, rtol=0, atol=1e-12)


def test_shaping_removes_the_arms_residual_vibration():
    """Nominal arm, STA: unshaped 67 mm on link 0 in [tf+1, tf+5]; ZV (two modes) < 1 mm."""
    T = np.arange(0, 11, 1e-3)
    s = modal_shaper("ZV", modes=(0, 1))
    plain = flexctl.simulate_batch(super_twisting(), T, np.zeros((2, T.size)))
    shaped = simulate_shaped(super_twisting(), s, T, np.zeros((2, T.size)))
    win = lambda t_end: (T >= t_end + 1) & (T <= t_end + 5)  # noqa: E731
    assert np.abs(plain.tip_deflection[0][win(3.0)][:, 0]).max() > 0.05
    assert np.abs(shaped.tip_deflection[0][win(3.0 + s.duration)]).max() < 1e-3


def test_bad_arguments_name_the_field():
    with pytest.raises(ValueError, match="omega"):
        zv(-1.0)
    with pytest.raises(ValueError, match="zeta"):
        zvd(1.0, 1.0)
    with pytest.raises(ValueError, match="V must"):
        ei(1.0, 0.0, V=1.5)
    with pytest.raises(ValueError, match="kind"):
        modal_shaper("ZVDD")
    with pytest.raises(ValueError, match="modes"):
        modal_shaper("ZV", modes=(7,))
    with pytest.raises(ValueError, match="theta2"):
        modal_shaper("ZV", theta2="end")
    with pytest.raises(ValueError, match="sum to 1"):
        Shaper([0.5, 0.4], [0.0, 1.0])
    with pytest.raises(ValueError, match="shaper"):
        shaped_reference("ZV")


def test_sensitivity_plot_has_one_curve_per_shaper():
    sh = {"ZV": zv(2.75, 0.01), "ZVD": zvd(2.75, 0.01), "EI": ei(2.75, 0.01)}
    fig = plot_sensitivity(sh, 2.75, 0.01)
    ax = fig.axes[0]
    assert len(ax.lines) == 4 and "omega" in ax.get_xlabel() and "[%]" in ax.get_ylabel()
    x, y = ax.lines[0].get_data()
    assert y[np.argmin(abs(x - 1.0))] < 1e-6                 # ZV: zero at the design frequency


def test_shaped_reference_keeps_its_shaper_through_copies():
    import copy

    from flexctl.shaping import shaped_reference

    s = modal_shaper("ZV")
    ref = shaped_reference(s)
    for twin in (copy.copy(ref), copy.deepcopy(ref), ref.copy(name="ref2")):
        assert (twin.shaper.label, twin.shaper.duration) == (s.label, s.duration)
        np.testing.assert_array_equal(twin.output(2.0, [], []), ref.output(2.0, [], []))
