"""FlexibleArm with the paper's first-order model: inertia matrix, bias forces, energy, power and
kinematics tested as physics (the exact model's are in tests/test_kinetics.py and tests/test_bending.py)."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import flexctl
from flexctl import ArmParameters, FlexibleArm, ModelValidityError

from conftest import random_state

GL_X, GL_W = np.polynomial.legendre.leggauss(40)


@pytest.fixture
def arm() -> FlexibleArm:
    """The De Luca & Siciliano arm with the paper's first-order model (this file's subject)."""
    return FlexibleArm(ArmParameters(model="first_order"))


def kinetic_energy_matrix(arm: FlexibleArm, q: np.ndarray) -> np.ndarray:
    """B(q) from the kinematics alone: T = 1/2 q'^T B q' integrated over both links.

    Independent of the closed form: velocity Jacobians of every material point
    by central differences, masses by Gauss-Legendre quadrature. Kinematics:
    p1(x) = R(t1) [x, w1(x)], p2(x) = r2 + R(t1) E1 R(t2) [x, w2(x)], with E1 the
    linearized rotation by link 1's tip slope; hub 2 and the payload rotate
    with alpha = t1 + t2 + w1'(l1) (+ w2'(l2) for the payload).
    """
    p = arm.params
    x1 = 0.5 * p.l1 * (GL_X + 1)
    x2 = 0.5 * p.l2 * (GL_X + 1)
    S1, S2 = arm.link1.shape(x1), arm.link2.shape(x2)

    def points(q):
        e1 = np.exp(1j * q[0])
        w1, w2 = q[arm.i1] @ S1, q[arm.i2] @ S2
        w1e, w1pe = arm.phi1 @ q[arm.i1], arm.dphi1 @ q[arm.i1]
        w2e, w2pe = arm.phi2 @ q[arm.i2], arm.dphi2 @ q[arm.i2]
        r2 = e1 * (p.l1 + 1j * w1e)
        frame2 = e1 * (1 + 1j * w1pe) * np.exp(1j * q[1])
        link1 = e1 * (x1 + 1j * w1)
        link2 = r2 + frame2 * (x2 + 1j * w2)
        tip = r2 + frame2 * (p.l2 + 1j * w2e)
        angles = np.array([q[0], q[0] + q[1] + w1pe, q[0] + q[1] + w1pe + w2pe])  # hub1, hub2, payload
        return link1, link2, r2, tip, angles

    h = 1e-6
    N = arm.n_q
    J = [np.zeros((len(x1), N), complex), np.zeros((len(x2), N), complex),
         np.zeros(N, complex), np.zeros(N, complex), np.zeros((3, N))]
    for k in range(N):
        e = np.zeros(N)
        e[k] = h
        plus, minus = points(q + e), points(q - e)
        for store, a, b in zip(J, plus, minus):
            store[..., k] = (a - b) / (2 * h)
    link1, link2, hub2, tip, rot = J
    w1 = 0.5 * p.l1 * GL_W * p.rho1
    w2 = 0.5 * p.l2 * GL_W * p.rho2
    B = (link1.conj().T * w1) @ link1 + (link2.conj().T * w2) @ link2
    B += p.mh2 * np.outer(hub2.conj(), hub2) + p.mp * np.outer(tip.conj(), tip)
    B = B.real
    B += p.Jh1 * np.outer(rot[0], rot[0]) + p.Jh2 * np.outer(rot[1], rot[1]) + p.Jp * np.outer(rot[2], rot[2])
    return B


def test_mass_matrix_at_rest_matches_reference(arm):
    B = arm.mass_matrix(np.zeros(6))
    np.testing.assert_allclose(np.diag(B), [0.61717, 0.13383, 0.11832, 0.08192, 0.1, 0.1], atol=6e-6)
    np.testing.assert_allclose(np.linalg.eigvalsh(B), [1.0e-4, 0.01788, 0.06544, 0.09847, 0.16239, 0.80696],
                               rtol=1e-3)
    assert 7e3 < np.linalg.cond(B) < 9e3


@pytest.mark.parametrize("n_modes", [1, 2, 3, 4])
def test_closed_form_equals_kinetic_energy_at_zero_deflection(n_modes, rng):
    """At delta = 0 the first-order closed form is exact."""
    arm = FlexibleArm(ArmParameters(model="first_order", n_modes=n_modes))
    for theta2 in rng.uniform(-np.pi, np.pi, 3):
        q = np.zeros(arm.n_q)
        q[:2] = rng.uniform(-np.pi, np.pi), theta2
        B_ke = kinetic_energy_matrix(arm, q)
        np.testing.assert_allclose(arm.mass_matrix(q), B_ke, atol=1e-8 * np.abs(B_ke).max())


def test_closed_form_is_first_order_in_deflection(arm, rng):
    """The error of the closed form against the kinetic energy shrinks as delta^2."""
    q = np.zeros(arm.n_q)
    q[1] = 0.7
    direction = rng.normal(size=arm.n_delta)
    errors = []
    for scale in (0.02, 0.01, 0.005):
        q[2:] = scale * direction
        errors.append(np.abs(arm.mass_matrix(q) - kinetic_energy_matrix(arm, q)).max())
    ratios = errors[0] / errors[1], errors[1] / errors[2]
    assert ratios == pytest.approx((4.0, 4.0), rel=0.05), errors
    # and the first-order terms themselves are non-trivial
    assert np.abs(arm.mass_matrix(q) - arm.mass_matrix(np.r_[0, 0.7, 0, 0, 0, 0])).max() > 50 * errors[2]


def test_mass_matrix_symmetric_positive_definite(arm, rng):
    for _ in range(200):
        q, _ = random_state(arm, rng, deflection=0.005)
        B = arm.mass_matrix(q)
        np.testing.assert_array_equal(B, B.T)
        assert np.linalg.eigvalsh(B)[0] > 0


def numerical_bias(arm, q, dq, h=1e-6):
    """h = B' q' - 1/2 d(q'^T B q')/dq from finite differences of mass_matrix."""
    N = arm.n_q
    dB = np.zeros((N, N, N))
    for k in range(N):
        e = np.zeros(N)
        e[k] = h
        dB[k] = (arm.mass_matrix(q + e) - arm.mass_matrix(q - e)) / (2 * h)
    Bdot = np.tensordot(dq, dB, axes=1)
    grad = np.array([dq @ dB[k] @ dq for k in range(N)])
    return Bdot @ dq - 0.5 * grad


@pytest.mark.parametrize("n_modes", [1, 2, 4])
def test_bias_forces_agree_with_mass_matrix(n_modes, rng):
    arm = FlexibleArm(ArmParameters(model="first_order", n_modes=n_modes))
    for _ in range(20):
        q, dq = random_state(arm, rng, deflection=0.01, velocity=2.0)
        h = arm.bias_forces(q, dq)
        ref = numerical_bias(arm, q, dq)
        np.testing.assert_allclose(h, ref, atol=1e-8 * max(1.0, np.abs(ref).max()))


def test_bias_forces_quadratic_in_velocity(arm, rng):
    q, dq = random_state(arm, rng)
    np.testing.assert_allclose(arm.bias_forces(q, 3 * dq), 9 * arm.bias_forces(q, dq), rtol=1e-12, atol=1e-14)
    assert np.abs(arm.bias_forces(q, dq)).max() > 1e-3


def test_skew_symmetry_passivity(arm, rng):
    """q'^T (B' q' - 2 (h - 1/2 B' q')) = 0, i.e. q'.h = 1/2 q'^T B' q' (Christoffel form)."""
    for _ in range(20):
        q, dq = random_state(arm, rng)
        h = 1e-6
        Bdot = (arm.mass_matrix(q + h * dq) - arm.mass_matrix(q - h * dq)) / (2 * h)
        assert dq @ arm.bias_forces(q, dq) == pytest.approx(0.5 * dq @ Bdot @ dq, rel=1e-7, abs=1e-10)


