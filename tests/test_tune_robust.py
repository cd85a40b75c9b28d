"""The robust tuning objective: its plants, its constraints re-measured independently, its breaking sigma."""

import json
import math

import numpy as np
import pytest

from flexctl.loops import simulate_batch
from flexctl.paper import PAPER_ARM, PaperSetup
from flexctl.reference import disturbance
from flexctl.robustness import DEFAULT_BOX
from flexctl.stats import sigma_axis
from flexctl.tune import Candidate, evaluate, make_tuned_controller, tune, write_gain_sets
from flexctl.tune_robust import (PRECISION_FROM, RobustProtocol, check_plants, robust_protocol,
                                 worst_corner_count)

AXIS = sigma_axis(10.0, 300.0)
GOOD_PD = {"lam": 20.0, "K": 50.0}         # survives the two mild plants below, breaks at a finite sigma
MILD = (PAPER_ARM, PAPER_ARM.replace(mp=0.1005))   # around the tuning's nominal arm


def _protocol(plants=MILD, seeds=2, t_end=7.0):
    return RobustProtocol(tuple(plants), tuple(plants), tuple(f"p{i}" for i in range(len(plants))), seeds, t_end)


def test_default_protocol_samples_the_default_box():
    p = robust_protocol(sobol=16)
    assert len(p.plants) == 1 + 16 + 8 and len(p.corners) == 4
    # the corners are the payload x EI extremes of the box, with hubs and friction at factor 1
    mp = sorted({c.mp for c in p.corners})
    ei = sorted({(c.EI1, c.EI2) for c in p.corners})
    assert mp == pytest.approx([0.05, 0.15]) and ei == [(0.8, 0.8), (1.2, 1.2)]
    assert {c.Jh1 for c in p.corners} == {0.1}
    assert {c.coulomb1 for c in p.corners} == {DEFAULT_BOX.plant({}).coulomb1}
    # every sampled plant lies inside the box
    for q in p.plants:
        c = DEFAULT_BOX.coordinates(q)
        for a in DEFAULT_BOX.axes:
            assert a.low - 1e-12 <= c[a.name] <= a.high + 1e-12


@pytest.mark.parametrize("kwargs, match", [
    (dict(plants=(), corners=MILD, labels=()), "plants must be a non-empty"),
    (dict(plants=MILD, corners=MILD, labels=("a",)), "one label per plant"),
    (dict(plants=MILD, corners=MILD, labels=("a", "b"), seeds=0), "seeds must be an int >= 1"),
    (dict(plants=MILD, corners=MILD, labels=("a", "b"), t_end=5.0), "t_end must be > 6 s"),
])
def test_protocol_rejects_bad_input(kwargs, match):
    with pytest.raises(ValueError, match=match):
        RobustProtocol(**kwargs)


def test_constraints_are_what_an_independent_measurement_says():
    p = _protocol()
    ctrl = make_tuned_controller("pd", GOOD_PD)
    v = check_plants("pd", ctrl, p)
    s = PaperSetup(t_end=p.t_end)  # measured here with simulate_batch, not with the atlas rows check_plants reads
    b = simulate_batch(ctrl, s.T, np.zeros((2, 2, s.T.size)), arm=list(MILD))
    after = s.T >= PRECISION_FROM
    prec = np.max(np.abs(b.theta[:, after, :] - 0.5))
    assert v.feasible == (prec <= 1e-3 and not b.diverged.any()
                          and np.all(np.abs(b.tau) < np.asarray(ctrl.law.tau_max)))
    assert v.precision == pytest.approx(prec, rel=1e-12)
    assert math.isnan(v.residual)                      # CT-PD is not a vibration controller


def test_a_plant_that_breaks_the_law_makes_it_infeasible_and_is_named():
    # the sigma-tuned STA diverges at EI x 0.8 (docs/controllers.md): the verdict says so, on that plant
    from flexctl import gain_sets

    p = _protocol(plants=(PAPER_ARM, PAPER_ARM.replace(EI1=0.8, EI2=0.8)))
    v = check_plants("pd", gain_sets.controller("pd", "tuned", nominal=PAPER_ARM), p)
    assert not v.feasible and v.passed == 0.5
    assert "diverged" in v.why and "plant p1" in v.why


def test_breaking_sigma_is_the_first_level_where_a_corner_breaks():
    p = _protocol()
    c = evaluate("pd", GOOD_PD, axis=AXIS, objective="robust", protocol=p)
    assert c.feasible and c.passed == 1.0 and 0 < c.breaking_sigma < math.inf
    ctrl = make_tuned_controller("pd", GOOD_PD)
    j = AXIS.index(c.breaking_sigma)

    def worst(sigma):                       # recount independently of worst_corner_count
        s = PaperSetup(t_end=p.t_end)
        d = np.stack([disturbance(s.T, sigma, seed=k, scaling="acceleration") for _ in MILD for k in range(2)])
        b = simulate_batch(ctrl, s.T, d, arm=[q for q in MILD for _ in range(2)])
        return b.diverged.reshape(2, 2).sum(axis=1).max()

    assert 2 * worst(AXIS[j]) >= p.seeds and worst(AXIS[j]) == worst_corner_count("pd", ctrl, p, AXIS[j])
    if j > 0:
        assert 2 * worst(AXIS[j - 1]) < p.seeds


def test_infeasible_candidates_rank_by_the_plants_they_pass():
    a = Candidate("a", 1, {}, False, 0.0, math.inf, 0.0, 1, passed=0.25)
    b = Candidate("b", 1, {}, False, 0.0, 1e-2, 0.0, 1, passed=0.75)
    f = Candidate("f", 1, {}, True, 10.0, 1e-4, 0.0, 1)
    assert sorted([a, f, b], key=Candidate.score, reverse=True) == [f, b, a]


def test_robust_tuning_resumes_and_writes_the_robust_set(tmp_path, monkeypatch):
    import flexctl.gain_sets as gs

    out = tmp_path / "pd.jsonl"
    kw = dict(candidates=2, refine=1, workers=1, progress=False, axis=AXIS, objective="robust",
              protocol=_protocol())
    r = tune("pd", out=out, **kw)
    lines = out.read_text().splitlines()
    again = tune("pd", out=out, **kw)
    assert out.read_text().splitlines() == lines and again.best == r.best
    target = write_gain_sets([r], tmp_path / "sets.json")
    sets = json.loads(target.read_text())
    assert sets["pd"]["robust"]["search_point"] == r.best.gains
    assert sets["pd"]["tuned"] == gs.load_gain_sets()["pd"]["tuned"]          # the other sets are kept
    assert "robust" in sets["pd"]["robust"]["provenance"]["objective"]


def test_objective_and_controller_are_checked():
    with pytest.raises(ValueError, match="objective must be one of"):
        tune("pd", objective="fast")
    with pytest.raises(ValueError, match="for objective 'sigma'"):
        tune("lqr")                 # every registered controller has a gain box (the composite SMC too)
