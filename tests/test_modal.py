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
    # The tip's x is quadratic in delta through the foreshortening s = 1/2 delta^T H(l) delta: its slope
    # at rest is 0 (exact.C), ct.linearize's one-sided difference gives 1/2 H_jj eps (measured <= 5.6e-6).
    np.testing.assert_allclose(fd.C, exact.C, atol=2e-5)
    np.testing.assert_array_equal(exact.D, 0)


def test_forward_difference_error_away_from_straight_arm_is_order_eps():
    """ct.linearize's one-sided error at theta2 != 0 scales with eps; linearize_arm has none."""
    plant = arm_plant()
    x0 = np.zeros(12)
    x0[1] = 0.8
    exact = linearize_arm(plant, theta2=0.8)
    err = [np.abs(ct.linearize(plant, x0, np.zeros(4), eps=eps).A - exact.A).max() for eps in (1e-6, 1e-8)]
    assert err[0] / err[1] == pytest.approx(100, rel=0.05)
    assert err[1] < 2e-3          # measured 1.1e-3 (the default model's foreshortening curves h and the tip)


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


# ---------------------------------------------------------------- n links, exact model
def _chain_fem(p: ArmParameters, joints: str, n_el: int = 24) -> np.ndarray:
    """Natural frequencies [Hz] of the straight chain by an Euler-Bernoulli beam FEM.

    Hermite cubic elements for the transverse motion of the whole chain (at rest and
    straight the axial motion is second order). The base is pinned; a free joint is a
    hinge (two slope DOFs, the hub's rotor on the outboard one, which is where the link
    is clamped), a locked joint keeps the slope continuous. Hubs are point masses and
    inertias, the payload a mass and an inertia on the tip. Free joints: the n rigid
    modes (0 Hz) are dropped.
    """
    free = joints == "free"
    ndof, lumped, elements = 0, [], []
    v, th = None, None                         # the base: no transverse motion
    if free:
        th, ndof = 0, 1
        lumped.append((th, p.links[0].hub_inertia))
    for i, link in enumerate(p.links):
        if i > 0:
            lumped.append((v, link.hub_mass))
            if free:
                th, ndof = ndof, ndof + 1
            lumped.append((th, link.hub_inertia))
        for _ in range(n_el):
            elements.append((link, (v, th, ndof, ndof + 1)))
            v, th, ndof = ndof, ndof + 1, ndof + 2
    lumped += [(v, p.mp), (th, p.Jp)]
    K, M = np.zeros((ndof, ndof)), np.zeros((ndof, ndof))
    for link, dofs in elements:
        h = link.length / n_el
        ke = link.EI / h**3 * np.array([[12, 6 * h, -12, 6 * h], [6 * h, 4 * h * h, -6 * h, 2 * h * h],
                                        [-12, -6 * h, 12, -6 * h], [6 * h, 2 * h * h, -6 * h, 4 * h * h]])
        me = link.rho * h / 420 * np.array([[156, 22 * h, 54, -13 * h], [22 * h, 4 * h * h, 13 * h, -3 * h * h],
                                            [54, 13 * h, 156, -22 * h], [-13 * h, -3 * h * h, -22 * h, 4 * h * h]])
        keep = [k for k, d in enumerate(dofs) if d is not None]
        idx = [dofs[k] for k in keep]
        K[np.ix_(idx, idx)] += ke[np.ix_(keep, keep)]
        M[np.ix_(idx, idx)] += me[np.ix_(keep, keep)]
    for d, value in lumped:
        M[d, d] += value
    lam = np.sort(np.linalg.eigvals(np.linalg.solve(M, K)).real)
    return np.sqrt(np.abs(lam[p.n_links if free else 0:])) / (2 * np.pi)


def _uneven(n: int, n_modes: int) -> ArmParameters:
    """A chain of unlike links (lengths, densities, stiffnesses, hubs all differ)."""
    return ArmParameters.uniform(n, model="exact", n_modes=n_modes, mp=0.15, Jp=8e-4).replace(
        l1=0.6, rho2=0.3, EI2=1.5, mh2=0.8, Jh2=0.05, **({"l3": 0.4, "EI3": 0.7, "mh3": 0.5} if n == 3 else {}))


@pytest.mark.parametrize("n", [2, 3])
@pytest.mark.parametrize("joints", ["locked", "free"])
def test_exact_chain_frequencies_match_a_beam_fem(n, joints):
    # With 4 clamped-mass modes per link the assumed-modes chain resolves, against a
    # 24-element-per-link FEM (itself converged to ~1e-7 on these modes):
    # - joints locked: every one of its 4n elastic modes (measured <= 4e-5; the lowest
    #   3n, compared here, <= 1e-5);
    # - joints free: the lowest 2n + 1 (measured <= 9e-5). The next n modes, whose
    #   shapes bend each link like a pinned-free beam, which the clamped modes fit
    #   slowly, are off by ~3e-3 (4 modes per link) and the last n are unresolved (~0.5).
    p = _uneven(n, 4)
    fem = _chain_fem(p, joints)
    model = modal_analysis(p, joints=joints, theta=np.zeros(n)).frequencies_hz
    k = 3 * n if joints == "locked" else 2 * n + 1
    np.testing.assert_allclose(model[:k], fem[:k], rtol=5e-4)
    assert model.size == 4 * n


