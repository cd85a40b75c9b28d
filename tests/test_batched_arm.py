"""FlexibleArm's batch path: one set of methods for one state (n_q,) and a batch (nb, n_q).

The batch path replaced `BatchedArm` (a second copy of the mass matrix, bias
and elastic forces). It is held here to the single-state path of the same
methods and to physics (the Christoffel form of the bias forces, the
equations of motion, the exact joint subsystem), for either model and any
number of links.
"""

import numpy as np
import pytest

from flexctl import ArmParameters, FlexibleArm, ModelValidityError
from flexctl.model.arm import FAILURES

ARMS = {
    "paper": ArmParameters(model="first_order", viscous1=0.02, coulomb2=0.01),
    "paper exact": ArmParameters(model="exact", foreshortening=False, curvature=False, viscous2=0.03),
    "paper default": ArmParameters(viscous2=0.03),
    "curvature": ArmParameters(model="exact", foreshortening=True, curvature=True),
    "three exact": ArmParameters.uniform(3, model="exact", n_modes=2).replace(viscous3=0.02, coulomb1=0.01),
}


def _batch(arm, rng, nb=5):
    n = arm.n_links
    q = rng.normal(scale=0.01, size=(nb, arm.n_q))
    q[:, :n] = rng.uniform(-3, 3, (nb, n))
    return q, rng.normal(size=(nb, arm.n_q)), rng.normal(scale=0.1, size=(nb, n))


def _flat(M, h):
    """``(M_r, h_r)`` as one row per state."""
    return np.concatenate((M.reshape(h.shape[:-1] + (-1,)), h), axis=-1)


@pytest.mark.parametrize("name", ARMS)
def test_every_batched_method_is_its_single_state_method_row_by_row(name, rng):
    arm = FlexibleArm(ARMS[name])
    q, dq, u = _batch(arm, rng)
    pairs = {
        "mass_matrix": (lambda x, v, w: arm.mass_matrix(x), 1e-13),
        "bias_forces": (lambda x, v, w: arm.bias_forces(x, v), 1e-12),
        "nonlinear_forces": (lambda x, v, w: arm.nonlinear_forces(x, v), 1e-12),
        "generalized_forces": (lambda x, v, w: arm.generalized_forces(x, v, w), 1e-12),
        "link_tips": (lambda x, v, w: arm.link_tips(x), 1e-14),
        "tip_angles": (lambda x, v, w: arm.tip_angles(x), 1e-14),
        "friction": (lambda x, v, w: arm.friction(v), 1e-15),
        # LU for a batch, Cholesky for one state: cond(B) ~ 1e4 times eps (measured <= 1.5e-12)
        "forward_dynamics": (lambda x, v, w: arm.forward_dynamics(x, v, w), 5e-12),
        "reduced_inertia": (lambda x, v, w: arm.reduced_inertia(x), 5e-12),
        "reduced_dynamics": (lambda x, v, w: _flat(*arm.reduced_dynamics(x, v)), 5e-12),
    }
    for key, (f, rtol) in pairs.items():
        batch = f(q, dq, u)
        assert batch.shape[0] == q.shape[0], key
        single = np.array([f(q[i], dq[i], u[i]) for i in range(q.shape[0])])
        np.testing.assert_allclose(batch, single, rtol=rtol, atol=rtol * np.abs(single).max(), err_msg=key)
    np.testing.assert_allclose(arm.accel(q, dq, u), arm.forward_dynamics(q, dq, u), rtol=0, atol=0)


@pytest.mark.parametrize("name", ARMS)
def test_a_batch_of_one_runs_the_single_state_equations_bit_for_bit(name, rng):
    """The blocks call the laws with a batch of one: the same numbers as one state (no batch copy)."""
    arm = FlexibleArm(ARMS[name])
    q, dq, _ = _batch(arm, rng, nb=1)
    np.testing.assert_array_equal(arm.mass_matrix(q)[0], arm.mass_matrix(q[0]))
    np.testing.assert_array_equal(arm.bias_forces(q, dq)[0], arm.bias_forces(q[0], dq[0]))
    np.testing.assert_array_equal(arm.nonlinear_forces(q, dq)[0], arm.nonlinear_forces(q[0], dq[0]))
    np.testing.assert_array_equal(arm.tip_deflections(q)[0], arm.tip_deflections(q[0]))


@pytest.mark.parametrize("name", ARMS)
def test_batched_bias_forces_are_the_christoffel_form_of_the_batched_mass_matrix(name, rng):
    """``q' . h = 1/2 q'^T (dB/dt) q'`` (h = B' q' - 1/2 d(q'^T B q')/dq), dB/dt by central differences."""
    arm = FlexibleArm(ARMS[name])
    q, dq, _ = _batch(arm, rng)
    eps = 1e-6
    dB = (arm.mass_matrix(q + eps * dq) - arm.mass_matrix(q - eps * dq)) / (2 * eps)
    h = arm.bias_forces(q, dq)
    lhs = np.einsum("bi,bi->b", dq, h)
    rhs = 0.5 * np.einsum("bi,bij,bj->b", dq, dB, dq)
    np.testing.assert_allclose(lhs, rhs, rtol=1e-7, atol=1e-9 * np.abs(rhs).max())


