"""The end-of-move stability margins (flexctl.margins) held to physics.

- the linearized loop's leading eigenvalue predicts the growth rate (and the
  frequency) of a small perturbation in a time simulation on the compiled
  engine, which shares no code with python-control's linearization;
- the negative-spring growth rate of a softer link 0 under the reduced
  decoupling, derived by hand from the modal matrices, is the loop's;
- stability at the nominal plant, instability of a known case, the map's
  shape, a user's own controller, and the validation errors.
"""

import numpy as np
import pytest
import control as ct
import scipy.linalg as sla

from flexctl import FlexibleArm
from flexctl.controllers import composite_smc, computed_torque
from flexctl.controllers.block import controller_inputs
from flexctl.loops import simulate_batch
from flexctl.margins import (end_equilibrium, linearized_loop, loop_eigen, margin_map, sampled_loop,
                             spectral_radius)
from flexctl.modal import linear_matrices
from flexctl.params import ArmParameters

SOFT = ArmParameters(EI1=0.95, EI2=0.95)
UNTUNED_PD = dict(lam=5.0, K=10.0)
TUNED_PD = dict(lam=10.62, K=359.8)


def _perturbed_run(ctrl, arm, t_end, seed=0, size=1e-10):
    """Engine run from rest at theta_F = 0.5 rad plus a tiny random deflection, reference held."""
    T = np.arange(0.0, t_end, ctrl.dt)
    x0 = np.zeros(12)
    x0[:2] = 0.5
    x0[2:6] = np.random.default_rng(seed).normal(0, size, 4)
    r = simulate_batch(ctrl, T, np.zeros((2, T.size)), arm=arm, theta0=0.5, thetaF=0.5, x0=x0)
    assert not r.diverged[0]
    dev = np.hstack([r.theta[0] - 0.5, r.delta[0], r.dtheta[0], r.ddelta[0]])
    return T, dev


@pytest.mark.needs_cc
def test_real_unstable_eigenvalue_is_the_growth_rate_of_the_engine():
    ctrl = computed_torque(**UNTUNED_PD)
    e = loop_eigen(linearized_loop(ctrl, SOFT), SOFT)
    assert e.frequency_hz == 0.0 and e.rho > 1
    T, dev = _perturbed_run(ctrl, SOFT, 0.6, size=1e-13)
    norm = np.linalg.norm(dev, axis=1)
    win = (T >= 0.3) & (T <= 0.59)
    slope = np.polyfit(T[win], np.log(norm[win]), 1)[0]
    assert slope == pytest.approx(e.growth, rel=1e-4)          # 31.18 1/s (measured: 3e-6)
    assert norm[-1] < 1e-3                                      # still small: the linear regime


@pytest.mark.needs_cc
def test_oscillatory_unstable_eigenvalue_is_growth_and_frequency_of_the_engine():
    ctrl = computed_torque(**TUNED_PD)
    e = loop_eigen(linearized_loop(ctrl, SOFT), SOFT)
    assert e.rho > 1 and 1.5 < e.frequency_hz < 2.5 and e.mode == 1
    T, dev = _perturbed_run(ctrl, SOFT, 10.0)
    y = dev[:, 2]                                                # delta[0]
    period = 1.0 / e.frequency_hz
    env = [np.abs(y[(T >= t0) & (T < t0 + period)]).max() for t0 in (6.0, 9.0)]
    assert np.log(env[1] / env[0]) / 3.0 == pytest.approx(e.growth, rel=2e-2)      # 1.15 1/s
    late = y[T >= 7.0]
    crossings = np.count_nonzero(np.diff(np.sign(late)) != 0)
    assert crossings / 2 / (T[-1] - 7.0) == pytest.approx(e.frequency_hz, rel=3e-2)


def test_negative_spring_of_a_softer_link_matches_the_hand_derivation():
    """Joints pushed only by the cancellation error: B_dd d'' + (K_true - P (K_nom - K_true)) d = 0.

    With theta'' = a - M_r^-1 B_td B_dd^-1 (K_nom - K_true) delta and a ~ 0 (lam, K -> 0), the elastic
    rows get the stiffness K_true - P (K_nom - K_true), P = B_dt M_r^-1 B_td B_dd^-1; its negative
    eigenvalue -g^2 gives the growth rate g. Reduced inertias from the modal matrices only.
    """
    M, _, K = linear_matrices(FlexibleArm(), 0.5)
    Btt, Btd, Bdd, Kn = M[:2, :2], M[:2, 2:], M[2:, 2:], K[2:, 2:]
    Mr = Btt - Btd @ np.linalg.solve(Bdd, Btd.T)
    P = Btd.T @ np.linalg.solve(Mr, Btd) @ np.linalg.inv(Bdd)
    Ktrue = FlexibleArm(SOFT).K[2:, 2:]
    lam = sla.eigvals(Ktrue - P @ (Kn - Ktrue), Bdd).real
    g = np.sqrt(-lam.min())
    e = loop_eigen(linearized_loop(computed_torque(lam=1e-3, K=0.0, tau_max=None), SOFT), SOFT)
    assert e.frequency_hz == 0.0
    assert e.growth == pytest.approx(g, rel=1e-2)                # 39.3 1/s
    assert np.sort(np.linalg.eigvals(P).real)[-1] > 500         # the ~B_tt / M_r amplification