def _simulate(arm, x0, t_end, tau=lambda t: np.zeros(2), extra_power=False):
    n = arm.n_q

    def rhs(t, x):
        q, dq = x[:n], x[n:2 * n]
        u = tau(t)
        dx = np.concatenate((dq, arm.forward_dynamics(q, dq, u)))
        if extra_power:
            dx = np.append(dx, arm.power(q, dq, u))
        return dx

    return solve_ivp(rhs, (0, t_end), x0, method="DOP853", rtol=1e-11, atol=1e-13, dense_output=False)


def test_energy_conserved_undamped():
    arm = FlexibleArm(ArmParameters(model="first_order", zeta1=0.0, zeta2=0.0))
    x0 = np.zeros(12)
    x0[1], x0[2], x0[3], x0[4], x0[5] = 0.3, 0.02, -0.003, 0.01, 0.0005
    x0[6], x0[7] = 0.5, -1.0
    sol = _simulate(arm, x0, 5.0)
    assert sol.success
    E = np.array([arm.energy(x[:6], x[6:]).total for x in sol.y.T])
    drift = np.abs(E - E[0]).max() / E[0]
    assert drift <= 1e-6, drift
    # the motion is non-trivial: elastic energy is exchanged with kinetic energy
    elastic = np.array([arm.energy(x[:6], x[6:]).elastic for x in sol.y.T])
    assert elastic.max() - elastic.min() > 0.5 * elastic.max()