@pytest.mark.parametrize("name", ARMS)
def test_batched_accelerations_satisfy_the_equations_of_motion(name, rng):
    """``B q'' + h + D q' + K q (+ dV4/dq) + f = Q u`` per state, K and D the modal stiffness and damping."""
    arm = FlexibleArm(ARMS[name])
    q, dq, u = _batch(arm, rng)
    a = arm.forward_dynamics(q, dq, u)
    B = arm.mass_matrix(q)
    elastic = q @ arm.K.T + (0.0 if arm.curvature is None else arm.curvature.force(q))
    residual = np.einsum("bij,bj->bi", B, a) + arm.bias_forces(q, dq) + dq @ arm.D.T + elastic
    residual[:, :arm.n_links] += arm.friction(dq) - u
    scale = np.abs(np.einsum("bij,bj->bi", B, a)).max()
    assert np.abs(residual).max() <= 1e-12 * scale


@pytest.mark.parametrize("name", ARMS)
def test_reduced_dynamics_of_a_batch_impose_the_joint_accelerations(name, rng):
    """``tau = M_r a + h_r`` gives ``theta'' = a`` exactly (the one Schur decoupling, batched)."""
    arm = FlexibleArm(ARMS[name])
    q, dq, _ = _batch(arm, rng)
    a = rng.normal(size=(q.shape[0], arm.n_links))
    M, h = arm.reduced_dynamics(q, dq)
    tau = np.einsum("bij,bj->bi", M, a) + h
    np.testing.assert_allclose(arm.forward_dynamics(q, dq, tau)[:, :arm.n_links], a, rtol=1e-7, atol=1e-7)
    np.testing.assert_array_equal(M, arm.reduced_inertia(q))


def test_failure_codes_agree_with_the_single_state_rule_for_three_links():
    arm = FlexibleArm(ARMS["three exact"])
    q = np.zeros((3, arm.n_q))
    q[1, arm.link_slices[2]] = 0.3 / arm.link_modes[2].phi_e[0] / 2      # link 2's tip beyond 20 %
    q[1, arm.link_slices[2].start + 1] = 0.0
    q[2, 0] = np.nan
    assert arm.failure(q).tolist() == [0, 1, 3]
    assert arm.beyond_range(q).tolist() == [False, True, False]        # NaN: not "beyond", code 3
    assert [arm.beyond_range(x) for x in q[:2]] == [False, True]
    with pytest.raises(ModelValidityError, match="tip_deflection\\[2\\]"):
        arm.forward_dynamics(q[1], np.zeros(arm.n_q), np.zeros(3))
    with pytest.raises(ModelValidityError, match=FAILURES[1] + ".*tip_deflection\\[2\\]"):
        arm.forward_dynamics(q[:2], np.zeros((2, arm.n_q)), np.zeros((2, 3)))


def test_failure_code_2_where_B_is_not_positive_definite():
    """The first-order B loses definiteness at large deflections; the batch finds which state."""
    arm = FlexibleArm(ArmParameters(model="first_order"))
    q = np.zeros((3, 6))
    q[1, 1] = 1.0
    q[1, 2:] = [0.5, -0.5, 0.5, -0.5]       # link 2's tip at 95 % of its length: B(q) indefinite
    assert np.linalg.eigvalsh(arm.mass_matrix(q[1])).min() < 0
    assert arm.failure(q).tolist() == [0, 1, 0]
    w = arm._w_max.copy()
    arm._w_max = np.full(2, np.inf)         # without the range rule, the Cholesky test is what fails
    try:
        assert arm.failure(q).tolist() == [0, 2, 0]
    finally:
        arm._w_max = w
    assert arm.failure_message(2, q[1]).startswith("FlexibleArm: B(q) is not positive definite: tip_deflection[0]")


@pytest.mark.parametrize("kwargs, field", [
    (dict(q=np.zeros((2, 5)), dq=np.zeros((2, 6)), tau=np.zeros(2)), "q must have shape"),
    (dict(q=np.zeros((2, 6)), dq=np.zeros((3, 6)), tau=np.zeros(2)), "q and dq must have the same shape"),
    (dict(q=np.zeros((2, 6)), dq=np.zeros((2, 6)), tau=np.zeros((3, 2))), "tau and d must have shape"),
    (dict(q=np.zeros(6), dq=np.zeros(6), tau=np.zeros((1, 2))), "tau and d must have shape"),
    (dict(q=np.zeros((0, 6)), dq=np.zeros((0, 6)), tau=np.zeros(2)), "q must have shape"),
    (dict(q=np.full((2, 6), np.nan), dq=np.zeros((2, 6)), tau=np.zeros(2)), "q must be finite"),
])
def test_bad_batch_shapes_name_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        FlexibleArm().forward_dynamics(**kwargs)


def test_single_state_methods_refuse_a_batch():
    arm = FlexibleArm()
    with pytest.raises(ValueError, match=r"q must have shape \(6,\) \(one state\)"):
        arm.energy(np.zeros((2, 6)), np.zeros((2, 6)))
