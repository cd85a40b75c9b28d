"""Modal analysis: reference frequencies, Rayleigh-Ritz convergence, beam limits, linearization."""

import numpy as np
import pytest
import control as ct

from flexctl import ArmParameters, FlexibleArm, arm_plant, linearize_arm, modal_analysis
from flexctl.modal import antiresonances_hz, arm_from_block, frequency_map, linear_matrices, resonances_hz

UNDAMPED = ArmParameters(zeta1=0.0, zeta2=0.0)


@pytest.mark.parametrize("theta2,joints,expected,decimals", [
    (0.0, "free", [1.4199, 2.6474, 16.119, 29.29], [4, 4, 3, 2]),
    (0.0, "free", [1.4199, 2.6474, 16.1187, 29.2922], [4, 4, 4, 4]),
    (np.pi / 2, "free", [1.4210, 2.5128, 15.9501, 29.2603], [4, 4, 4, 4]),
    (0.0, "locked", [0.4381, 1.9728, 2.6689, 16.119], [4, 4, 4, 3]),
    (np.pi / 2, "locked", [0.4780, 1.6914, 2.6779, 15.9503], [4, 4, 4, 4]),
])
def test_reference_frequencies(theta2, joints, expected, decimals):
    f = modal_analysis(UNDAMPED, theta2, joints).frequencies_hz
    for value, ref, d in zip(f, expected, decimals):
        assert round(value, d) == pytest.approx(ref, abs=1e-12)


def _locked_subsystem(arm, theta2, coords):
    M, _, K = linear_matrices(arm, theta2)
    idx = np.ix_(coords, coords)
    lam = np.linalg.eigvals(np.linalg.solve(M[idx], K[idx]))
    return np.sort(np.sqrt(lam.real)) / (2 * np.pi)


@pytest.mark.parametrize("theta2", [0.0, 1.0, np.pi / 2, 2.5, np.pi])
def test_link2_alone_is_the_clamped_mass_beam(theta2):
    """Joints and link 1 locked: link 2 is a clamped beam with the payload: 2.1783, 15.9145 Hz at any theta2."""
    arm = FlexibleArm(UNDAMPED)
    np.testing.assert_allclose(_locked_subsystem(arm, theta2, [4, 5]), arm.link2.frequency_hz, rtol=1e-12)
    np.testing.assert_allclose(arm.link2.frequency_hz, [2.1783, 15.9145], atol=5e-5)


def test_link1_alone_recovers_clamped_mass_at_right_angle():
    """Link 1's nominal tip load is exact only where the elbow coupling md cos(theta2) vanishes."""
    arm = FlexibleArm(UNDAMPED)
    np.testing.assert_allclose(_locked_subsystem(arm, np.pi / 2, [2, 3]), arm.link1.frequency_hz, rtol=1e-12)
    np.testing.assert_allclose(_locked_subsystem(arm, 0.0, [2, 3]), [0.4410, 1.9859], atol=5e-5)
    np.testing.assert_allclose(_locked_subsystem(arm, np.pi, [2, 3]), [0.5308, 1.6541], atol=5e-5)


@pytest.mark.parametrize("joints", ["free", "locked"])
@pytest.mark.parametrize("theta2", [0.0, 1.2])
def test_rayleigh_ritz_convergence(joints, theta2):
    """More assumed modes: every frequency decreases monotonically and converges."""
    freqs = [modal_analysis(ArmParameters(zeta1=0, zeta2=0, n_modes=n), theta2, joints).frequencies_hz
             for n in (1, 2, 3, 4)]
    for coarse, fine in zip(freqs, freqs[1:]):
        k = len(coarse)
        assert np.all(fine[:k] <= coarse * (1 + 1e-12)), (coarse, fine[:k])
    # the lowest two modes have converged to < 0.1 %, with shrinking corrections
    change_23 = np.abs(freqs[2][:2] - freqs[1][:2]) / freqs[2][:2]
    change_34 = np.abs(freqs[3][:2] - freqs[2][:2]) / freqs[3][:2]
    assert np.all(change_34 <= change_23 + 1e-15) and np.all(change_34 < 1e-3)


def test_modes_are_mass_orthogonal_and_normalized():
    res = modal_analysis(theta2=0.3, joints="free")
    M, _, K = linear_matrices(res.arm, 0.3)
    G = res.shapes @ M @ res.shapes.T
    np.testing.assert_allclose(G - np.diag(np.diag(G)), 0, atol=1e-10 * np.abs(G).max())
    rayleigh = np.diag(res.shapes @ K @ res.shapes.T) / np.diag(G)
    np.testing.assert_allclose(np.sqrt(rayleigh) / (2 * np.pi), res.frequencies_hz, rtol=1e-10)
    assert np.abs(res.shapes @ res.arm._tip_phi.T).max(axis=1) == pytest.approx(np.ones(4))


def test_damping_ratios():
    assert np.abs(modal_analysis(UNDAMPED, 0.0).damping_ratios).max() < 1e-8
    locked = modal_analysis(ArmParameters(zeta1=0.02, zeta2=0.02), np.pi / 2, "locked")
    # link 2's own modes keep exactly their modal damping when decoupled; all stay near 2 %
    assert np.all((locked.damping_ratios > 0.005) & (locked.damping_ratios < 0.05))


