"""The exact assumed-modes model (flexctl.kinetics), tested as physics.

The references are computed from the kinematics alone, by another route than
the module's algebra: positions of the material points with real rotation
matrices, velocity Jacobians by central differences, masses by Gauss-Legendre
quadrature (B as a Gram matrix), and the bias forces from B through the
Christoffel symbols.
"""

import numpy as np
import pytest

from flexctl import ArmParameters, FlexibleArm

GL_X, GL_W = np.polynomial.legendre.leggauss(40)

ARMS = {
    "2 links, 2 modes": dict(n_links=2, n_modes=2),
    "2 links, 4 modes": dict(n_links=2, n_modes=4),
    "2 links, (1, 3) modes": dict(n_links=2, n_modes=(1, 3)),
    "3 links, (1, 2, 3) modes": dict(n_links=3, n_modes=(1, 2, 3)),
    "4 links, 1 mode": dict(n_links=4, n_modes=1),
}


#: The exact kinetic energy of the linear beam (the field without the second-order terms).
PLAIN = dict(model="exact", foreshortening=False, curvature=False)


def exact_arm(**kw) -> FlexibleArm:
    return FlexibleArm(ArmParameters(**PLAIN, **kw))


def rot(a: float) -> np.ndarray:
    return np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])


def material_points(arm: FlexibleArm, q: np.ndarray, shortening=None) -> tuple[list, list, list]:
    """Positions of the links' quadrature points, the point masses and the rotor angles.

    Each link's frame turns by the previous link's tip slope and sits at its
    deflected tip (the exact model's kinematics, written out directly). With
    `shortening` (``s(link_modes, delta, x)``), every point of a link also moves
    inward by s(x): the foreshortened field.
    """
    p = arm.params
    r, alpha = np.zeros(2), 0.0
    links, masses, angles = [], [], []
    for i, (lp, lm, sl) in enumerate(zip(p.links, arm.link_modes, arm.link_slices)):
        alpha += q[i]
        x = 0.5 * lp.length * (GL_X + 1)
        d = q[sl]
        s = (lambda at: 0.0) if shortening is None else (lambda at: shortening(lm, d, at))  # noqa: E731
        R = rot(alpha)
        links.append(r[:, None] + R @ np.vstack([x - s(x), d @ lm.shape(x)]))
        if i > 0:
            masses.append((lp.hub_mass, r.copy()))
        angles.append((lp.hub_inertia, alpha))
        r = r + R @ np.array([lp.length - np.ravel(s(lp.length))[0], d @ lm.phi_e])
        alpha += d @ lm.dphi_e
    masses.append((p.mp, r.copy()))
    angles.append((p.Jp, alpha))
    return links, masses, angles


def brute_force_mass(arm: FlexibleArm, q: np.ndarray, points=None) -> np.ndarray:
    """B(q) = sum int rho J^T J dx + point masses + rotors, Jacobians by central differences
    of `points` (default `material_points`)."""
    points = material_points if points is None else points
    h, N = 1e-6, arm.n_q
    plus, minus = [], []
    for k in range(N):
        e = np.zeros(N)
        e[k] = h
        plus.append(points(arm, q + e))
        minus.append(points(arm, q - e))
    B = np.zeros((N, N))
    for i, lp in enumerate(arm.params.links):
        J = np.stack([(plus[k][0][i] - minus[k][0][i]) / (2 * h) for k in range(N)], axis=-1)  # (2, nx, N)
        wts = 0.5 * lp.length * GL_W * lp.rho
        B += np.einsum("dxk,x,dxl->kl", J, wts, J)
    for j, (m, _) in enumerate(plus[0][1]):
        J = np.stack([(plus[k][1][j][1] - minus[k][1][j][1]) / (2 * h) for k in range(N)], axis=-1)
        B += m * J.T @ J
    for j, (inertia, _) in enumerate(plus[0][2]):
        J = np.array([(plus[k][2][j][1] - minus[k][2][j][1]) / (2 * h) for k in range(N)])
        B += inertia * np.outer(J, J)
    return B


