"""The comparison: ablation switches, baselines, the torque limit, and the docs' tables."""

from pathlib import Path

import numpy as np
import pytest

from flexctl.comparison import (VARIANTS, breaking_markdown, generated_block, run_comparison, table1_markdown,
                                variants, verdict)
from flexctl.controllers import computed_torque, nf_smc, smc
from flexctl.controllers.block import Signals
from flexctl.loops import simulate_batch
from flexctl.paper import PaperSetup
from flexctl.reference import disturbance

ROOT = Path(__file__).resolve().parents[1]
RNG = np.random.default_rng(3)


def _point(nq=6):
    q = RNG.normal(0, 0.3, (1, nq))
    q[:, 2:] *= 5e-3
    dq = RNG.normal(0, 1.0, (1, nq))
    dq[:, 2:] *= 5e-2
    r = RNG.normal(0, 0.3, (1, 6))
    return Signals(q, dq, r[:, :2], r[:, 2:4], r[:, 4:])


def test_network_off_changes_only_the_adaptation():
    on, off = nf_smc().law, nf_smc(gamma=0.0).law
    for _ in range(10):
        sig, z = _point(), RNG.normal(0, 1, (1, 18))
        t1, s1, r1 = on.evaluate(z, sig, on.defaults)
        t0, s0, r0 = off.evaluate(z, sig, off.defaults)
        np.testing.assert_array_equal(t0, t1)          # same torque for the same weights
        np.testing.assert_array_equal(s0, s1)
        assert np.all(r0 == 0) and np.any(r1 != 0)     # only T' differs: frozen weights


def test_fuzzy_gain_off_removes_exactly_the_fuzzy_term():
    from flexctl.controllers.fuzzy_gain import fuzzy_gain

    on, off = nf_smc(tau_max=None).law, nf_smc(kf=0.0, tau_max=None).law
    for _ in range(10):
        sig, z = _point(), RNG.normal(0, 1, (1, 18))
        t1, s1, r1 = on.evaluate(z, sig, on.defaults)
        t0, s0, r0 = off.evaluate(z, sig, off.defaults)
        M = on.ec.inertia(sig.q + on.prediction * sig.dq, sig.dq)[0]
        kf = fuzzy_gain(s1, on.defaults["kf"], on.defaults["phi_f"], on.singletons)[0]
        np.testing.assert_allclose(t0[0] - t1[0], M @ kf, rtol=1e-9, atol=1e-13)
        np.testing.assert_array_equal(r0, r1)
        np.testing.assert_array_equal(s0, s1)


@pytest.mark.parametrize("make", [lambda **k: smc(phi=0.05, **k), lambda **k: nf_smc(**k),
                                  lambda **k: computed_torque(**k)])
def test_midpoint_switch_moves_only_the_equivalent_control_point(make):
    on, off = make(tau_max=None).law, make(midpoint=False, tau_max=None).law
    assert on.prediction == 5e-4 and off.prediction == 0.0
    sig = _point()
    z = np.zeros((1, len(on.state_names)))
    t1, s1, r1 = on.evaluate(z, sig, on.defaults)
    t0, s0, r0 = off.evaluate(z, sig, off.defaults)
    np.testing.assert_array_equal(s0, s1)
    np.testing.assert_array_equal(r0, r1)
    assert np.any(t0 != t1)
    still = Signals(sig.q, np.zeros_like(sig.dq), sig.theta_d, sig.dtheta_d, sig.ddtheta_d)   # q' = 0: no shift
    np.testing.assert_array_equal(on.evaluate(z, still, on.defaults)[0], off.evaluate(z, still, off.defaults)[0])


def test_bl_smc_equals_nf_smc_with_the_network_off():
    """With the default singletons, NF-SMC (gamma = 0) is exactly the boundary-layer SMC."""
    setup = PaperSetup(t_end=4.5)
    d = np.stack([disturbance(setup.T, 20.0, seed=k, scaling="acceleration") for k in range(2)])
    bl = [v for v in VARIANTS if v.name.startswith("BL-SMC")][0].block("tuned")
    nf = variants(["NF-SMC, network off (gamma = 0)"])[0].block("tuned")
    a, b = simulate_batch(bl, setup.T, d), simulate_batch(nf, setup.T, d)
    np.testing.assert_allclose(a.theta, b.theta, rtol=0, atol=1e-12)


def test_configurations_set_the_limit_and_the_gains():
    sta = variants(["STA"])[0]
    assert np.all(np.isinf(sta.block("tuned").law.tau_max))
    assert sta.block("tuned+limit").law.tau_max.tolist() == [2.0, 0.8]
    assert sta.block("untuned").params["sta_lam"].tolist() == [5.0, 5.0]
    assert sta.block("tuned").params["sta_lam"][0] > 5.0


@pytest.mark.needs_cc
def test_the_torque_limit_is_never_exceeded_on_the_engine():
    setup = PaperSetup()
    d = np.stack([disturbance(setup.T, 120.0, seed=k, scaling="acceleration") for k in range(3)])
    b = simulate_batch(variants(["CT-PD"])[0].block("tuned+limit"), setup.T, d)
    assert np.nanmax(np.abs(b.tau[..., 0])) <= 2.0 and np.nanmax(np.abs(b.tau[..., 1])) <= 0.8
    assert np.nanmax(np.abs(b.tau[..., 0])) == pytest.approx(2.0)


def test_docs_tables_are_the_ones_the_demo_writes():
    """Recompute the tuned rows of the main controllers as the demo does; they stand in docs/results.md."""
    names = ["STA", "NF-SMC", "SMC", "CT-PD"]
    breaks, t1 = run_comparison(("tuned",), names, workers=2)
    docs = (ROOT / "docs" / "results.md").read_text()
    block = generated_block(docs, "breaking_sigma.md")
    for line in breaking_markdown(breaks).splitlines()[4:]:
        assert line in block, line
    t1_block = generated_block(docs, "table1.md")
    for line in table1_markdown(t1).splitlines():
        if line.startswith("| ") and " tuned |" in line:
            assert line in t1_block, line
    v = generated_block((ROOT / "docs" / "controllers.md").read_text(), "verdict.md")
    assert v.count("**") >= 2 * len(verdict(breaks)) - 2