def test_collocated_poles_and_zeros_interlace():
    """tau1 -> theta1 is collocated: anti-resonances and resonances alternate (passivity)."""
    lin = linearize_arm(arm_plant(), theta2=0.0)
    poles, zeros = resonances_hz(lin), antiresonances_hz(lin, "theta[0]", "tau[0]")
    assert len(poles) == len(zeros) == 4
    assert np.all(zeros < poles) and np.all(poles[:-1] < zeros[1:])


def test_linearize_arm_matches_ct_linearize_at_straight_arm():
    plant = arm_plant()
    exact = linearize_arm(plant, theta2=0.0)
    fd = ct.linearize(plant, np.zeros(12), np.zeros(4), copy_names=True)
    assert exact.state_labels == fd.state_labels and exact.output_labels == fd.output_labels
    np.testing.assert_allclose(fd.A, exact.A, atol=1e-9 * np.abs(exact.A).max())
    np.testing.assert_allclose(fd.B, exact.B, atol=1e-9 * np.abs(exact.B).max())
    np.testing.assert_allclose(fd.C, exact.C, atol=1e-6)
    np.testing.assert_array_equal(exact.D, 0)


def test_forward_difference_error_away_from_straight_arm_is_order_eps():
    """ct.linearize's one-sided error at theta2 != 0 scales with eps; linearize_arm has none."""
    plant = arm_plant()
    x0 = np.zeros(12)
    x0[1] = 0.8
    exact = linearize_arm(plant, theta2=0.8)
    err = [np.abs(ct.linearize(plant, x0, np.zeros(4), eps=eps).A - exact.A).max() for eps in (1e-6, 1e-8)]
    assert err[0] / err[1] == pytest.approx(100, rel=0.05)
    assert err[1] < 1e-3


def test_frequency_map_is_symmetric_in_theta2():
    th, f = frequency_map(UNDAMPED, np.array([-2.0, -0.5, 0.5, 2.0]))
    np.testing.assert_allclose(f[0], f[3], rtol=1e-10)
    np.testing.assert_allclose(f[1], f[2], rtol=1e-10)


def test_deflected_shapes_and_plot():
    res = modal_analysis(theta2=0.5)
    l1, l2 = res.deflected_shape(0, amplitude=0.1)
    assert l1.shape == (41, 2) and l2.shape == (41, 2)
    np.testing.assert_allclose(l1[0], 0, atol=1e-12)       # clamped at the shoulder
    np.testing.assert_allclose(l1[-1], l2[0], atol=1e-12)   # links meet at joint 2
    fig = res.plot()
    assert len(fig.axes) == 4
    with pytest.raises(ValueError, match=r"mode must be in \[0, 3\]"):
        res.deflected_shape(4)


def test_arm_from_block_uses_overrides():
    plant = arm_plant()
    assert arm_from_block(plant, {"arm_mp": 0.3}).params.mp == 0.3
    assert arm_from_block(plant).params == ArmParameters()
    with pytest.raises(ValueError, match="EI2 must be > 0"):
        arm_from_block(plant, {"arm_EI2": 0.0})


def test_bad_arguments():
    with pytest.raises(ValueError, match="joints must be 'free' or 'locked'"):
        modal_analysis(theta2=0.0, joints="clamped")
    with pytest.raises(ValueError, match="theta2 must be finite"):
        modal_analysis(theta2=np.nan)
    with pytest.raises(ValueError, match="theta2 must be a real number"):
        modal_analysis(theta2="zero")
    with pytest.raises(ValueError, match="theta1 must be finite"):
        linearize_arm(arm_plant(), theta1=np.inf)
    with pytest.raises(ValueError, match="arm_plant block"):
        linearize_arm(ct.nlsys(lambda t, x, u, p: -x, states=2, inputs=1, outputs=2))
    with pytest.raises(ValueError, match="no channel"):
        antiresonances_hz(linearize_arm(arm_plant()), "tip[7]", "tau[0]")


def test_modal_analysis_and_linearize_arm_take_the_same_inputs():
    """Issue 12: modal_analysis(plant_block) used to raise while linearize_arm took only the block."""
    from flexctl import ArmParameters, arm_plant, linearize_arm, modal_analysis

    p = ArmParameters(mp=0.2)
    f_block = modal_analysis(arm_plant(p)).frequencies_hz
    np.testing.assert_allclose(f_block, modal_analysis(p).frequencies_hz, rtol=1e-12)
    np.testing.assert_allclose(linearize_arm(p).A, linearize_arm(arm_plant(p)).A, rtol=1e-12)
    assert linearize_arm().name == "arm_linearized"            # no "$": titles are not read as maths
    with pytest.raises(ValueError, match="plant must be an arm_plant block"):
        linearize_arm("arm")


def test_modal_result_repr_is_short_and_the_plot_has_axis_labels():
    import matplotlib.pyplot as plt

    from flexctl import modal_analysis

    res = modal_analysis()
    assert len(repr(res)) < 200 and "frequencies_hz=[1.42" in repr(res)
    fig = res.plot()
    assert fig.axes[-1].get_xlabel() == "$x$ [m]" and all(ax.get_ylabel() == "$y$ [m]" for ax in fig.axes)
    assert fig.axes[0].get_title().startswith("mode 0:")
    plt.close(fig)
