"""The control laws, their blocks, the eq. 41 reference and the shapers on arms of n joints.

Physics against independent computations: the reduced decoupling against the
Schur complement from ``np.linalg.inv`` of the whole inertia matrix and
against the arm's own forward dynamics; the kinetic-energy gradient of the
composite SMC against finite differences of ``B(q)`` and against the
first-order closed form; the shaper's design modes against the eigenvalues
of ``B_dd^-1 K``; a three-link exact-model closed loop that settles on its
reference. The two-joint first-order arm keeps its own tests (unchanged).
"""

import itertools

import numpy as np
import pytest
import control as ct

from flexctl.arm import FlexibleArm
from flexctl.controllers import composite_smc, computed_torque, fast_gain, nf_smc, smc, super_twisting
from flexctl.controllers.block import DEFAULT_TAU_MAX, Signals, controller_inputs, default_tau_max
from flexctl.controllers.composite import kinetic_energy_gradient
from flexctl.controllers.equivalent_control import EquivalentControl
from flexctl.controllers.neuro_fuzzy import memberships, rule_features
from flexctl.loops import zoh_plant
from flexctl.params import ArmParameters
from flexctl.plant import arm_plant, plant_signals
from flexctl.reference import disturbance, disturbance_gain, reference, trajectory
from flexctl.shaping import modal_shaper, shaped_reference, shaped_trajectory, zv

THREE = ArmParameters(n_links=3, model="exact")
UNEVEN = ArmParameters(n_links=3, n_modes=(1, 2, 3), model="exact", EI3=2.0, mp=0.2)
TWO_EXACT = ArmParameters(model="exact")
ARMS = [THREE, UNEVEN, TWO_EXACT]
IDS = ["three", "three-uneven", "two-exact"]


