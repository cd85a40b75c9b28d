"""Tests of the controller blocks and their shared pieces."""

import numpy as np
import pytest
import control as ct

from flexctl import ArmParameters, FlexibleArm
from flexctl.controllers import (EquivalentControl, levant_gains, moreno_osorio_k2, nf_smc, smc,
                                 smc_gain, sta_bound_gains, super_twisting)
from flexctl.controllers.block import controller_inputs
from flexctl.controllers.fuzzy_gain import fuzzy_gain
from flexctl.controllers.neuro_fuzzy import rule_features

RNG = np.random.default_rng(0)


def _random_states(n, scale=0.02):
    q = RNG.normal(0, scale, (n, 6))
    q[:, :2] = RNG.uniform(-1, 1, (n, 2))
    return q, RNG.normal(0, 0.5, (n, 6))


FACTORIES = {
    "smc": lambda **k: smc(phi=0.05, **k),
    "sta": lambda **k: super_twisting(phi=0.05, **k),
    "sta_saturated": lambda **k: super_twisting(form="saturated", phi=0.05, **k),
    "nfsmc": lambda **k: nf_smc(**k),
}


# --------------------------------------------------------------- shared pieces
def test_the_laws_model_is_the_nominal_arm_and_runs_its_equations_on_batches():
    arm = FlexibleArm(ArmParameters(viscous1=0.1, coulomb2=0.05))
    ec = EquivalentControl(arm)
    assert ec.model is arm                  # no batched copy of the arm: FlexibleArm itself
    q, dq = _random_states(5)
    u = RNG.normal(0, 0.3, (5, 2))
    for i in range(5):
        np.testing.assert_allclose(arm.mass_matrix(q)[i], arm.mass_matrix(q[i]), rtol=1e-13, atol=1e-15)
        np.testing.assert_allclose(arm.bias_forces(q, dq)[i], arm.bias_forces(q[i], dq[i]), rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(arm.accel(q, dq, u)[i], arm.forward_dynamics(q[i], dq[i], u[i]),
                                   rtol=1e-9, atol=1e-9)


def test_reduced_equivalent_control_imposes_the_joint_acceleration():
    # tau = M_r a + h_r is the exact partial feedback linearization: theta'' = a.
    arm = FlexibleArm()
    ec = EquivalentControl(variant="reduced")
    q, dq = _random_states(4)
    a = RNG.normal(0, 2.0, (4, 2))
    tau = ec.torque(q, dq, a)
    for i in range(4):
        np.testing.assert_allclose(arm.forward_dynamics(q[i], dq[i], tau[i])[:2], a[i], rtol=1e-7, atol=1e-7)


def test_rigid_block_inertia_exceeds_reduced_inertia():
    q, dq = np.zeros((1, 6)), np.zeros((1, 6))
    Mr = EquivalentControl(variant="reduced").inertia(q, dq)[0]
    Mb = EquivalentControl(variant="rigid").inertia(q, dq)[0]
    np.testing.assert_allclose(Mb, FlexibleArm().mass_matrix(np.zeros(6))[:2, :2])
    assert np.all(np.linalg.eigvalsh(Mr) > 0)
    assert np.all(np.linalg.eigvalsh(Mb - Mr) > 0)        # Schur complement is smaller
    assert Mb[1, 1] / Mr[1, 1] > 300                        # joint 2: ~0.134 vs ~2.3e-4 kg m^2


def test_nominal_parameters_change_the_equivalent_control():
    q, dq = np.zeros((1, 6)), np.zeros((1, 6))
    a = np.array([[1.0, 0.0]])
    light = EquivalentControl(ArmParameters(mp=0.1)).torque(q, dq, a)
    heavy = EquivalentControl(ArmParameters(mp=0.5)).torque(q, dq, a)
    assert heavy[0, 0] > light[0, 0]


def _rule_by_rule(s, k_max, phi, singletons):
    # Mamdani-style inference written out: fuzzify s/phi with five triangles of half-width
    # 1/2 (shoulders at the ends), fire "IF s is X THEN k is X", centre of gravity.
    r = np.clip(s / phi, -1.0, 1.0)
    out = np.empty_like(s)
    for idx in np.ndindex(s.shape):
        mu = [max(0.0, 1.0 - abs(r[idx] - c) / 0.5) for c in (-1.0, -0.5, 0.0, 0.5, 1.0)]
        out[idx] = k_max[idx[-1]] * sum(m * y for m, y in zip(mu, singletons)) / sum(mu)
    return out


@pytest.mark.parametrize("singletons", [(-1, -0.5, 0, 0.5, 1), (-1, -0.8, 0, 0.8, 1), (-1, -0.2, 0, 0.2, 1)])
def test_fuzzy_gain_is_the_five_rule_inference(singletons):
    s = np.linspace(-0.08, 0.08, 161)[:, None].repeat(2, axis=1)
    k, phi = np.array([2.0, 3.0]), np.array([0.05, 0.03])
    np.testing.assert_allclose(fuzzy_gain(s, k, phi, np.array(singletons, float)),
                               _rule_by_rule(s, k, phi, singletons), rtol=1e-12, atol=1e-14)


def test_fuzzy_gain_is_odd_monotone_and_saturates():
    s = np.linspace(-0.2, 0.2, 401)[:, None].repeat(2, axis=1)
    k = fuzzy_gain(s, np.array([2.0, 3.0]), np.array([0.05, 0.05]))
    np.testing.assert_allclose(k, -k[::-1], atol=1e-15)
    assert np.all(np.diff(k, axis=0) >= 0)
    np.testing.assert_allclose(k[0], [-2.0, -3.0]) and np.testing.assert_allclose(k[-1], [2.0, 3.0])
    # uniform singletons: the five-rule base is exactly the boundary layer k sat(s/phi)
    np.testing.assert_allclose(k, np.array([2.0, 3.0]) * np.clip(s / 0.05, -1, 1), atol=1e-14)
    steep = fuzzy_gain(s, np.array([2.0, 2.0]), np.array([0.05, 0.05]),
                       np.array([-1, -0.8, 0, 0.8, 1.0]))
    assert steep[220, 0] > 2.0 * (s[220, 0] / 0.05)         # steeper than sat near s = 0


def test_network_layers():
    x = RNG.normal(0, 1, (50, 2))
    Z = rule_features(x, np.array([0.5, 0.5]))
    assert Z.shape == (50, 9)
    V = np.log((1 + Z) / (1 - Z))                        # invert layer 4 (bipolar sigmoid)
    np.testing.assert_allclose(V.sum(axis=1), 1.0, rtol=1e-12)   # layer 3 normalization
    assert np.all(Z >= 0) and np.all(Z <= np.tanh(0.5) + 1e-15)


def test_gain_helpers():
    k1, k2 = levant_gains([4.0, 9.0])
    np.testing.assert_allclose(k1, [3.0, 4.5]) and np.testing.assert_allclose(k2, [4.4, 9.9])
    assert np.all(moreno_osorio_k2(4.0, k1) > 3 * 4.0)
    Phi, Gm, GM = 2.0, 3.0, 5.0
    W, lam = sta_bound_gains(Phi, Gm, GM, margin=4.0)
    assert W > Phi / Gm                                              # eq. 12
    assert lam**2 == pytest.approx(4 * Phi * GM * (W + Phi) / (Gm**3 * (W - Phi)))   # eq. 13
    np.testing.assert_allclose(smc_gain([1.0, 2.0], 2.0), [2.0, 4.0])


@pytest.mark.parametrize("call, field", [
    (lambda: levant_gains(-1.0), "L"), (lambda: sta_bound_gains(-1.0, 1.0, 1.0), "Phi"),
    (lambda: sta_bound_gains(1.0, 2.0, 1.0), "Gamma_m"),
    (lambda: sta_bound_gains(1.0, 1.0, 1.0, 1.0), "margin"),
    (lambda: smc_gain(-1.0), "bound"),
])
def test_gain_helpers_reject_bad_input(call, field):
    with pytest.raises(ValueError, match=field):
        call()


# ------------------------------------------------------------ block contract
@pytest.mark.parametrize("kind", FACTORIES)
@pytest.mark.parametrize("dt", [0.0, 1e-3])
def test_block_contract(kind, dt):
    blk = FACTORIES[kind](dt=dt, name="c1")
    assert blk.input_labels == controller_inputs(2)
    assert blk.output_labels == ["tau[0]", "tau[1]", "s[0]", "s[1]"]
    assert blk.dt == dt
    assert blk.params and all(k.startswith("c1_") for k in blk.params)
    x = RNG.normal(0, 0.1, blk.nstates)
    u_a, u_b = RNG.normal(0, 0.1, blk.ninputs), RNG.normal(0, 0.1, blk.ninputs)
    y_a = blk.outfcn(0.0, x, u_a, blk.params).copy()
    y_zero = blk.outfcn(0.0, x, np.zeros(blk.ninputs), blk.params)
    assert np.all(np.isfinite(y_zero))
    blk.outfcn(0.0, x, u_b, blk.params)
    np.testing.assert_array_equal(blk.outfcn(0.0, x, u_a, blk.params), y_a)   # pure
    np.testing.assert_array_equal(blk.outfcn(5.0, x, u_a, dict(blk.params)), y_a)


@pytest.mark.parametrize("kind", FACTORIES)
def test_zero_trial_inputs_give_the_general_result(kind):
    # python-control's first pass uses all-zero inputs; the block shortcuts the constant
    # signals for that case, which must agree with the general evaluation.
    from flexctl.controllers.block import Signals
    blk = FACTORIES[kind](dt=1e-3)
    x = RNG.normal(0, 0.1, blk.nstates)
    y = blk.outfcn(0.0, x, np.zeros(blk.ninputs), blk.params)
    sig = Signals.from_inputs(np.zeros((1, blk.ninputs)), 4)
    tau, s, rate = blk.law.evaluate(x[None], sig, blk.law.defaults)
    np.testing.assert_allclose(y, np.concatenate((tau[0], s[0])), rtol=1e-14, atol=1e-15)
    if blk.nstates:
        np.testing.assert_allclose(blk.updfcn(0.0, x, np.zeros(blk.ninputs), blk.params),
                                   x + 1e-3 * rate[0], rtol=1e-14, atol=1e-15)


@pytest.mark.parametrize("kind", FACTORIES)
def test_smooth_block_linearizes_with_names(kind):
    blk = FACTORIES[kind]()
    x0 = np.zeros(blk.nstates)
    u0 = np.zeros(blk.ninputs)
    lin = ct.linearize(blk, x0, u0, copy_names=True)
    assert lin.input_labels == blk.input_labels and lin.output_labels == blk.output_labels
    assert lin.state_labels == blk.state_labels
    D = lin.D
    assert np.all(np.isfinite(D))
    # d s_i / d theta_i = lambda (eq. 6); ds / d theta_d = -lambda
    i_th, i_thd = blk.input_labels.index("theta[0]"), blk.input_labels.index("theta_d[0]")
    lam = blk.params[f"{blk.name}_lam"][0]
    assert D[2, i_th] == pytest.approx(lam, rel=1e-5) and D[2, i_thd] == pytest.approx(-lam, rel=1e-5)


def test_params_override_gains_at_simulation_time():
    blk = smc(kc=0.0, phi=0.1)
    u = np.zeros(blk.ninputs)
    u[0] = 0.01                                            # theta[0] error -> s[0] = 0.05
    y0 = blk.outfcn(0.0, np.zeros(0), u, blk.params).copy()
    y1 = blk.outfcn(0.0, np.zeros(0), u, {**blk.params, "smc_kc": np.array([5.0, 5.0])})
    assert y1[0] < y0[0]                                   # stronger push back on joint 1
    with pytest.raises(ValueError, match="kc"):
        blk.outfcn(0.0, np.zeros(0), u, {**blk.params, "smc_kc": -1.0})


def test_nf_smc_adaptation_law_sign():
    # T' = -gamma s Z^T: the state rate of the continuous block for a positive s[0]
    blk = nf_smc(gamma=10.0, name="nf", dt=0)
    u = np.zeros(blk.ninputs)
    u[0] = 0.01
    dT = blk.updfcn(0.0, np.zeros(18), u, blk.params).reshape(2, 9)
    s0 = blk.outfcn(0.0, np.zeros(18), u, blk.params)[2]
    Z = rule_features(np.array([[s0, 0.0]]), np.array([0.5, 0.5]))[0]
    np.testing.assert_allclose(dT[0], -10.0 * s0 * Z, rtol=1e-12)
    np.testing.assert_allclose(dT[1], 0.0, atol=1e-15)


@pytest.mark.parametrize("call, field", [
    (lambda: smc(kc=-1.0), "kc"), (lambda: smc(lam=0.0), "lam"), (lambda: smc(K=[1.0, -1.0]), "K"),
    (lambda: smc(phi=np.nan), "phi"), (lambda: smc(lam=[1.0, 2.0, 3.0]), "lam"),
    (lambda: smc(dt=-1e-3), "dt"), (lambda: smc(dt=np.nan), "dt"),
    (lambda: smc(decoupling="magic"), "decoupling"),
    (lambda: super_twisting(k1=-1.0), "k1"), (lambda: super_twisting(k2=-1.0), "k2"),
    (lambda: super_twisting(form="third"), "form"), (lambda: super_twisting(kc=1.0), "kc"),
    (lambda: super_twisting(form="saturated", v_max=0.0), "v_max"),
    (lambda: super_twisting(form="saturated", rho=2.0), "rho"),
    (lambda: nf_smc(gamma=-1.0), "gamma"), (lambda: nf_smc(spread=0.0), "spread"),
    (lambda: nf_smc(inputs="tip"), "inputs"), (lambda: nf_smc(kf=[1.0, np.nan]), "kf"),
    (lambda: nf_smc(singletons=[1, 2, 3]), "singletons"), (lambda: nf_smc(name="not valid"), "name"),
])
def test_bad_input_raises_value_error_naming_the_field(call, field):
    with pytest.raises(ValueError, match=field):
        call()


def test_factories_default_to_the_papers_1_khz_sampled_data_block():
    for make in (smc, super_twisting, nf_smc):
        assert make().dt == 1e-3


@pytest.mark.parametrize("make,hard", [
    (lambda: smc(dt=0), True), (lambda: smc(dt=0, phi=0.05), False), (lambda: smc(dt=0, kc=0.0), False),
    (lambda: super_twisting(dt=0), True), (lambda: super_twisting(dt=0, phi=0.01), False),
    (lambda: super_twisting(form="saturated", dt=0), True), (lambda: nf_smc(dt=0), False),
])
def test_continuous_hard_sign_block_warns(make, hard):
    import warnings
    from flexctl.controllers.block import HardSwitchWarning

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        make()
    msgs = [str(w.message) for w in caught if issubclass(w.category, HardSwitchWarning)]
    assert bool(msgs) == hard
    if hard:
        assert "dt=1e-3" in msgs[0] and "phi > 0" in msgs[0]


# ------------------------------------------------------------------ blocks copy their law
def _one_step(block, x, u):
    """The block's outputs and next state at (x, u) with its default params."""
    return block.output(0.0, x, u), block.dynamics(0.0, x, u)


def test_two_blocks_from_one_law_do_not_interfere():
    from flexctl.controllers.block import ControllerBlock, controller_block
    from flexctl.controllers.super_twisting import STALaw

    law = STALaw(phi=0.05)
    sampled = controller_block(law, "fast", dt=1e-3)             # mid-sample prediction Ts/2
    continuous = controller_block(law, "slow", dt=0.0)            # no prediction
    assert law.prediction == 0.0 and sampled.law is not law and continuous.law is not law
    assert (sampled.law.prediction, continuous.law.prediction) == (5e-4, 0.0)
    assert isinstance(sampled, ControllerBlock) and isinstance(sampled, ct.NonlinearIOSystem)
    # The prediction acts on the torque through q + prediction q': a moving arm tells them apart,
    # and building the continuous block after the sampled one did not change the sampled one's torque.
    x, u = np.zeros(sampled.nstates), np.zeros(sampled.ninputs)
    u[sampled.input_index["dtheta[1]"]] = 0.5
    u[sampled.input_index["ddelta[0]"]] = 2.0
    alone = controller_block(STALaw(phi=0.05), "fast", dt=1e-3)
    np.testing.assert_array_equal(sampled.output(0.0, x, u), alone.output(0.0, x, u))
    assert not np.array_equal(sampled.output(0.0, x, u)[:2], continuous.output(0.0, x, u)[:2])


@pytest.mark.parametrize("how", ["copy", "deepcopy", "ct_copy"])
def test_copies_keep_the_law_and_options(how):
    import copy

    blk = super_twisting(phi=0.05, dt=1e-3, midpoint=False)
    if how == "copy":
        twin = copy.copy(blk)
    elif how == "deepcopy":
        twin = copy.deepcopy(blk)
    else:       # python-control's copy (deepcopy + a new name), what interconnect does to a repeated block
        twin = blk.copy(name="sta2")
    assert (twin.midpoint, twin.backend, twin.law.prediction) == (False, "python", 0.0)
    assert type(twin.law) is type(blk.law) and twin.law.defaults.keys() == blk.law.defaults.keys()
    assert (twin.law is blk.law) == (how == "copy")
    # The copy evaluates the law its .law returns: same numbers as the original.
    x = np.zeros(blk.nstates)
    x[0] = 0.01
    u = np.zeros(blk.ninputs)
    u[blk.input_index["theta_d[0]"]] = 0.1
    for a, b in zip(_one_step(twin, x, u), _one_step(blk, x, u)):
        np.testing.assert_array_equal(a, b)
    assert twin._ev.law is twin.law


def test_controller_block_law_is_read_only_and_checked():
    from flexctl.controllers.block import controller_block

    blk = smc()
    with pytest.raises(AttributeError):
        blk.law = blk.law
    with pytest.raises(ValueError, match="law must be a ControlLaw, got dict"):
        controller_block({}, "x")
