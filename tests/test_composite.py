"""Composite SMC (flexctl.controllers.composite): its C twin, its fast-loop design, its physics."""

import numpy as np
import pytest

from flexctl import FlexibleArm, engine
from flexctl.controllers import composite_smc, fast_gain
from flexctl.controllers.block import Signals
from flexctl.loops import simulate_batch
from flexctl.modal import linear_matrices
from flexctl.params import ArmParameters
from flexctl.reference import disturbance

pytestmark = pytest.mark.needs_cc

T10 = np.arange(0, 10, 1e-3)


@pytest.mark.parametrize("block", [composite_smc(), composite_smc(phi=0.05, kappa=[1.0, 0.0], tau_max=0.3,
                                                                   nominal=ArmParameters(mp=0.12), zeta_f=0.5)],
                         ids=["default", "options"])
def test_c_law_equals_python_law_point_by_point(block):
    law = block.law
    c, g, rng = engine.CController(law), law.defaults, np.random.default_rng(3)
    for _ in range(40):
        q = rng.normal(0, 0.5, 6)
        q[2:] *= 2e-3
        dq = rng.normal(0, 1.0, 6)
        dq[2:] *= 2e-2
        r, z = rng.normal(0, 0.5, 6), rng.normal(0, 0.1, 4)
        tp, sp, rp = law.evaluate(z[None], Signals(q[None], dq[None], r[None, :2], r[None, 2:4], r[None, 4:]), g)
        tc, sc, rc = c.evaluate(z, q, dq, r, g)
        np.testing.assert_allclose(sc, sp[0], rtol=1e-13, atol=1e-14)
        np.testing.assert_allclose(tc, tp[0], rtol=1e-11, atol=1e-12)
        np.testing.assert_allclose(rc, rp[0], rtol=1e-12, atol=1e-14)


def test_engine_equals_python_path_over_10_s():
    ctrl = composite_smc()
    d = disturbance(T10, 6.0, seed=0, scaling="acceleration")
    c = simulate_batch(ctrl, T10, d)
    p = simulate_batch(ctrl, T10, d, backend="python")
    np.testing.assert_allclose(c.theta, p.theta, rtol=0, atol=1e-12)
    np.testing.assert_allclose(c.tip_deflection, p.tip_deflection, rtol=0, atol=1e-12)
    np.testing.assert_allclose(c.controller_states, p.controller_states, rtol=0, atol=1e-12)


def test_fast_gain_gives_the_target_damping_to_the_fundamental():
    """Locked-joint elastic rows with theta'' = G delta': the 0.44 Hz mode goes from zeta 0.009 to ~1/sqrt(2)."""
    arm = FlexibleArm()
    M, C, K = linear_matrices(arm, 0.0)
    design = fast_gain()
    Md, Cd, Kd, Bdt = M[2:, 2:], C[2:, 2:], K[2:, 2:], M[2:, :2]
    A = np.block([[np.zeros((4, 4)), np.eye(4)],
                  [-np.linalg.solve(Md, Kd), -np.linalg.solve(Md, Cd + Bdt @ design["G"])]])
    ev = np.linalg.eigvals(A)
    assert np.all(ev.real < 0)
    near = ev[np.argmin(np.abs(np.abs(ev) - design["omega"][0]))]
    # the design neglects the cross terms b_i^T b_j (j != i): 0.726 instead of 0.707
    assert -near.real / abs(near) == pytest.approx(2 ** -0.5, abs=0.03)
    assert design["modes"] == [0, 1, 2]                     # the 16 Hz mode is left alone (omega Ts = 0.10)


def test_reaches_the_nominal_vibration_target_and_comes_back_to_the_reference():
    """sigma = 0, 0 -> 0.5 rad in 3 s: residual tip vibration < 1 mm on both links over [4, 8] s
    (0.75 / 0.09 mm; joint STA: 67 mm); theta_f returns to zero (the centrifugal identity), so the
    joint error ends below 1e-3 rad. It is 5e-3 rad at t = 4 s: the joints are still finishing the
    damping motion (a miss of the 1e-3 rad target over t >= tf + 1, see docs/vibration.md)."""
    r = simulate_batch(composite_smc(), T10, np.zeros((2, T10.size)))
    win = (T10 >= 4.0) & (T10 <= 8.0)
    assert np.abs(r.tip_deflection[0][win]).max() < 1e-3
    assert np.abs(r.theta[0][T10 >= 6.0] - 0.5).max() < 1e-3
    assert np.abs(r.controller_states[0, 2:]).max() < 1e-5
    assert np.abs(r.tau[0]).max() < 2.0                     # within the comparison's torque limit


def test_bad_gains_are_named():
    with pytest.raises(ValueError, match="G1"):
        composite_smc(G0=[1.0, 1.0])
    with pytest.raises(ValueError, match="k1"):
        composite_smc(k1=-1.0)
    with pytest.raises(ValueError, match="zeta_f"):
        composite_smc(zeta_f=1.5)
    with pytest.raises(ValueError, match="modes"):
        fast_gain(modes=[9])


def test_design_configuration_by_0_based_joint_angles():
    from flexctl.controllers.composite import fast_gain

    by_theta, by_theta2 = fast_gain(theta=[0.7, 0.4]), fast_gain(theta2=0.4)
    assert np.array_equal(by_theta["G"], by_theta2["G"])          # the shoulder angle does not matter
    assert not np.array_equal(by_theta["G"], fast_gain()["G"])    # the elbow angle does
    with pytest.raises(ValueError, match="give theta .* or theta2 .*, not both"):
        fast_gain(theta=[0.0, 0.4], theta2=0.4)
    with pytest.raises(ValueError, match=r"theta must be finite joint angles theta\[0..1\]"):
        fast_gain(theta=[0.4])