def _state(arm: FlexibleArm, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    n = arm.n_links
    q, dq = rng.normal(0, 0.5, arm.n_q), rng.normal(0, 1.0, arm.n_q)
    q[n:] *= 2e-3
    dq[n:] *= 2e-2
    return q, dq


# ---------------------------------------------------------------- decoupling
@pytest.mark.parametrize("p", ARMS, ids=IDS)
def test_reduced_inertia_is_the_schur_complement_of_the_inverse(p):
    """M_r = ((B^-1)_tt)^-1, symmetric positive definite, for n joints."""
    arm, ec, rng = FlexibleArm(p), EquivalentControl(p, "reduced"), np.random.default_rng(1)
    n = arm.n_links
    for _ in range(5):
        q, dq = _state(arm, rng)
        Mr = ec.inertia(q[None], dq[None])[0]
        expected = np.linalg.inv(np.linalg.inv(arm.mass_matrix(q))[:n, :n])
        np.testing.assert_allclose(Mr, expected, rtol=1e-9, atol=1e-12 * np.abs(expected).max())
        np.testing.assert_allclose(Mr, Mr.T, rtol=0, atol=1e-14 * np.abs(Mr).max())
        assert np.all(np.linalg.eigvalsh(Mr) > 0)


@pytest.mark.parametrize("p", ARMS, ids=IDS)
def test_reduced_torque_imposes_the_joint_acceleration_on_the_arm(p):
    """tau = M_r a + h_r gives theta'' = a in the arm's own forward dynamics (batched and single)."""
    arm, ec, rng = FlexibleArm(p), EquivalentControl(p, "reduced"), np.random.default_rng(2)
    n = arm.n_links
    Q, dQ = zip(*(_state(arm, rng) for _ in range(4)))
    Q, dQ = np.array(Q), np.array(dQ)
    a = rng.normal(0, 2.0, (4, n))
    tau = ec.torque(Q, dQ, a)
    for k in range(4):
        np.testing.assert_allclose(arm.forward_dynamics(Q[k], dQ[k], tau[k])[:n], a[k], rtol=1e-8, atol=1e-8)
        np.testing.assert_allclose(ec.torque(Q[k:k + 1], dQ[k:k + 1], a[k:k + 1])[0], tau[k], rtol=1e-12, atol=1e-13)


def test_rigid_and_collocated_variants_on_three_joints():
    """Rigid: the joint block of the undeformed arm; collocated: no deflection enters the torque."""
    arm, rng = FlexibleArm(THREE), np.random.default_rng(4)
    rigid, col = EquivalentControl(THREE, "rigid"), EquivalentControl(THREE, "collocated")
    q, dq = _state(arm, rng)
    q0, dq0 = q.copy(), dq.copy()
    q0[3:], dq0[3:] = 0.0, 0.0
    a = np.array([[0.3, -1.0, 2.0]])
    np.testing.assert_allclose(rigid.inertia(q[None], dq[None])[0], arm.mass_matrix(q0)[:3, :3], rtol=1e-14)
    expected = arm.mass_matrix(q0)[:3, :3] @ a[0] - arm.generalized_forces(q0, dq0, np.zeros(3))[:3]
    np.testing.assert_allclose(rigid.torque(q[None], dq[None], a)[0], expected, rtol=1e-12, atol=1e-14)
    np.testing.assert_array_equal(col.torque(q[None], dq[None], a), col.torque(q0[None], dq0[None], a))


# ------------------------------------------------------------ blocks, gains
@pytest.mark.parametrize("factory", [smc, super_twisting, nf_smc, composite_smc, computed_torque])
def test_blocks_follow_the_nominal_arms_joints(factory):
    blk = factory(UNEVEN)
    sig = plant_signals((1, 2, 3), n_links=3)
    assert blk.input_labels == controller_inputs((1, 2, 3), 3)
    assert blk.input_labels[:len(sig.states)] == sig.names("outputs")[:len(sig.states)]
    assert blk.input_labels[-9:] == reference(n_links=3).output_labels
    assert blk.output_labels == ["tau[0]", "tau[1]", "tau[2]", "s[0]", "s[1]", "s[2]"]
    assert all(np.shape(v) in ((3,), ()) for v in blk.params.values())
    np.testing.assert_array_equal(blk.law.tau_max, [2.0, 0.8, 0.8])


def test_state_names_per_joint():
    assert super_twisting(THREE).state_labels == ["z[0]", "z[1]", "z[2]"]
    assert super_twisting(THREE, form="saturated").state_labels == ["u1[0]", "u1[1]", "u1[2]"]
    assert composite_smc(THREE).state_labels == ["z[0]", "z[1]", "z[2]", "thf[0]", "thf[1]", "thf[2]"]
    assert nf_smc(THREE).nstates == 3 * 27
    assert nf_smc(ArmParameters(n_links=1)).nstates == 3


def test_gains_broadcast_and_bad_lengths_are_named():
    blk = super_twisting(THREE, k1=[10.0, 20.0, 30.0], lam=4.0)
    np.testing.assert_array_equal(blk.params["sta_k1"], [10.0, 20.0, 30.0])
    np.testing.assert_array_equal(blk.params["sta_lam"], [4.0, 4.0, 4.0])
    with pytest.raises(ValueError, match=r"k1 must be a scalar or have shape \(3,\)"):
        super_twisting(THREE, k1=[10.0, 20.0])
    with pytest.raises(ValueError, match="tau_max"):
        smc(THREE, tau_max=(2.0, 0.8))
    with pytest.raises(ValueError, match="kc must be >= 0"):
        smc(THREE, kc=[1.0, -1.0, 1.0])
    with pytest.raises(ValueError, match="G5"):
        composite_smc(THREE, **{f"G{j}": np.zeros(3) for j in range(5)})


def test_default_torque_limits():
    np.testing.assert_array_equal(default_tau_max(2), DEFAULT_TAU_MAX)
    np.testing.assert_array_equal(default_tau_max(4), [2.0, 0.8, 0.8, 0.8])
    assert smc(THREE, tau_max=None).law.tau_max.tolist() == [np.inf] * 3
    with pytest.raises(ValueError, match="n_links"):
        default_tau_max(0)


def test_torque_limit_clips_each_joint():
    law = computed_torque(THREE, lam=50.0, K=200.0, tau_max=[0.1, 0.2, 0.3]).law
    sig = Signals(np.zeros((1, 9)), np.zeros((1, 9)), np.array([[1.0, -1.0, 1.0]]), np.zeros((1, 3)),
                  np.zeros((1, 3)))
    tau, s, _ = law.evaluate(np.zeros((1, 0)), sig, law.defaults)
    np.testing.assert_allclose(tau[0], [0.1, -0.2, 0.3])     # e = -theta_d: each joint pushed to its limit
    np.testing.assert_allclose(s[0], [-50.0, 50.0, -50.0])


def test_block_input_vector_is_split_by_name():
    """Signals.from_inputs reads q, q' and the reference from the n-joint input vector, in label order."""
    blk = smc(UNEVEN)
    u = np.arange(blk.ninputs, dtype=float)
    sig = Signals.from_inputs(u, 6, 3)
    labels = blk.input_labels
    q_names = [f"theta[{i}]" for i in range(3)] + [f"delta[{j}]" for j in range(6)]
    dq_names = [f"dtheta[{i}]" for i in range(3)] + [f"ddelta[{j}]" for j in range(6)]
    assert sig.q[0].tolist() == [labels.index(n) for n in q_names]
    assert sig.dq[0].tolist() == [labels.index(n) for n in dq_names]
    assert sig.ddtheta_d[0].tolist() == [labels.index(f"ddtheta_d[{i}]") for i in range(3)]


# ------------------------------------------------------------------ NF-SMC
def test_rule_grid_is_the_product_of_memberships_first_input_slowest():
    rng = np.random.default_rng(5)
    x, spread = rng.normal(0, 0.5, (2, 3)), np.array([0.4, 0.5, 0.6])
    mu = memberships(x, spread)
    W = np.array([[mu[b, 0, i] * mu[b, 1, j] * mu[b, 2, k] for i, j, k in itertools.product(range(3), repeat=3)]
                  for b in range(2)])
    np.testing.assert_allclose(rule_features(x, spread), np.tanh(0.5 * W / W.sum(axis=1, keepdims=True)),
                               rtol=1e-15)


def test_nf_smc_adapts_its_weights_along_s_times_the_regressor():
    law = nf_smc(THREE, gamma=20.0, nu=0.0, kappa=0.0).law
    rng = np.random.default_rng(6)
    arm = FlexibleArm(THREE)
    q, dq = _state(arm, rng)
    r = rng.normal(0, 0.3, 9)
    sig = Signals(q[None], dq[None], r[None, :3], r[None, 3:6], r[None, 6:])
    z = rng.normal(0, 0.1, (1, 81))
    _, s, rate = law.evaluate(z, sig, law.defaults)
    Z = rule_features(s, law.defaults["spread"])
    np.testing.assert_allclose(rate.reshape(3, 27), -20.0 * np.outer(s[0], Z[0]), rtol=1e-14)


# ------------------------------------------------------------- composite
def test_kinetic_energy_gradient_matches_the_first_order_closed_form():
    """Polarization of h against the first-order model's own dT/d delta = sin(theta2) q'^T G q' / 2."""
    law = composite_smc(nominal=ArmParameters(model="first_order")).law
    arm, rng = law.model, np.random.default_rng(7)
    Q, dQ = zip(*(_state(arm, rng) for _ in range(6)))
    Q, dQ = np.array(Q), np.array(dQ)
    K = arm.K.diagonal()[2:]
    closed = law.centrifugal_deflection(Q, dQ) * K
    np.testing.assert_allclose(kinetic_energy_gradient(arm, Q, dQ, first=2), closed, rtol=1e-9,
                               atol=1e-13 * np.abs(closed).max())


@pytest.mark.parametrize("p", [THREE, UNEVEN], ids=IDS[:2])
def test_kinetic_energy_gradient_matches_finite_differences_of_the_exact_inertia(p):
    arm, rng = FlexibleArm(p), np.random.default_rng(8)
    q, dq = _state(arm, rng)
    g = kinetic_energy_gradient(arm, q, dq)[0]
    eps = 1e-6
    fd = np.empty(arm.n_q)
    for k in range(arm.n_q):
        e = np.zeros(arm.n_q)
        e[k] = eps
        fd[k] = 0.5 * dq @ (arm.mass_matrix(q + e) - arm.mass_matrix(q - e)) @ dq / (2 * eps)
    np.testing.assert_allclose(g, fd, rtol=1e-6, atol=1e-9 * np.abs(fd).max())
    assert abs(g[0]) < 1e-14 * np.abs(fd).max()            # T does not depend on the base angle


def test_fast_gain_damps_the_three_link_fundamental():
    """Locked-joint elastic rows with theta'' = G delta': the 0.19 Hz mode goes to ~1/sqrt(2)."""
    arm = FlexibleArm(THREE)
    design = fast_gain(THREE)
    M = arm.mass_matrix(np.zeros(arm.n_q))
    Md, Cd, Kd, Bdt = M[3:, 3:], arm.D[3:, 3:], arm.K[3:, 3:], M[3:, :3]
    nd = arm.n_delta
    A = np.block([[np.zeros((nd, nd)), np.eye(nd)],
                  [-np.linalg.solve(Md, Kd), -np.linalg.solve(Md, Cd + Bdt @ design["G"])]])
    ev = np.linalg.eigvals(A)
    assert np.all(ev.real < 0)
    near = ev[np.argmin(np.abs(np.abs(ev) - design["omega"][0]))]
    assert -near.real / abs(near) == pytest.approx(2 ** -0.5, abs=0.05)
    assert design["G"].shape == (3, 6) and design["theta2"].tolist() == [0.0, 0.0]


# ----------------------------------------------------- reference, shaping
def test_eq41_per_joint_and_its_block():
    thF, tf = np.array([0.3, -0.2, 0.1]), np.array([1.0, 2.0, 3.0])
    T = np.linspace(0, 4, 81)
    pos, vel, acc = trajectory(T, 0.0, thF, tf, n_links=3)
    for i in range(3):                       # each joint its own 2-joint eq. 41 move
        ref_i = trajectory(T, 0.0, thF[i], tf[i])
        np.testing.assert_array_equal(pos[i], ref_i[0][0])
        np.testing.assert_array_equal(acc[i], ref_i[2][0])
    np.testing.assert_allclose(np.trapezoid(vel, T, axis=1), thF, rtol=0, atol=1e-3)
    r = ct.input_output_response(reference(0.0, thF, tf, n_links=3), T)
    np.testing.assert_allclose(r.outputs[3:6], vel, rtol=0, atol=1e-15)
    with pytest.raises(ValueError, match=r"thetaF must be a scalar or have shape \(2,\)"):
        trajectory(T, 0.0, thF)                # the number of joints is never inferred from a length
    with pytest.raises(ValueError, match=r"theta0 must be a scalar or have shape \(3,\)"):
        trajectory(T, [0.0, 0.0], thF, n_links=3)


def test_disturbance_for_three_joints():
    G = disturbance_gain("acceleration", THREE)
    arm = FlexibleArm(THREE)
    np.testing.assert_allclose(G, np.linalg.inv(np.linalg.inv(arm.mass_matrix(np.zeros(9)))[:3, :3]),
                               rtol=1e-9, atol=1e-15)
    T = np.arange(0, 0.5, 1e-3)
    d = disturbance(T, 6.0, seed=2, scaling="torque", nominal=THREE)
    assert d.shape == (3, T.size) and np.all(np.abs(d).std(axis=1) > 0)
    np.testing.assert_array_equal(disturbance(T, 6.0, seed=2, gain=np.eye(3), nominal=THREE), d)
    with pytest.raises(ValueError, match=r"gain must be a finite \(3, 3\) array"):
        disturbance(T, 6.0, gain=np.eye(2), nominal=THREE)


def test_chain_shaper_uses_the_chains_locked_modes():
    """The design frequency is the lowest eigenvalue of B_dd^-1 K_dd (the elastic block at rest)."""
    arm = FlexibleArm(THREE)
    M = arm.mass_matrix(np.r_[0.0, 0.4, 0.4, np.zeros(6)])
    w = np.sort(np.sqrt(np.linalg.eigvals(np.linalg.solve(M[3:, 3:], arm.K[3:, 3:])).real))
    s = modal_shaper("ZV", THREE, theta2=0.4, modes=(0, 1))
    assert s.label == f"ZV({w[0] / (2 * np.pi):.3g} Hz)*ZV({w[1] / (2 * np.pi):.3g} Hz)"
    # ZV: half a damped period of the fundamental, from the locked state-space eigenvalue (the design
    # uses omega sqrt(1 - zeta^2), which differs from Im(lambda) by 4e-6: the damping is not proportional)
    Md, Kd, Dd = M[3:, 3:], arm.K[3:, 3:], arm.D[3:, 3:]
    A = np.block([[np.zeros((6, 6)), np.eye(6)], [-np.linalg.solve(Md, Kd), -np.linalg.solve(Md, Dd)]])
    ev = np.linalg.eigvals(A)
    lam = ev[np.argmin(np.abs(ev - 1j * w[0]))]
    assert modal_shaper("ZV", THREE, theta2=0.4).duration == pytest.approx(np.pi / lam.imag, rel=1e-5)


def test_shaped_move_of_three_joints_ends_at_rest_at_its_target():
    s, thF = zv(2.0, 0.01), [0.2, -0.1, 0.3]
    T = np.array([0.0, 3.0 + s.duration + 1e-9, 10.0])
    pos, vel, acc = shaped_trajectory(T, s, 0.0, thF, 3.0, n_links=3)
    np.testing.assert_allclose(pos[:, 1:], np.array(thF)[:, None] * [1, 1], rtol=1e-14)
    assert np.all(vel[:, 1:] == 0) and np.all(acc[:, 1:] == 0)
    ref = shaped_reference(s, 0.0, thF, 3.0, n_links=3)
    assert ref.output_labels[-1] == "ddtheta_d[2]"


# ----------------------------------------------------------- closed loop
def test_three_link_exact_sta_loop_settles_on_its_reference():
    """Sampled-data STA (reduced decoupling, 1 kHz) on the three-link exact arm, eq. 41 per joint.

    0 -> (0.1, -0.1, 0.1) rad in 1 s: the joint errors are below 2e-5 rad within 0.2 s after the
    move (measured 1e-6 .. 1e-5), the tip deflections stay under 3 % of the link length and the
    torques under the default limits (peaks measured: 0.16, 0.14, 0.05 N m)."""
    ctrl = super_twisting(THREE)
    thF = np.array([0.1, -0.1, 0.1])
    plant = zoh_plant(arm_plant(THREE), 1e-3)
    outputs = ([f"theta[{i}]" for i in range(3)] + [f"tau[{i}]" for i in range(3)]
               + [f"tip_deflection[{i}]" for i in range(3)])
    loop = ct.interconnect([reference(0.0, thF, 1.0, n_links=3), ctrl, plant], inputs=[f"d[{i}]" for i in range(3)],
                           outputs=outputs, check_unused=False)
    T = np.arange(0, 1.2, 1e-3)
    r = ct.input_output_response(loop, T, np.zeros((3, T.size)))
    y = r.outputs
    after = T >= 1.2 - 0.05
    assert np.abs(y[:3, after] - thF[:, None]).max() < 2e-5
    mid = np.argmin(np.abs(T - 0.5))
    np.testing.assert_allclose(y[:3, mid], thF / 2, atol=1e-3)       # it tracked the move
    assert np.abs(y[6:9]).max() < 0.03 * 0.5
    assert np.all(np.abs(y[3:6]).max(axis=1) < default_tau_max(3))


def test_elastic_rows_integrate_to_the_kinetic_energy_gradient():
    """Lagrange's elastic rows integrated along a motion of the three-link exact arm from rest:

    ``K int(delta) - int(dT/d delta) = -(B q')_delta(t) - D delta(t)``, the identity behind the
    composite SMC's centrifugal deflection (zero right side at rest), with dT/d delta from
    `kinetic_energy_gradient` and the motion from the arm's forward dynamics."""
    from scipy.integrate import solve_ivp

    arm = FlexibleArm(THREE)
    nq, nd = arm.n_q, arm.n_delta
    Kd, Dd = arm.K.diagonal()[3:], arm.D.diagonal()[3:]

    def rhs(t, x):
        q, dq = x[:nq], x[nq:2 * nq]
        tau = 0.05 * np.sin(2 * np.pi * t * np.array([1.0, 1.5, 2.0]))
        g = kinetic_energy_gradient(arm, q, dq, first=3)[0]
        v4 = arm.curvature.force(q)[3:]          # the exact curvature's elastic force (the default arm has it)
        return np.concatenate((dq, arm.forward_dynamics(q, dq, tau), q[3:], g, v4))

    sol = solve_ivp(rhs, (0.0, 0.15), np.zeros(2 * nq + 3 * nd), rtol=1e-9, atol=1e-13, method="DOP853")
    x = sol.y[:, -1]
    q, dq, int_delta = x[:nq], x[nq:2 * nq], x[2 * nq:2 * nq + nd]
    int_g, int_v4 = x[2 * nq + nd:2 * nq + 2 * nd], x[2 * nq + 2 * nd:]
    right = -(arm.mass_matrix(q) @ dq)[3:] - Dd * q[3:]
    left = Kd * int_delta + int_v4 - int_g
    # int_g is small against the momentum (measured 1e-3 of it at 0.3 s) and is checked to 1e-6 of itself
    assert np.abs(int_g).max() > 1e-8
    np.testing.assert_allclose(left, right, rtol=0, atol=1e-6 * np.abs(int_g).max())
