"""The exact model's kinetics for a batch of states: the same numbers as one state at a time, and physics."""

import numpy as np
import pytest

from flexctl import ArmParameters, FlexibleArm

ARMS = {
    "one link": ArmParameters.uniform(1, model="exact"),
    "two links": ArmParameters(model="exact"),
    "three links": ArmParameters.uniform(3, model="exact"),
    "uneven modes": ArmParameters(n_links=3, n_modes=(1, 3, 2), model="exact", l2=0.3, rho3=0.5),
}


def _states(arm, rng, nb=7):
    q = rng.normal(scale=0.02, size=(nb, arm.n_q))
    q[:, :arm.n_links] = rng.uniform(-np.pi, np.pi, (nb, arm.n_links))
    return q, rng.normal(size=(nb, arm.n_q))


@pytest.mark.parametrize("name", ARMS)
def test_a_batch_gives_each_state_its_own_numbers(name, rng):
    k = FlexibleArm(ARMS[name]).kinetics
    q, dq = _states(k, rng)
    one = lambda f, *a: np.array([f(*(x[b] for x in a)) for b in range(q.shape[0])])  # noqa: E731
    for f, args in ((k.mass, (q,)), (k.bias, (q, dq)), (k.link_tips, (q,)), (k.tip_jacobian, (q,)),
                    (k.tip_bias_acceleration, (q, dq))):
        batch, single = f(*args), one(f, *args)
        assert batch.shape == single.shape
        np.testing.assert_allclose(batch, single, rtol=0, atol=1e-15 * max(1.0, np.abs(single).max()),
                                   err_msg=f.__name__)


@pytest.mark.parametrize("name", ["two links", "three links", "uneven modes"])
def test_batched_bias_is_the_christoffel_form_of_the_batched_mass(name, rng):
    # h = B' q' - 1/2 d(q'^T B q')/dq, by central differences of B on the batch: an
    # independent derivation of the velocity-product forces (d'Alembert in the module).
    k = FlexibleArm(ARMS[name]).kinetics
    q, dq = _states(k, rng, nb=3)
    eps = 1e-6
    N = k.n_q
    dB = np.empty((3, N, N, N))                      # dB[b, j] = dB/dq_j
    for j in range(N):
        e = np.zeros(N)
        e[j] = eps
        dB[:, j] = (k.mass(q + e) - k.mass(q - e)) / (2 * eps)
    Bdot_dq = np.einsum("bjik,bj,bk->bi", dB, dq, dq)
    grad = np.einsum("bjik,bi,bk->bj", dB, dq, dq)
    np.testing.assert_allclose(k.bias(q, dq), Bdot_dq - 0.5 * grad, atol=1e-7)


def test_the_mass_of_a_batch_is_positive_definite_at_large_deflections(rng):
    arm = FlexibleArm(ARMS["three links"])
    q, _ = _states(arm, rng, nb=50)
    q[:, 3:] *= 10.0 * 0.1 / np.abs(q[:, 3:] @ arm._tip_phi[:, 3:].T).max()     # tips up to 0.1 m
    assert np.all(np.linalg.eigvalsh(arm.kinetics.mass(q)) > 0)