def test_exact_chain_converges_to_the_fem_as_modes_are_added():
    # Three unlike links, joints free; relative errors measured against the FEM with
    # 1, 2, 3, 4 modes per link: the lowest 3 modes 7e-2, 1.1e-4, 3.8e-6, 4.9e-7; the
    # fifth mode (slow: a pinned-free-like shape) -, 3.3e-1, 1.2e-3, 8.2e-5.
    fem = _chain_fem(_uneven(3, 4), "free")
    freqs = {m: modal_analysis(_uneven(3, m), joints="free").frequencies_hz for m in (1, 2, 3, 4)}
    low = [np.abs(freqs[m][:3] / fem[:3] - 1).max() for m in (1, 2, 3, 4)]
    fifth = [abs(freqs[m][4] / fem[4] - 1) for m in (2, 3, 4)]
    assert low[0] > 100 * low[1] > 1000 * low[2] > 5000 * low[3]
    assert fifth[0] > 100 * fifth[1] > 1000 * fifth[2] and fifth[2] < 5e-4


@pytest.mark.parametrize("theta2,joints,expected", [
    (0.0, "free", [1.4199, 2.6474, 16.1187, 29.2922]),
    (np.pi / 2, "free", [1.4210, 2.5128, 15.9501, 29.2603]),
    (0.0, "locked", [0.4381, 1.9728, 2.6689, 16.119]),
    (np.pi / 2, "locked", [0.4780, 1.6914, 2.6779, 15.9503]),
])
def test_exact_two_link_model_reproduces_the_notes_numbers(theta2, joints, expected):
    # At delta = 0 both kinetic energies give the same B, so the notes' numbers (§2) hold for both.
    f = modal_analysis(ArmParameters(model="exact"), theta2, joints).frequencies_hz
    np.testing.assert_allclose(f, expected, atol=6e-4)


def test_linearize_three_links_matches_ct_linearize_with_its_names():
    p = ArmParameters.uniform(3, model="exact")
    plant = arm_plant(p)
    th = np.array([0.3, 0.0, 0.0])
    exact = linearize_arm(plant, theta=th)
    x0 = np.zeros(plant.nstates)
    x0[:3] = th
    fd = ct.linearize(plant, x0, np.zeros(6), copy_names=True)
    assert exact.state_labels == fd.state_labels and exact.input_labels == fd.input_labels[:6]
    assert exact.output_labels == fd.output_labels and exact.ninputs == 6
    np.testing.assert_allclose(fd.A, exact.A, atol=1e-8 * np.abs(exact.A).max())
    np.testing.assert_allclose(fd.B, exact.B, atol=1e-8 * np.abs(exact.B).max())
    np.testing.assert_allclose(fd.C, exact.C, atol=2e-5)     # the foreshortening's quadratic tip (above)
    free = modal_analysis(p, joints="free").frequencies_hz
    np.testing.assert_allclose(resonances_hz(linearize_arm(ArmParameters.uniform(3, model="exact",
                                                                                 zeta1=0, zeta2=0, zeta3=0))),
                               free, rtol=1e-9)


def test_arm_from_block_and_modal_analysis_of_a_three_link_block():
    p = ArmParameters(n_links=3, n_modes=(2, 3, 1), model="exact")
    plant = arm_plant(p)
    a = arm_from_block(plant, {"arm_EI3": 2.0})
    assert a.n_links == 3 and a.modes_per_link == (2, 3, 1) and a.model == "exact" and a.params.EI3 == 2.0
    np.testing.assert_array_equal(modal_analysis(plant).frequencies_hz, modal_analysis(p).frequencies_hz)
    grid, f = frequency_map(p, [0.0, 0.5], joints="locked")
    assert f.shape == (2, 6)


def test_three_link_mode_shapes_are_drawn_on_the_exact_kinematics():
    p = ArmParameters.uniform(3, model="exact")
    res = modal_analysis(p, joints="locked", theta=[0.0, 0.4, -0.3])
    assert res.theta.tolist() == [0.0, 0.4, -0.3] and res.theta2 == 0.4
    links = res.deflected_shape(0, amplitude=0.0)
    assert len(links) == 3
    q = np.r_[0.0, 0.4, -0.3, np.zeros(6)]
    np.testing.assert_allclose([pts[-1] for pts in links], FlexibleArm(p).link_tips(q), atol=1e-12)
    fig = res.plot()
    assert len(fig.axes) == 6


def test_bad_joint_angles_name_the_argument():
    p = ArmParameters.uniform(3, model="exact")
    with pytest.raises(ValueError, match="theta must be 3 finite joint angles"):
        modal_analysis(p, theta=[0.0, 1.0])
    with pytest.raises(ValueError, match="theta must be 3"):
        linearize_arm(p, theta=[0.0, np.nan, 0.0])