def test_power_balance_pointwise():
    """dE/dt = (tau + d).theta' - delta'^T D delta' - f.theta' at random states."""
    arm = FlexibleArm(ArmParameters(model="first_order", zeta1=0.05, zeta2=0.02, viscous1=0.01, coulomb2=0.02))
    rng = np.random.default_rng(7)
    for _ in range(30):
        q, dq = random_state(arm, rng)
        tau, d = rng.normal(size=2), rng.normal(scale=0.1, size=2)
        ddq = arm.forward_dynamics(q, dq, tau, d)
        h = 1e-6
        Bdot = (arm.mass_matrix(q + h * dq) - arm.mass_matrix(q - h * dq)) / (2 * h)
        dE = dq @ arm.mass_matrix(q) @ ddq + 0.5 * dq @ Bdot @ dq + dq @ arm.K @ q
        assert dE == pytest.approx(arm.power(q, dq, tau, d), rel=1e-7, abs=1e-9)


def test_power_balance_along_trajectory():
    """E(T) - E(0) equals the integrated power under torque, damping and friction."""
    arm = FlexibleArm(ArmParameters(model="first_order", zeta1=0.05, zeta2=0.02, viscous1=0.02, coulomb1=0.01, viscous2=0.01))
    x0 = np.zeros(13)
    x0[2] = 0.01
    sol = _simulate(arm, x0, 2.0, tau=lambda t: np.array([0.2 * np.sin(3 * t), -0.05 * np.cos(5 * t)]),
                    extra_power=True)
    xT = sol.y[:, -1]
    gain = arm.energy(xT[:6], xT[6:12]).total - arm.energy(x0[:6], x0[6:12]).total
    assert abs(gain - xT[12]) <= 1e-8 * max(abs(gain), abs(xT[12]))
    assert abs(gain) > 1e-3


def test_forward_dynamics_solves_equations_of_motion(arm, rng):
    q, dq = random_state(arm, rng)
    tau, d = np.array([0.3, -0.1]), np.array([0.01, 0.02])
    ddq = arm.forward_dynamics(q, dq, tau, d)
    residual = arm.mass_matrix(q) @ ddq - arm.generalized_forces(q, dq, tau, d)
    assert np.abs(residual).max() < 1e-12 * np.abs(arm.generalized_forces(q, dq, tau, d)).max()
    # torque only reaches the joints; the elastic rows carry no input
    f0 = arm.generalized_forces(q, dq, np.zeros(2))
    f1 = arm.generalized_forces(q, dq, tau)
    np.testing.assert_allclose((f1 - f0)[2:], 0.0, atol=1e-15)
    np.testing.assert_allclose((f1 - f0)[:2], tau, rtol=1e-14)


def test_friction_opposes_motion():
    arm = FlexibleArm(ArmParameters(model="first_order", viscous1=0.1, coulomb2=0.05))
    f = arm.friction(np.array([2.0, -1.0, 0, 0, 0, 0]))
    assert f[0] == pytest.approx(0.2) and f[1] == pytest.approx(-0.05, rel=1e-6)


def test_stiffness_and_damping_are_modal():
    arm = FlexibleArm(ArmParameters(model="first_order", zeta1=0.02, zeta2=0.03))
    np.testing.assert_allclose(np.diag(arm.K)[2:], [0.90842, 12.7426, 18.7331, 999.877], rtol=2e-5)
    np.testing.assert_allclose(np.diag(arm.D)[2:], 2 * np.r_[0.02, 0.02, 0.03, 0.03] * 0.1
                               * np.r_[3.0140, 11.2883, 13.6869, 99.9938], rtol=2e-5)
    assert np.all(arm.K[:2] == 0) and np.all(arm.D[:2] == 0)


def test_deflection_beyond_range_raises_named_error(arm):
    q = np.zeros(6)
    q[2] = 0.3 * 0.5 / arm.phi1[0]          # link-1 tip deflection of 30 % of l1
    with pytest.raises(ModelValidityError, match=r"tip_deflection\[0\] = 0\.15 m \(30\.0% of link 0\).*State q = "):
        arm.forward_dynamics(q, np.zeros(6), np.zeros(2))


