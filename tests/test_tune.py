"""The tuning protocol on a small problem: it improves the objective and respects every constraint."""

import json

import numpy as np
import pytest

from flexctl.loops import simulate_batch
from flexctl.paper import PaperSetup
from flexctl.reference import disturbance
from flexctl.stats import sigma_axis
from flexctl.tune import PRECISION_LIMIT, SPACES, UNTUNED, evaluate, make_tuned_controller, tune

AXIS = sigma_axis(10.0, 300.0)          # 10 ... 384 rad/s^2, ratio 1.5
SMALL = dict(candidates=6, refine=3, seeds=3, t_end=4.5, axis=AXIS, progress=False)


@pytest.fixture(scope="module")
def small_sta(tmp_path_factory):
    out = tmp_path_factory.mktemp("tune") / "sta.jsonl"
    return tune("sta", out=out, workers=2, **SMALL), out


def _fraction(controller, gains, sigma, seeds=3, t_end=4.5):
    setup = PaperSetup(t_end=t_end)
    d = np.stack([disturbance(setup.T, sigma, seed=k, scaling="acceleration") for k in range(seeds)])
    return simulate_batch(make_tuned_controller(controller, gains), setup.T, d).diverged.mean()


def test_tuning_improves_the_objective_and_respects_the_constraints(small_sta):
    r, _ = small_sta
    assert r.best.feasible and r.best.breaking_sigma > r.untuned.breaking_sigma
    # constraints, re-measured independently of the tuner's bookkeeping
    setup = PaperSetup(t_end=4.5)
    ctrl = make_tuned_controller("sta", r.best.gains)
    b = simulate_batch(ctrl, setup.T, np.zeros((2, setup.T.size)))
    e = b.theta[0] - b.theta_d
    assert np.max(np.abs(e[setup.T >= setup.tf + 1])) <= PRECISION_LIMIT
    assert np.all(np.abs(b.tau[0]) < np.asarray(ctrl.law.tau_max))          # no sample at the limit
    for k, (lo, hi) in SPACES["sta"].items():
        assert lo * (1 - 1e-3) <= r.best.gains[k] <= hi * (1 + 1e-3)
    # the breaking sigma is what the objective says: half diverge there, fewer just below
    j = AXIS.index(r.best.breaking_sigma)
    assert _fraction("sta", r.best.gains, AXIS[j]) >= 0.5
    assert _fraction("sta", r.best.gains, AXIS[j - 1]) < 0.5


def test_tuning_resumes_without_rerunning(small_sta):
    r, out = small_sta
    lines = out.read_text().splitlines()
    again = tune("sta", out=out, workers=1, **SMALL)
    assert out.read_text().splitlines() == lines                 # nothing new evaluated
    assert again.best == r.best and again.runs == r.runs


def test_provenance_and_gain_set(small_sta):
    r, _ = small_sta
    gs = r.gain_set()
    assert set(gs["gains"]) == {"lam", "phi", "k1", "k2"}               # Levant's rule applied to L
    assert {"command", "objective", "search", "runs", "date", "seeds"} <= set(gs["provenance"])
    json.dumps(gs)


def test_infeasible_candidates_are_named():
    c = evaluate("pd", UNTUNED["pd"], seeds=2, t_end=4.5, axis=AXIS)
    assert not c.feasible and c.why.startswith("precision")


@pytest.mark.parametrize("kw,match", [({"controller": "pid"}, "controller"), ({"candidates": 0}, "candidates"),
                                      ({"t_end": 3.0}, "t_end"), ({"seeds": 1.5}, "seeds")])
def test_bad_arguments(tmp_path, kw, match):
    args = {"controller": "sta", "out": tmp_path / "x.jsonl", "progress": False, **kw}
    with pytest.raises(ValueError, match=match):
        tune(**args)