def deflected_state(arm: FlexibleArm, rng: np.random.Generator, ratio: float) -> np.ndarray:
    """A random state whose largest tip deflection is `ratio` of its link's length."""
    q = np.zeros(arm.n_q)
    q[:arm.n_links] = rng.uniform(-np.pi, np.pi, arm.n_links)
    q[arm.n_links:] = rng.normal(size=arm.n_delta)
    w = np.abs(arm.tip_deflections(q)) / arm._lengths
    q[arm.n_links:] *= ratio / w.max()
    return q


def christoffel_bias(arm: FlexibleArm, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """h_i = sum_jk (dB_ij/dq_k - 1/2 dB_jk/dq_i) dq_j dq_k, B's derivatives by central differences."""
    h, N = 1e-6, arm.n_q
    dB = np.array([(arm.mass_matrix(q + h * e) - arm.mass_matrix(q - h * e)) / (2 * h) for e in np.eye(N)])
    return np.einsum("kij,j,k->i", dB, dq, dq) - 0.5 * np.einsum("ijk,j,k->i", dB, dq, dq)


@pytest.mark.parametrize("kw", ARMS.values(), ids=ARMS.keys())
def test_mass_matrix_is_the_gram_matrix_of_the_displacement_field(kw, rng):
    """B(q) equals the kinetic energy of the field, at deflections up to 20 % (not only to first order)."""
    arm = exact_arm(**kw)
    for ratio in (0.0, 0.05, 0.2):
        q = deflected_state(arm, rng, ratio)
        ref = brute_force_mass(arm, q)
        np.testing.assert_allclose(arm.mass_matrix(q), ref, atol=1e-8 * np.abs(ref).max())


@pytest.mark.parametrize("kw", ARMS.values(), ids=ARMS.keys())
def test_bias_forces_are_the_christoffel_terms_of_b(kw, rng):
    arm = exact_arm(**kw)
    q = deflected_state(arm, rng, 0.15)
    dq = rng.normal(size=arm.n_q)
    ref = christoffel_bias(arm, q, dq)
    np.testing.assert_allclose(arm.bias_forces(q, dq), ref, atol=1e-8 * np.abs(ref).max())


@pytest.mark.parametrize("kw", ARMS.values(), ids=ARMS.keys())
def test_passivity_identity(kw, rng):
    """dq^T (B'/2 dq - h) = 0: the bias forces do no work, so energy changes only by the torques."""
    check_passivity(exact_arm(**kw), rng)


def check_passivity(arm: FlexibleArm, rng: np.random.Generator) -> None:
    q, dq = deflected_state(arm, rng, 0.2), rng.normal(size=arm.n_q)
    hstep = 1e-6
    dB = (arm.mass_matrix(q + hstep * dq) - arm.mass_matrix(q - hstep * dq)) / (2 * hstep)
    work = dq @ (0.5 * dB @ dq - arm.bias_forces(q, dq))
    assert abs(work) <= 1e-8 * abs(dq @ dB @ dq), work


def test_positive_definite_up_to_30_percent_deflection(rng):
    """B(q) of the exact model is positive definite on 1e5 random states, deflections up to 30 %."""
    arm = exact_arm(n_links=2, n_modes=4)
    n, nl = 100_000, arm.n_links
    q = np.zeros((n, arm.n_q))
    q[:, :nl] = rng.uniform(-np.pi, np.pi, (n, nl))
    q[:, nl:] = rng.normal(size=(n, arm.n_delta))
    largest = (np.abs(q @ arm._tip_phi.T) / arm._lengths).max(axis=1)
    q[:, nl:] *= (0.3 * rng.uniform(size=n) ** 0.5 / largest)[:, None]     # largest tip deflection in (0, 30 %]
    lowest = np.concatenate([np.linalg.eigvalsh(arm.kinetics.mass(chunk))[:, 0]
                             for chunk in np.array_split(q, 20)])
    assert lowest.min() > 0.0, lowest.min()
    # and the first-order closed form does lose it in the same box, which is why the exact model exists
    fo = FlexibleArm(ArmParameters(n_modes=4, model="first_order"))
    lowest_fo = [np.linalg.eigvalsh(fo.mass_matrix(deflected_state(fo, rng, 0.3)))[0] for _ in range(2000)]
    assert min(lowest_fo) < 0.0


def test_first_order_model_agrees_to_second_order_in_the_deflection(rng):
    """The exact and first-order accelerations differ by O(eps^2) at deflections and velocities of size eps."""
    exact = exact_arm(n_links=2, n_modes=2)
    fo = FlexibleArm(ArmParameters(n_modes=2, model="first_order"))
    q_hat, dq_hat = np.r_[0.4, 0.7, rng.normal(size=4)], rng.normal(size=6)
    q_hat[2:] *= 0.5 / np.abs(exact.tip_deflections(q_hat)).max()   # eps = 1: w_e ~ 0.5 m
    eps = np.logspace(-4, -2, 5)
    diff = []
    for e in eps:
        q, dq = q_hat * np.r_[1, 1, e, e, e, e], e * dq_hat
        a = exact.forward_dynamics(q, dq, np.zeros(2))
        diff.append(np.abs(a - fo.forward_dynamics(q, dq, np.zeros(2))).max())
    slope = np.polyfit(np.log(eps), np.log(diff), 1)[0]
    assert 1.9 < slope < 2.1, (slope, diff)
    # and the two models are the same at zero deflection
    q0 = np.r_[0.4, 0.7, 0, 0, 0, 0]
    np.testing.assert_allclose(exact.mass_matrix(q0), fo.mass_matrix(q0), atol=1e-15)


@pytest.mark.parametrize("kw", ARMS.values(), ids=ARMS.keys())
def test_tip_kinematics(kw, rng):
    """Tips, end-effector Jacobian and J' q' from the material-point kinematics."""
    arm = exact_arm(**kw)
    q, dq = deflected_state(arm, rng, 0.15), rng.normal(size=arm.n_q)
    tip = material_points(arm, q)[1][-1][1]
    np.testing.assert_allclose(arm.tip_position(q), tip, atol=1e-14)
    h = 1e-6
    J_fd = np.column_stack([(arm.tip_position(q + h * e) - arm.tip_position(q - h * e)) / (2 * h)
                            for e in np.eye(arm.n_q)])
    Jt, Jd = arm.jacobians(q)
    np.testing.assert_allclose(np.hstack([Jt, Jd]), J_fd, atol=1e-8)
    # J' q' = d/ds [J(q + s dq) dq] at s = 0
    Jp = lambda s: np.hstack(arm.jacobians(q + s * dq)) @ dq  # noqa: E731
    np.testing.assert_allclose(arm.jacobian_rate_times_velocity(q, dq), (Jp(h) - Jp(-h)) / (2 * h), atol=1e-7)


def test_straight_arm_tip_is_the_sum_of_the_lengths():
    arm = exact_arm(n_links=3)
    np.testing.assert_allclose(arm.tip_position(np.zeros(arm.n_q)), [1.5, 0.0], atol=1e-15)
    q = np.zeros(arm.n_q)
    q[:3] = [np.pi / 2, -np.pi / 2, np.pi / 2]
    np.testing.assert_allclose(arm.tip_position(q), [0.5, 1.0], atol=1e-14)


# -- batches of states ------------------------------------------------------------
BATCH_ARMS = {
    "one link": ArmParameters.uniform(1, **PLAIN),
    "two links": ArmParameters(**PLAIN),
    "three links": ArmParameters.uniform(3, **PLAIN),
    "uneven modes": ArmParameters(n_links=3, n_modes=(1, 3, 2), l2=0.3, rho3=0.5, **PLAIN),
}


def _batch_states(arm, rng, nb=7):
    q = rng.normal(scale=0.02, size=(nb, arm.n_q))
    q[:, :arm.n_links] = rng.uniform(-np.pi, np.pi, (nb, arm.n_links))
    return q, rng.normal(size=(nb, arm.n_q))


@pytest.mark.parametrize("name", BATCH_ARMS)
def test_a_batch_gives_each_state_its_own_numbers(name, rng):
    check_batch_equals_single_states(FlexibleArm(BATCH_ARMS[name]).kinetics, rng, 1e-15)


def check_batch_equals_single_states(k, rng: np.random.Generator, tol: float) -> None:
    """Every batched method of ExactKinetics gives each state of a batch its single-state numbers."""
    q, dq = _batch_states(k, rng)
    one = lambda f, *a: np.array([f(*(x[b] for x in a)) for b in range(q.shape[0])])  # noqa: E731
    for f, args in ((k.mass, (q,)), (k.bias, (q, dq)), (k.link_tips, (q,)), (k.tip_jacobian, (q,)),
                    (k.tip_bias_acceleration, (q, dq))):
        batch, single = f(*args), one(f, *args)
        assert batch.shape == single.shape
        np.testing.assert_allclose(batch, single, rtol=0, atol=tol * max(1.0, np.abs(single).max()),
                                   err_msg=f.__name__)


@pytest.mark.parametrize("name", ["two links", "three links", "uneven modes"])
def test_batched_bias_is_the_christoffel_form_of_the_batched_mass(name, rng):
    # h = B' q' - 1/2 d(q'^T B q')/dq, by central differences of B on the batch: an
    # independent derivation of the velocity-product forces (d'Alembert in the module).
    k = FlexibleArm(BATCH_ARMS[name]).kinetics
    q, dq = _batch_states(k, rng, nb=3)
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
    arm = FlexibleArm(BATCH_ARMS["three links"])
    q, _ = _batch_states(arm, rng, nb=50)
    q[:, 3:] *= 10.0 * 0.1 / np.abs(q[:, 3:] @ arm._tip_phi[:, 3:].T).max()     # tips up to 0.1 m
    assert np.all(np.linalg.eigvalsh(arm.kinetics.mass(q)) > 0)


# -- energy conservation on the C twin -----------------------------------------------
# Undamped, frictionless, unforced: E = T + U must stay constant. The right-hand side is the C model
# (held equal to FlexibleArm to 1e-12 by tests/test_arm_model_c.py), so DOP853 at rtol 1e-12 is affordable.
# Measured relative drift: 1e-14 over 10 s with 1-2 modes per link (2, 3 and 4 links, both models). With 4 modes
# per link the 231 Hz free mode sets the integrator's floor: 1.1e-12 (first order) and 2.5e-12 (exact) over 1 s,
# 6e-12 over 10 s, and neither rtol 1e-13 nor 2.5e-13 lowers it (3.6e-12, 1.1e-11), while perturbing the state
# by 1e-15 moves E by 1e-15 only: the floor is DOP853's, not the model's. Those arms get 5e-12 over 1 s.
ENERGY_CASES = [  # (n_links, modes, model, horizon, tolerance)
    (2, 1, "first_order", 10.0, 1e-12), (2, 2, "first_order", 10.0, 1e-12), (2, 1, "exact", 10.0, 1e-12),
    (2, 2, "exact", 10.0, 1e-12), (3, 1, "exact", 10.0, 1e-12), (3, 2, "exact", 10.0, 1e-12),
    (4, 1, "exact", 10.0, 1e-12), (4, 2, "exact", 1.0, 1e-12),
    (2, 3, "first_order", 1.0, 1e-12), (2, 3, "exact", 1.0, 1e-12), (3, (1, 2, 3), "exact", 1.0, 1e-12),
    (2, 4, "first_order", 1.0, 5e-12), (2, 4, "exact", 1.0, 5e-12),
]


@pytest.mark.parametrize("n_links, modes, model, horizon, tolerance", ENERGY_CASES,
                         ids=[f"{n}-links-{m}-modes-{k}-{h:g}s" for n, m, k, h, _ in ENERGY_CASES])
def test_energy_is_conserved(n_links, modes, model, horizon, tolerance):
    from scipy.integrate import solve_ivp

    from flexctl.engine import CPlant, EngineUnavailable

    p = ArmParameters(n_links=n_links, n_modes=modes, model=model)
    p = p.replace(**{f"zeta{i + 1}": 0.0 for i in range(n_links)})
    arm = FlexibleArm(p)
    try:
        plant = CPlant(arm)
    except EngineUnavailable as exc:      # pragma: no cover - CI has a compiler
        pytest.skip(str(exc))
    N = arm.n_q
    x0 = np.zeros(2 * N)
    x0[1], x0[n_links:N], x0[N], x0[N + 1] = 0.3, 5e-4, 0.5, -1.0
    u = np.zeros(2 * n_links)
    sol = solve_ivp(lambda t, x: plant.rhs(x, u), (0.0, horizon), x0, method="DOP853", rtol=1e-12, atol=1e-14)
    assert sol.success
    E = np.array([arm.energy(x[:N], x[N:]).total for x in sol.y.T])
    assert np.abs(E - E[0]).max() / E[0] <= tolerance
    elastic = np.array([arm.energy(x[:N], x[N:]).elastic for x in sol.y.T])
    assert elastic.max() - elastic.min() > 0.5 * elastic.max()   # energy moves between motion and deformation


# -- the foreshortened field (ArmParameters(foreshortening=True)) ----------------------------
SHORT_ARMS = {
    "2 links, 2 modes": dict(n_links=2, n_modes=2),
    "2 links, (1, 3) modes": dict(n_links=2, n_modes=(1, 3)),
    "3 links, (1, 2, 3) modes": dict(n_links=3, n_modes=(1, 2, 3)),
}


def short_arm(**kw) -> FlexibleArm:
    return FlexibleArm(ArmParameters(model="exact", foreshortening=True, curvature=False, **kw))


def shortening(lm, d: np.ndarray, x: np.ndarray) -> np.ndarray:
    """s(x) = 1/2 int_0^x w'^2 dxi at each x, by a 40-point Gauss rule on each [0, x]
    (not the module's route: no H(x) matrices, another rule)."""
    x = np.atleast_1d(x)
    xi = 0.5 * x[:, None] * (GL_X + 1)                              # (nx, 40)
    slope = np.tensordot(d, lm.derivative(xi, 1), axes=1)           # w'(xi)
    return 0.25 * x * (slope**2 @ GL_W)


def short_material_points(arm: FlexibleArm, q: np.ndarray) -> tuple[list, list, list]:
    """`material_points` of the foreshortened field: every point of a link moves inward by s(x)."""
    return material_points(arm, q, shortening)


def test_foreshortening_is_an_option_of_the_exact_model_only():
    with pytest.raises(ValueError, match="foreshortening"):
        ArmParameters(model="first_order", foreshortening=True)
    p = ArmParameters(model="exact", foreshortening=True)
    arm = FlexibleArm(p)
    assert arm.params.foreshortening and arm.kinetics.params.foreshortening
    assert not FlexibleArm(ArmParameters(**PLAIN)).params.foreshortening
    assert ArmParameters().foreshortening and ArmParameters(model="exact").foreshortening   # the default


@pytest.mark.parametrize("kw", SHORT_ARMS.values(), ids=SHORT_ARMS.keys())
def test_foreshortened_mass_matrix_is_the_gram_matrix_of_its_field(kw, rng):
    """B equals the brute-force Gram matrix of the foreshortened material points, up to 20 % deflection."""
    arm = short_arm(**kw)
    for ratio in (0.0, 0.05, 0.2):
        q = deflected_state(arm, rng, ratio)
        ref = brute_force_mass(arm, q, short_material_points)
        np.testing.assert_allclose(arm.mass_matrix(q), ref, atol=1e-8 * np.abs(ref).max())


@pytest.mark.parametrize("kw", SHORT_ARMS.values(), ids=SHORT_ARMS.keys())
def test_foreshortened_bias_forces_are_the_christoffel_terms_of_b(kw, rng):
    arm = short_arm(**kw)
    for ratio in (0.0, 0.15):           # at zero deflection too: H(x) = d^2 s / d delta^2 is not zero there
        q, dq = deflected_state(arm, rng, ratio), rng.normal(size=arm.n_q)
        ref = christoffel_bias(arm, q, dq)
        np.testing.assert_allclose(arm.bias_forces(q, dq), ref, atol=1e-8 * np.abs(ref).max())


@pytest.mark.parametrize("kw", SHORT_ARMS.values(), ids=SHORT_ARMS.keys())
def test_foreshortened_passivity_identity(kw, rng):
    check_passivity(short_arm(**kw), rng)


@pytest.mark.parametrize("kw", SHORT_ARMS.values(), ids=SHORT_ARMS.keys())
def test_foreshortened_tip_kinematics(kw, rng):
    """Tips, end-effector Jacobian and J' q' of the foreshortened field, from its material points."""
    arm = short_arm(**kw)
    q, dq = deflected_state(arm, rng, 0.15), rng.normal(size=arm.n_q)
    np.testing.assert_allclose(arm.tip_position(q), short_material_points(arm, q)[1][-1][1], atol=1e-14)
    h = 1e-6
    J_fd = np.column_stack([(arm.tip_position(q + h * e) - arm.tip_position(q - h * e)) / (2 * h)
                            for e in np.eye(arm.n_q)])
    np.testing.assert_allclose(np.hstack(arm.jacobians(q)), J_fd, atol=1e-8)
    Jp = lambda s: np.hstack(arm.jacobians(q + s * dq)) @ dq  # noqa: E731
    np.testing.assert_allclose(arm.jacobian_rate_times_velocity(q, dq), (Jp(h) - Jp(-h)) / (2 * h), atol=1e-7)


def test_statically_deflected_link_tip_sits_at_the_shortened_length():
    """A bent link's tip, in its hub's frame, is at x = l - 1/2 int w'^2 and y = w(l)."""
    arm = short_arm(n_links=2, n_modes=3)
    lm, sl = arm.link_modes[0], arm.link_slices[0]
    q = np.zeros(arm.n_q)
    q[sl] = [0.08, -0.01, 0.004]
    q[0] = 0.3
    tip0 = np.array([[np.cos(0.3), np.sin(0.3)], [-np.sin(0.3), np.cos(0.3)]]) @ arm.link_tips(q)[0]
    s_e = shortening(lm, q[sl], lm.length)[0]
    np.testing.assert_allclose(tip0, [lm.length - s_e, q[sl] @ lm.phi_e], atol=1e-14)
    # the first mode's foreshortening is ~0.6 w_e^2 / l: the size the Exudyn reference shows
    assert 0.5 < s_e * lm.length / (q[sl] @ lm.phi_e) ** 2 < 0.8
    # without the option the tip stays at x = l
    plain = FlexibleArm(ArmParameters(n_modes=3, **PLAIN))
    np.testing.assert_allclose(plain.link_tips(q)[0] @ [np.cos(0.3), np.sin(0.3)], lm.length, atol=1e-14)


def test_foreshortened_mass_is_positive_definite_up_to_30_percent_deflection(rng):
    """10^4 random states of a 3-link arm, largest tip deflection in (0, 30 %]."""
    arm = short_arm(n_links=3, n_modes=(2, 4, 3))
    n, nl = 10_000, arm.n_links
    q = np.zeros((n, arm.n_q))
    q[:, :nl] = rng.uniform(-np.pi, np.pi, (n, nl))
    q[:, nl:] = rng.normal(size=(n, arm.n_delta))
    largest = (np.abs(q @ arm._tip_phi.T) / arm._lengths).max(axis=1)
    q[:, nl:] *= (0.3 * rng.uniform(size=n) ** 0.5 / largest)[:, None]
    lowest = np.concatenate([np.linalg.eigvalsh(arm.kinetics.mass(c))[:, 0] for c in np.array_split(q, 20)])
    assert lowest.min() > 0.0, lowest.min()


@pytest.mark.parametrize("n_links", [2, 3])
def test_foreshortened_free_motion_conserves_energy(n_links, rng):
    """Undamped, unforced, no friction: T + V is constant along a 1 s DOP853 run (drift <= 1e-10).

    One mode per link keeps the run short (~600 steps; two modes need ~1e4); the
    Christoffel and passivity tests above cover several modes per link.
    """
    from scipy.integrate import solve_ivp
    link = ArmParameters().links[1].replace(zeta=0.0, n_modes=1)
    arm = FlexibleArm(ArmParameters.uniform(n_links, link, model="exact", foreshortening=True))
    n = arm.n_q
    q0 = deflected_state(arm, rng, 0.05)
    dq0 = np.r_[rng.normal(scale=0.5, size=n_links), np.zeros(arm.n_delta)]
    tau = np.zeros(n_links)
    sol = solve_ivp(lambda t, x: np.r_[x[n:], arm.forward_dynamics(x[:n], x[n:], tau)], (0.0, 1.0),
                    np.r_[q0, dq0], method="DOP853", rtol=1e-10, atol=1e-12)
    assert sol.success, sol.message
    E = np.array([arm.energy(x[:n], x[n:]).total for x in sol.y.T])
    assert np.abs(E - E[0]).max() <= 1e-10 * E[0], np.abs(E - E[0]).max() / E[0]
    # and the run did bend the links and turn the joints (the terms were exercised)
    assert np.ptp(sol.y[n_links:n], axis=1).max() > 0.01 and np.ptp(sol.y[0]) > 0.05


def test_foreshortened_mass_at_zero_deflection_is_the_plain_exact_one(rng):
    """At delta = 0 the foreshortened B (quadrature) equals the plain exact B (closed forms).

    (Away from it they differ at first order in delta: a joint's axial displacement
    -H(l) delta couples with the next link's rotation.)"""
    plain, short = exact_arm(n_links=3, n_modes=(2, 4, 1)), short_arm(n_links=3, n_modes=(2, 4, 1))
    q = np.zeros(plain.n_q)
    q[:3] = rng.uniform(-np.pi, np.pi, 3)
    ref = plain.mass_matrix(q)
    np.testing.assert_allclose(short.mass_matrix(q), ref, atol=1e-14 * np.abs(ref).max())


@pytest.mark.parametrize("kw", [dict(n_links=2, n_modes=2), dict(n_links=3, n_modes=(1, 3, 2))])
def test_foreshortened_batch_gives_each_state_its_own_numbers(kw, rng):
    check_batch_equals_single_states(short_arm(**kw).kinetics, rng, 1e-14)


# ------------------------------------------------ the foreshortened field's constants
def _fine(lm, k: int = 20001):
    """A fine trapezoid grid on [0, l] and its weights: an integration independent of the Gauss rule."""
    x = np.linspace(0.0, lm.length, k)
    w = np.full(k, x[1] - x[0])
    w[[0, -1]] *= 0.5
    return x, w


@pytest.mark.parametrize("n_links, n_modes", [(2, 2), (3, (1, 2, 3))])
def test_shortening_moments_are_the_integrals_of_the_field(n_links, n_modes):
    """Every moment of `shortening_moments` against the integral it stands for, computed on a fine grid."""
    arm = FlexibleArm(ArmParameters(model="exact", foreshortening=True, curvature=False, n_links=n_links,
                                    n_modes=n_modes, Jp=7e-4))
    m = arm.kinetics.shortening_moments()
    p = arm.params
    for i, lm in enumerate(arm.link_modes):
        rho, l = lm.rho, lm.length
        x, w = _fine(lm)
        rw = rho * w
        phi, d1 = lm.shape(x).T, lm.derivative(x, 1).T        # (k, n_i)
        tol = dict(rtol=1e-6, atol=1e-9)
        np.testing.assert_allclose([m.m0[i], m.m1[i], m.m2[i]], [rho * l, rho * l**2 / 2, rho * l**3 / 3],
                                   rtol=1e-12)
        sl = slice(arm.link_slices[i].start - n_links, arm.link_slices[i].stop - n_links)
        np.testing.assert_allclose(m.V[sl], rw @ phi, **tol)
        np.testing.assert_allclose(m.W[sl], (rw * x) @ phi, **tol)
        np.testing.assert_allclose(m.M[i], (phi * rw[:, None]).T @ phi, **tol)
        # H(l) = int_0^l phi' phi'^T, and int rho H(x) dx = int rho (l - s) phi'(s) phi'(s)^T ds
        np.testing.assert_allclose(m.He[i], (d1 * w[:, None]).T @ d1, **tol)
        np.testing.assert_allclose(m.H[i], (d1 * (rho * w * (l - x))[:, None]).T @ d1, **tol)
        # int rho x H(x) dx = int rho (l^2 - s^2) / 2 phi' phi'^T ds
        np.testing.assert_allclose(m.xH[i], (d1 * (rho * w * (l**2 - x**2) / 2)[:, None]).T @ d1, **tol)
        assert m.phiH[i].shape == (lm.n,) * 3 and m.HH[i].shape == (lm.n,) * 4
        np.testing.assert_allclose(m.HH[i], m.HH[i].transpose(2, 3, 0, 1), rtol=1e-13, atol=0)  # H (x) H symmetric
    # the rotors: every hub and the payload turn with theta[0]; hub i only with the joints up to i
    assert m.rotors[0, 0] == pytest.approx(sum(lp.hub_inertia for lp in p.links) + p.Jp, rel=1e-14)
    assert m.rotors[n_links - 1, n_links - 1] == pytest.approx(p.links[-1].hub_inertia + p.Jp, rel=1e-14)
    np.testing.assert_array_equal(m.hub_masses, [0.0] + [lp.hub_mass for lp in p.links[1:]])


def test_shortening_moments_need_the_foreshortened_field():
    with pytest.raises(ValueError, match="foreshortening"):
        exact_arm().kinetics.shortening_moments()