def test_loss_of_positive_definiteness_raises(arm):
    """Inside the tip-deflection range, B can still lose definiteness: detected, never garbage.

    Link 1's two modes nearly cancel at the tip (w1e = 1 mm) while the link bows
    by several centimetres in between: the first-order closed form breaks.
    """
    q = np.array([0.0, np.pi / 2, -0.207, 0.184, -0.007, 0.008])
    assert np.all(np.abs(arm.tip_deflections(q)) < 0.01)
    assert np.linalg.eigvalsh(arm.mass_matrix(q))[0] < 0
    with pytest.raises(ModelValidityError, match="not positive definite"):
        arm.forward_dynamics(q, np.zeros(6), np.zeros(2))


@pytest.mark.parametrize("bad", [np.zeros(5), np.zeros((6, 1)), np.full(6, np.nan)])
def test_bad_state_rejected(arm, bad):
    with pytest.raises(ValueError, match="q must"):
        arm.forward_dynamics(bad, np.zeros(6), np.zeros(2))


def test_bad_torque_rejected(arm):
    with pytest.raises(ValueError, match=r"tau must have shape \(2,\)"):
        arm.forward_dynamics(np.zeros(6), np.zeros(6), np.zeros(3))
    with pytest.raises(ValueError, match="d must be finite"):
        arm.forward_dynamics(np.zeros(6), np.zeros(6), np.zeros(2), [np.inf, 0])


def test_constructor_rejects_wrong_type():
    with pytest.raises(ValueError, match="params must be ArmParameters"):
        FlexibleArm({"l1": 0.5})


# ----------------------------------------------------------------- kinematics
def test_tip_position_straight_arm(arm):
    np.testing.assert_allclose(arm.tip_position(np.zeros(6)), [1.0, 0.0], atol=1e-15)
    q = np.array([np.pi / 2, -np.pi / 2, 0, 0, 0, 0])
    np.testing.assert_allclose(arm.tip_position(q), [0.5, 0.5], atol=1e-15)
    np.testing.assert_allclose(arm.link_tips(q)[0], [0.0, 0.5], atol=1e-15)


def test_tip_deflection_and_angle(arm):
    q = np.array([0.1, 0.2, 0.01, 0.002, 0.003, 0.0])
    w = arm.tip_deflections(q)
    assert w[0] == pytest.approx(0.01 * arm.phi1[0] + 0.002 * arm.phi1[1])
    np.testing.assert_allclose(arm.tip_angles(q), q[:2] + w / 0.5)
    # link 1's tip moves perpendicular to the undeformed link by w1e
    np.testing.assert_allclose(arm.link_tips(q)[0], 0.5 * np.r_[np.cos(0.1), np.sin(0.1)]
                               + w[0] * np.r_[-np.sin(0.1), np.cos(0.1)], atol=1e-15)


def test_jacobians_match_finite_differences(arm, rng):
    q, _ = random_state(arm, rng, deflection=0.02)
    Jt, Jd = arm.jacobians(q)
    J = np.hstack([Jt, Jd])
    h = 1e-7
    num = np.column_stack([(arm.tip_position(q + h * e) - arm.tip_position(q - h * e)) / (2 * h)
                           for e in np.eye(6)])
    np.testing.assert_allclose(J, num, atol=1e-8)
    assert Jt.shape == (2, 2) and Jd.shape == (2, 4)


def test_acceleration_relation_eq2(arm, rng):
    """P'' = J q'' + J' q' (eq. 2), against the second time derivative of P(q(t))."""
    q, dq = random_state(arm, rng, deflection=0.02)
    ddq = rng.normal(size=6)
    path = lambda t: arm.tip_position(q + t * dq + 0.5 * t * t * ddq)  # noqa: E731
    h = 1e-4
    num = (path(h) - 2 * path(0.0) + path(-h)) / h**2
    np.testing.assert_allclose(arm.tip_acceleration(q, dq, ddq), num, atol=1e-5)
    np.testing.assert_allclose(arm.tip_velocity(q, dq), (path(1e-6) - path(-1e-6)) / 2e-6, atol=1e-8)


def test_repr_and_exports():
    assert "n_modes=2" in repr(FlexibleArm())
    assert issubclass(ModelValidityError, ValueError)
    assert set(flexctl.__all__) >= {"FlexibleArm", "arm_plant", "modal_analysis", "ArmParameters"}
