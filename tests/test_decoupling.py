"""The law changes against a stiffness error: their physics, and their C twins held to Python.

- ``decoupling="collocated"``: the reduced inertia of the undeformed arm with
  the rigid-body joint forces only (`flexctl.controllers.equivalent_control`):
  no elastic force is cancelled, so the torque does not depend on the
  deflections, and at rest the loop is a collocated PD on the joints;
- the composite SMC's linear reaching gain ``K`` (`flexctl.controllers.composite`).
"""

import numpy as np
import pytest

from flexctl import engine
from flexctl.arm import FlexibleArm
from flexctl.controllers import composite_smc, computed_torque, nf_smc, smc, super_twisting
from flexctl.controllers.block import Signals
from flexctl.controllers.equivalent_control import EquivalentControl
from flexctl.loops import simulate_batch
from flexctl.params import ArmParameters

pytestmark = pytest.mark.needs_cc

NOMINAL = ArmParameters(mp=0.12, zeta1=0.02, viscous1=0.01, coulomb2=0.02)


def _blocks():
    """One block per law with the collocated variant (the engine's C twin covers each)."""
    yield computed_torque(lam=10.0, K=[300.0, 200.0], decoupling="collocated")
    yield smc(K=3.0, kc=[2.0, 4.0], phi=[0.0, 0.1], decoupling="collocated", nominal=NOMINAL)
    yield super_twisting(phi=0.05, kappa=[2.0, 0.0], decoupling="collocated", nominal=NOMINAL)
    yield super_twisting(form="saturated", rho=[0.5, 0.7], decoupling="collocated", midpoint=False)
    yield nf_smc(inputs="e", decoupling="collocated", nominal=NOMINAL, tau_max=1.0)
    yield composite_smc(phi=0.01, decoupling="collocated")
    yield composite_smc(phi=[0.01, 0.0], K=[1000.0, 300.0], lam=100.0)


@pytest.mark.parametrize("block", list(_blocks()), ids=lambda b: f"{type(b.law).__name__}")
def test_c_collocated_law_equals_python_law_point_by_point(block):
    law = block.law
    rng = np.random.default_rng(11)
    c = engine.CController(law)
    nq = law.model.n_q
    for _ in range(40):
        q = rng.normal(0, 0.5, nq)
        q[2:] *= 2e-3
        dq = rng.normal(0, 1.0, nq)
        dq[2:] *= 2e-2
        r = rng.normal(0, 0.5, 6)
        z = rng.normal(0, 1.0, len(law.state_names))
        if type(law).__name__ == "SaturatedSTALaw":
            z *= 0.8
        sig = Signals(q[None], dq[None], r[None, :2], r[None, 2:4], r[None, 4:])
        tau_p, s_p, rate_p = law.evaluate(z[None], sig, law.defaults)
        tau_c, s_c, rate_c = c.evaluate(z, q, dq, r, law.defaults)
        np.testing.assert_allclose(tau_c, tau_p[0], rtol=1e-11, atol=1e-12)
        np.testing.assert_allclose(s_c, s_p[0], rtol=1e-13, atol=1e-14)
        np.testing.assert_allclose(rate_c, rate_p[0], rtol=1e-12, atol=1e-12)


def _engine_and_numpy(ctrl, arm, t_end):
    """The eq. 41 move on `arm` for `t_end` s at 1 kHz, on the engine and on the numpy fallback; both kept
    running, and their joint angles and tip deflections equal to 1e-12."""
    T = np.arange(0.0, t_end, 1e-3)
    c = simulate_batch(ctrl, T, np.zeros((2, T.size)), arm=arm)
    p = simulate_batch(ctrl, T, np.zeros((2, T.size)), arm=arm, backend="python")
    assert c.diverged.tolist() == p.diverged.tolist() == [False]
    np.testing.assert_allclose(c.theta, p.theta, rtol=0, atol=1e-12)
    np.testing.assert_allclose(c.tip_deflection, p.tip_deflection, rtol=0, atol=1e-12)
    return c, p


def test_engine_equals_python_path_with_collocated_variant_on_a_softer_arm():
    """3 s of the eq. 41 move at 1 kHz on EI x 0.8, payload x 1.5: engine and numpy agree to 1e-12."""
    ctrl = computed_torque(lam=10.0, K=300.0, decoupling="collocated")
    c, p = _engine_and_numpy(ctrl, ArmParameters(EI1=0.8, EI2=0.8, mp=0.15), 3.0)
    np.testing.assert_allclose(c.tau, p.tau, rtol=1e-9, atol=1e-11)


def test_collocated_torque_ignores_the_deflections_and_reduced_inertia_is_the_undeformed_one():
    rng = np.random.default_rng(3)
    arm = FlexibleArm()
    ec = EquivalentControl(variant="collocated")
    q = np.zeros((5, arm.n_q))
    q[:, :2] = rng.normal(0, 0.5, (5, 2))
    dq = rng.normal(0, 1.0, (5, arm.n_q))
    a = rng.normal(0, 2.0, (5, 2))
    bent, moving = q.copy(), dq.copy()
    bent[:, 2:] = rng.normal(0, 3e-3, (5, arm.n_delta))
    moving[:, 2:] = rng.normal(0, 3e-2, (5, arm.n_delta))
    np.testing.assert_allclose(ec.torque(bent, moving, a), ec.torque(q, dq, a), rtol=0, atol=1e-15)
    for k in range(5):          # an independent reduction: Schur complement of FlexibleArm's B at delta = 0
        B = arm.mass_matrix(q[k])
        Mr = B[:2, :2] - B[:2, 2:] @ np.linalg.solve(B[2:, 2:], B[2:, :2])
        np.testing.assert_allclose(ec.inertia(bent[k:k + 1], moving[k:k + 1])[0], Mr, rtol=1e-12, atol=1e-15)


