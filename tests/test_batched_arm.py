"""BatchedArm: the arm's equations for a batch of states, for either model and any number of links."""

import numpy as np
import pytest

from flexctl import ArmParameters, FlexibleArm, ModelValidityError
from flexctl.controllers.batched_arm import BatchedArm

ARMS = {
    "paper": ArmParameters(model="first_order", viscous1=0.02, coulomb2=0.01),
    "paper exact": ArmParameters(model="exact", foreshortening=False, curvature=False, viscous2=0.03),
    "paper default": ArmParameters(viscous2=0.03),
    "three exact": ArmParameters.uniform(3, model="exact", n_modes=2).replace(viscous3=0.02, coulomb1=0.01),
}


@pytest.mark.parametrize("name", ARMS)
def test_batched_accelerations_are_those_of_the_arm(name, rng):
    arm = FlexibleArm(ARMS[name])
    b = BatchedArm(arm)
    nb, n = 5, arm.n_links
    q = rng.normal(scale=0.01, size=(nb, arm.n_q))
    q[:, :n] = rng.uniform(-3, 3, (nb, n))
    dq = rng.normal(size=(nb, arm.n_q))
    u = rng.normal(scale=0.1, size=(nb, n))
    assert (b.n_links, b.n_q, b.model) == (n, arm.n_q, arm.model)
    expected = np.array([arm.forward_dynamics(q[i], dq[i], u[i]) for i in range(nb)])
    np.testing.assert_allclose(b.accel(q, dq, u), expected, rtol=1e-11, atol=1e-11)
    one = b.accel(q[:1], dq[:1], u[:1])             # a batch of one: the same numbers, up to the solver
    # (LU here, Cholesky in FlexibleArm: cond(B) ~ 1e4 times eps, measured <= 1.5e-12 relative)
    np.testing.assert_allclose(one[0], expected[0], rtol=5e-12, atol=1e-12)


def test_failure_codes_agree_with_the_arm_for_three_links():
    arm = FlexibleArm(ARMS["three exact"])
    b = BatchedArm(arm)
    q = np.zeros((3, arm.n_q))
    q[1, arm.link_slices[2]] = 0.3 / arm.link_modes[2].phi_e[0] / 2      # link 2's tip beyond 20 %
    q[1, arm.link_slices[2].start + 1] = 0.0
    q[2, 0] = np.nan
    assert b.failure(q).tolist() == [0, 1, 3]
    assert b.invalid(q).tolist() == [False, True, True]
    with pytest.raises(ModelValidityError, match="tip_deflection\\[2\\]"):
        arm.forward_dynamics(q[1], np.zeros(arm.n_q), np.zeros(3))