def test_untuned_ctpd_is_stable_at_the_nominal_plant_and_the_mode_is_the_fundamental():
    e = loop_eigen(linearized_loop(computed_torque(**UNTUNED_PD)))
    assert e.rho < 1
    assert e.mode == 0 and e.mode_hz == pytest.approx(0.44, abs=0.01)
    assert e.growth == pytest.approx(-0.023, abs=5e-3)             # structural decay, zeta = 0.01
    assert spectral_radius(computed_torque(**UNTUNED_PD), SOFT) > 1.03


def test_equilibrium_is_checked_by_one_step_and_the_composite_family_is_set_aside():
    loop = sampled_loop(composite_smc(phi=0.05))
    x, u = end_equilibrium(loop, [0.5, 0.3])
    np.testing.assert_allclose(loop.dynamics(0.0, x, u), x, rtol=0, atol=1e-12)
    assert x[loop.state_labels.index("arm_theta[1]")] == 0.3
    e = loop_eigen(linearized_loop(composite_smc(phi=0.05), thetaF=[0.5, 0.3]), thetaF=[0.5, 0.3])
    assert e.n_neutral == 2                                     # theta = theta_F + c, theta_f = c
    assert np.all(np.abs(e.eigenvalues) <= e.rho * (1 + 1e-12))       # (the conjugate included)


def test_map_shape_values_and_plot():
    ctrl = computed_torque(**UNTUNED_PD)
    m = margin_map(ctrl, [0.5, 1.0], [0.95, 1.0, 1.05])
    assert m.rho.shape == m.growth.shape == m.mode.shape == (2, 3)
    assert m.stable.tolist() == [[False, True, True], [False, True, True]]
    assert m.rho[1, 0] == pytest.approx(spectral_radius(ctrl, SOFT), rel=1e-12)
    np.testing.assert_allclose(m.growth, np.log(m.rho) / 1e-3)
    assert m.worst()[:2] in ((0.5, 0.95), (1.0, 0.95))
    fig = m.plot()
    ax = fig.axes[0]
    assert "EI factor" in ax.get_xlabel() and "payload factor" in ax.get_ylabel()
    assert "spectral radius" in fig.axes[1].get_ylabel()
    assert len(ax.collections) >= 2                               # the heat map and the rho = 1 line


def test_a_users_own_controller_block_is_accepted():
    """A joint PD written by hand as a python-control block (no flexctl law behind it)."""
    def out(t, x, u, params):
        e, de = u[0:2] - u[12:14], u[2:4]
        return -np.array([0.05, 0.01]) * e - np.array([0.05, 0.005]) * de

    pd = ct.nlsys(None, out, inputs=controller_inputs(2), outputs=["tau[0]", "tau[1]"], dt=1e-3, name="mine")
    m = margin_map(pd, [1.0, 1.5], [0.8, 1.2])
    assert m.stable.all()                                        # collocated PD: passive, any plant


@pytest.mark.parametrize("kwargs,match", [
    (dict(payload_factors=[], ei_factors=[1.0]), "payload_factors must be a non-empty"),
    (dict(payload_factors=[1.0], ei_factors=[np.nan]), "ei_factors must be finite and > 0, got nan"),
    (dict(payload_factors=[[1.0]], ei_factors=[1.0]), "payload_factors must be a non-empty 1-D"),
    (dict(payload_factors=[-1.0], ei_factors=[1.0]), "payload_factors must be finite and > 0, got -1.0"),
])
def test_map_validation(kwargs, match):
    with pytest.raises(ValueError, match=match):
        margin_map(computed_torque(), **kwargs)


def test_other_validation_errors():
    with pytest.raises(ValueError, match="sampled-data"):
        linearized_loop(computed_torque(dt=0.0))
    with pytest.raises(ValueError, match="eps must be a finite step > 0, got 0.0"):
        linearized_loop(computed_torque(), eps=0.0)
    with pytest.raises(ValueError, match="thetaF"):
        linearized_loop(computed_torque(), thetaF=[0.5, np.nan])
    with pytest.raises(ValueError, match="arm must be"):
        sampled_loop(computed_torque(), arm="soft")
    with pytest.raises(ValueError, match="discrete"):
        loop_eigen(ct.ss([[-1.0]], [[1.0]], [[1.0]], [[0.0]]))
