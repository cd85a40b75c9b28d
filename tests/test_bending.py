"""The curvature energy V4 (flexctl.bending) tested as physics.

- Its force is its gradient and its tangent the force's derivative (central
  differences of independent evaluations).
- It is the quartic term of the inextensible beam's exact bending energy
  ``1/2 EI int w''^2 / (1 - w'^2)``, computed here by adaptive quadrature of
  the mode shapes (scipy.integrate.quad, sharing no table with flexctl): the
  remainder is O(delta^6), so its ratio to V4 falls as delta^2.
- It is non-negative, homogeneous of degree 4, blind to the joint angles.
- The undamped, unforced arm with it conserves its energy.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad, solve_ivp

from flexctl import ArmParameters, FlexibleArm
from flexctl.bending import CurvatureEnergy
from flexctl.modes import arm_modes, gauss_points

ARMS = {
    "2 links, 2 modes": ArmParameters(model="exact", curvature=True),
    "3 links, (1, 3, 2) modes": ArmParameters(n_links=3, n_modes=(1, 3, 2), model="exact", curvature=True),
    "2 links, 4 modes": ArmParameters(model="exact", n_modes=4, curvature=True),
}


def _state(arm: FlexibleArm, rng: np.random.Generator, ratio: float = 0.1) -> np.ndarray:
    """A random state whose tip deflections are about `ratio` of the link lengths."""
    q = rng.normal(size=arm.n_q)
    for sl, lm in zip(arm.link_slices, arm.link_modes):
        q[sl] *= ratio * lm.length / np.abs(lm.phi_e).sum()
    return q


@pytest.mark.parametrize("p", ARMS.values(), ids=ARMS.keys())
def test_force_is_the_gradient_of_the_energy(p):
    """Central differences of V4 (step 1e-6 on coordinates ~1e-2; truncation ~1e-12 relative)
    against `force`, along random directions: agreement to 1e-7 relative."""
    arm, rng = FlexibleArm(p), np.random.default_rng(3)
    for _ in range(5):
        q, t = _state(arm, rng), rng.normal(size=arm.n_q)
        e = 1e-6
        fd = (arm.curvature.energy(q + e * t) - arm.curvature.energy(q - e * t)) / (2 * e)
        assert fd == pytest.approx(arm.curvature.force(q) @ t, rel=1e-7)


@pytest.mark.parametrize("p", ARMS.values(), ids=ARMS.keys())
def test_tangent_and_hessian_are_the_derivative_of_the_force(p):
    arm, rng = FlexibleArm(p), np.random.default_rng(4)
    c = arm.curvature
    for _ in range(5):
        q, t = _state(arm, rng), rng.normal(size=arm.n_q)
        e = 1e-6
        fd = (c.force(q + e * t) - c.force(q - e * t)) / (2 * e)
        tangent = c.force_tangent(q, t)
        assert np.allclose(tangent, fd, rtol=1e-6, atol=1e-9 * np.abs(fd).max())
        H = c.stiffness(q)
        assert np.allclose(H, H.T, rtol=0, atol=1e-14 * np.abs(H).max())
        assert np.allclose(H @ t, tangent, rtol=1e-12, atol=1e-14 * np.abs(tangent).max())
        assert np.allclose(arm.stiffness(q), arm.K + H, rtol=0, atol=0)


def _exact_bending_energy(lm, EI: float, delta: np.ndarray) -> float:
    """``1/2 EI int w''^2 / (1 - w'^2)``: the inextensible beam (``w' = sin psi``, ``kappa = psi'``)."""
    def integrand(x: float) -> float:
        w1 = lm.derivative(x, 1) @ delta
        w2 = lm.derivative(x, 2) @ delta
        return w2 * w2 / (1.0 - w1 * w1)
    return 0.5 * EI * quad(integrand, 0.0, lm.length, epsabs=0.0, epsrel=1e-13, limit=200)[0]


def test_v4_is_the_quartic_term_of_the_exact_curvature_energy():
    """exact - 1/2 delta^T K delta - V4 = O(delta^6): halving delta divides the remainder's
    ratio to V4 by 4 (measured slopes 1.99-2.00). K here is the modal stiffness the plant uses."""
    p = ArmParameters(model="exact", curvature=True, n_modes=3)
    arm = FlexibleArm(p)
    lm, sl = arm.link_modes[0], arm.link_slices[0]
    shape = np.array([1.0, -0.3, 0.1])
    ratios = []
    for scale in (0.04, 0.02, 0.01):
        q = np.zeros(arm.n_q)
        q[sl] = scale * shape
        quadratic = 0.5 * q @ arm.K @ q
        v4 = arm.curvature.energy(q)
        ratios.append((_exact_bending_energy(lm, p.EI1, q[sl]) - quadratic - v4) / v4)
    slopes = np.diff(np.log(ratios)) / np.diff(np.log([0.04, 0.02, 0.01]))
    assert np.all(np.abs(slopes - 2.0) < 0.05), (ratios, slopes)
    assert 0 < ratios[-1] < 1e-3


def test_energy_is_nonnegative_homogeneous_and_blind_to_the_joint_angles():
    arm, rng = FlexibleArm(ARMS["3 links, (1, 3, 2) modes"]), np.random.default_rng(5)
    c = arm.curvature
    for _ in range(20):
        q = _state(arm, rng, ratio=0.2)
        assert c.energy(q) >= 0.0
        assert c.energy(2.0 * q) == pytest.approx(16.0 * c.energy(q), rel=1e-13)
        moved = q.copy()
        moved[:arm.n_links] += rng.normal(size=arm.n_links)
        assert c.energy(moved) == c.energy(q)
        assert np.all(c.force(q)[:arm.n_links] == 0.0)
    assert c.energy(np.zeros(arm.n_q)) == 0.0
    assert np.array_equal(arm.stiffness(np.zeros(arm.n_q)), arm.K)


def test_batch_equals_single_states():
    arm, rng = FlexibleArm(ARMS["3 links, (1, 3, 2) modes"]), np.random.default_rng(6)
    c = arm.curvature
    Q = np.array([_state(arm, rng) for _ in range(4)])
    T = rng.normal(size=Q.shape)
    assert np.allclose(c.energy(Q), [c.energy(q) for q in Q], rtol=1e-14, atol=0)
    assert np.allclose(c.force(Q), [c.force(q) for q in Q], rtol=1e-14, atol=1e-18)
    assert np.allclose(c.force_tangent(Q, T), [c.force_tangent(q, t) for q, t in zip(Q, T)], rtol=1e-14, atol=1e-18)


@pytest.mark.parametrize("n_modes", [2, 4])
def test_the_gauss_rule_has_converged(n_modes):
    """The `gauss_points` rule against a 48-point rule: V4 and its force to 1e-12 relative."""
    p = ArmParameters(model="exact", curvature=True, n_modes=n_modes)
    arm, rng = FlexibleArm(p), np.random.default_rng(7)
    fine = CurvatureEnergy(p, arm_modes(p))
    for k, lm, lp in zip(fine.links, arm_modes(p), p.links):
        x, w = lm.gauss(48)
        object.__setattr__(k, "d1", lm.derivative(x, 1).T)
        object.__setattr__(k, "d2", lm.derivative(x, 2).T)
        object.__setattr__(k, "c", lp.EI * w)
    assert arm.curvature.links[0].c.size == gauss_points(n_modes)
    for _ in range(5):
        q = _state(arm, rng, ratio=0.2)
        assert arm.curvature.energy(q) == pytest.approx(fine.energy(q), rel=1e-12)
        f, g = arm.curvature.force(q), fine.force(q)
        assert np.abs(f - g).max() <= 1e-12 * np.abs(g).max()


def test_undamped_arm_with_curvature_conserves_energy():
    """Undamped, unforced, released from a 10 % bend with the foreshortened field and the curvature
    term: E = T + 1/2 q^T K q + V4 drifts <= 1e-11 relative over 0.5 s (DOP853, rtol 1e-12; measured
    ~1e-13), while V4 carries ~1 % of E, so a force that were not V4's gradient would show at 1e-4."""
    p = ArmParameters(model="exact", foreshortening=True, curvature=True, zeta1=0.0, zeta2=0.0)
    arm = FlexibleArm(p)
    n = arm.n_q
    q0 = np.zeros(n)
    q0[arm.link_slices[0]] = [0.05 / arm.link_modes[0].phi_e[0], 0.0]
    q0[arm.link_slices[1]] = [-0.03 / arm.link_modes[1].phi_e[0], 0.0]
    x0 = np.concatenate([q0, np.zeros(n)])

    def energy(x):
        e = arm.energy(x[:n], x[n:])
        return e.kinetic + e.elastic

    sol = solve_ivp(lambda t, x: np.concatenate([x[n:], arm.forward_dynamics(x[:n], x[n:], np.zeros(2))]),
                    (0.0, 0.5), x0, method="DOP853", rtol=1e-12, atol=1e-14)
    assert sol.success
    E = np.array([energy(x) for x in sol.y.T])
    assert arm.curvature.energy(q0) > 5e-3 * E[0]
    assert np.abs(E - E[0]).max() <= 1e-11 * E[0]


def test_batched_accelerations_include_the_curvature_force():
    """A batch's accelerations equal one state's with the curvature term (and differ without it)."""
    p = ArmParameters(model="exact", foreshortening=True, curvature=True)
    arm, rng = FlexibleArm(p), np.random.default_rng(8)
    b = arm
    Q = np.array([_state(arm, rng, ratio=0.05) for _ in range(3)])
    dQ = rng.normal(size=Q.shape)
    u = rng.normal(size=(3, 2))
    single = np.array([arm.forward_dynamics(q, dq, uu) for q, dq, uu in zip(Q, dQ, u)])
    assert np.allclose(b.accel(Q, dQ, u), single, rtol=1e-10, atol=1e-10)
    plain = FlexibleArm(p.replace(curvature=False))
    assert not np.allclose(plain.accel(Q, dQ, u), single, rtol=1e-6, atol=1e-6)


def test_curvature_parameter_is_checked():
    with pytest.raises(ValueError, match=r"ArmParameters.curvature = True needs model='exact'"):
        ArmParameters(model="first_order", curvature=True)
    with pytest.raises(ValueError, match=r"ArmParameters.curvature must be a bool, got 'yes'"):
        ArmParameters(model="exact", curvature="yes")
    p = ArmParameters(model="exact", foreshortening=True, curvature=True)
    assert ArmParameters.from_json(p.to_json()) == p
    assert FlexibleArm(p.replace(curvature=False)).curvature is None