def test_collocated_torque_at_rest_is_a_joint_pd_that_absorbs_energy():
    """At rest (theta' small, theta = theta_F) tau = M_r a with a = -(lam + K) e' - lam K e: tau . e' < 0."""
    ctrl = computed_torque(lam=5.0, K=10.0, decoupling="collocated", tau_max=None)
    law = ctrl.law
    rng = np.random.default_rng(5)
    for _ in range(20):
        q = np.zeros((1, law.model.n_q))
        q[0, :2] = 0.5
        q[0, 2:] = rng.normal(0, 2e-3, law.model.n_delta)
        dq = np.zeros_like(q)
        dq[0, :2] = rng.normal(0, 1e-3, 2)
        ref = np.array([[0.5, 0.5]])
        tau = law.evaluate(np.zeros((1, 0)), Signals(q, dq, ref, 0 * ref, 0 * ref), law.defaults)[0][0]
        assert tau @ dq[0, :2] < 0        # the joint loop only takes energy out of the arm


def test_collocated_loop_is_stable_over_the_payload_and_stiffness_box_where_reduced_is_not():
    """Passivity, seen by the margin map: tuned CT-PD gains, payload x [0.5, 1.5], EI x [0.8, 1.2]."""
    from flexctl.margins import margin_map

    pf, ef = [0.5, 1.5], [0.8, 1.2]
    reduced = margin_map(computed_torque(lam=10.62, K=359.8), pf, ef)
    collocated = margin_map(computed_torque(lam=10.62, K=359.8, decoupling="collocated"), pf, ef)
    assert not reduced.stable[:, 0].any()                       # EI x 0.8: the negative spring
    assert collocated.stable.all()


def test_composite_linear_reaching_gain_holds_the_joints_against_the_negative_spring():
    """Without K the boundary-layer composite has no linear joint stiffness; with K = 1000 it is stable."""
    from flexctl.margins import linearized_loop, loop_eigen

    worst = ArmParameters(EI1=0.8, EI2=0.8, mp=0.15)
    plain = loop_eigen(linearized_loop(composite_smc(lam=100.0, k1=0.0, k2=0.0, phi=0.01), worst), worst)
    held = loop_eigen(linearized_loop(composite_smc(lam=100.0, K=1000.0, k1=0.0, k2=0.0, phi=0.01), worst),
                      worst)
    assert plain.rho > 1
    assert held.rho < 1 and held.growth < -0.5


def test_composite_K_zero_is_the_law_without_it():
    law_k = composite_smc(K=0.0).law
    law = composite_smc().law
    rng = np.random.default_rng(2)
    q, dq = rng.normal(0, 1e-2, (3, 6)), rng.normal(0, 1e-1, (3, 6))
    r = rng.normal(0, 0.3, (3, 6))
    z = rng.normal(0, 0.1, (3, 4))
    sig = Signals(q, dq, r[:, :2], r[:, 2:4], r[:, 4:])
    for a, b in zip(law_k.evaluate(z, sig, law_k.defaults), law.evaluate(z, sig, law.defaults)):
        np.testing.assert_array_equal(a, b)
    with pytest.raises(ValueError, match="K must be >= 0"):
        composite_smc(K=-1.0)


def test_engine_equals_python_path_for_the_composite_with_K_on_the_worst_corner():
    """2 s of the move, composite with K = 1000 on hubs x 0.8, payload x 1.5, EI x 0.8: to 1e-12."""
    ctrl = composite_smc(lam=100.0, K=1000.0, k1=3.0, k2=5.0, phi=0.01, modes=[0, 1])
    c, p = _engine_and_numpy(ctrl, ArmParameters(Jh1=0.08, Jh2=0.08, mp=0.15, EI1=0.8, EI2=0.8), 2.0)
    np.testing.assert_allclose(c.controller_states, p.controller_states, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("params", [NOMINAL, ArmParameters(model="first_order"), ArmParameters(n_links=3)],
                         ids=["exact", "first_order", "three"])
def test_every_variant_is_the_arms_one_schur_decoupling(params):
    """`EquivalentControl` evaluates `FlexibleArm.reduced_dynamics` / `reduced_inertia` (the one Schur
    complement), bit for bit, for one state and a batch; "collocated" is the undeformed arm's."""
    arm = FlexibleArm(params)
    rng, n = np.random.default_rng(4), arm.n_links
    q = rng.normal(0, 2e-3, (4, arm.n_q))
    q[:, :n] = rng.uniform(-1, 1, (4, n))
    dq = rng.normal(0, 0.5, (4, arm.n_q))
    rigid = q.copy()
    rigid[:, n:] = 0.0
    for k in (1, 4):
        M, h = EquivalentControl(arm, "reduced")._terms(q[:k], dq[:k])
        Mr, hr = arm.reduced_dynamics(q[0], dq[0]) if k == 1 else arm.reduced_dynamics(q, dq)
        np.testing.assert_array_equal(M, Mr[None] if k == 1 else Mr)
        np.testing.assert_array_equal(h, hr[None] if k == 1 else hr)
        Mc = EquivalentControl(arm, "collocated").inertia(q[:k], dq[:k])
        np.testing.assert_allclose(Mc, arm.reduced_inertia(rigid[:k]), rtol=1e-12, atol=1e-14 * np.abs(Mc).max())
    # the Schur complement is the joint block of B^-1, inverted (an independent computation)
    Binv = np.linalg.inv(arm.mass_matrix(q))
    np.testing.assert_allclose(arm.reduced_inertia(q), np.linalg.inv(Binv[:, :n, :n]), rtol=1e-9)
