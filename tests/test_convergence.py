"""The mode-convergence study: who fails with more modes, and how fast the responses converge."""

import math

import pytest

from flexctl.convergence import mode_convergence


@pytest.fixture(scope="module")
def first_order_sta():
    return mode_convergence(models=["first_order"], controllers=["sta"], t_end=6.0)


def test_first_order_model_fails_with_three_and_four_modes(first_order_sta):
    """The paper's move leaves the first-order model's range with 3-4 modes: the model fails, not the law."""
    by_n = {c.n_modes: c for c in first_order_sta.cases}
    assert by_n[1].completed and by_n[2].completed
    for n in (3, 4):
        assert not by_n[n].completed and by_n[n].who_failed == "model", by_n[n]
        assert 1.0 < by_n[n].t_stop < 3.0                          # during the move (tf = 3 s)
        assert max(by_n[n].max_deflection) < 0.2                   # below the 20 % range: B lost definiteness
    assert math.isnan(by_n[1].d_theta)                             # no 4-mode reference to compare with


def test_table_names_who_failed(first_order_sta):
    table = first_order_sta.table()
    assert table.count("\n") == 2 + 3 and "model (" in table and "| first-order | 4 | STA | no |" in table


def test_bad_arguments_name_the_option():
    with pytest.raises(ValueError, match="models must be in"):
        mode_convergence(models=["second_order"])
    with pytest.raises(ValueError, match="controllers must be in"):
        mode_convergence(controllers=["lqr"])
    with pytest.raises(ValueError, match=r"modes must be ints from 1 to 4, got \[0\]"):
        mode_convergence(modes=[0])
    with pytest.raises(ValueError, match="t_end must be > 4 s"):
        mode_convergence(t_end=3.0)


@pytest.fixture(scope="module")
def exact_runs():
    return mode_convergence(models=["exact"], controllers=["sta", "pd"], t_end=6.0)


def test_exact_model_completes_the_move_with_every_mode_count(exact_runs):
    """No model-validity stop below 20 % deflection: the exact B never loses positive definiteness."""
    sta = {c.n_modes: c for c in exact_runs.cases if c.controller == "sta"}
    assert all(c.completed for c in sta.values()), [c for c in sta.values() if not c.completed]
    # the paper's move deflects link 0 by 15 % of its length, with 1 mode as with 4
    assert all(0.14 < c.max_deflection[0] < 0.16 for c in sta.values())
    # convergence of the tip deflection towards the 4-mode run: 1 mm with 1-2 modes, less with 3
    assert sta[3].d_tip < sta[1].d_tip < 2e-3 and sta[4].d_tip == 0.0


def test_a_stop_that_vanishes_at_a_quarter_of_ts_is_the_sampling(exact_runs):
    """CT-PD with 4 modes per link grows to the 20 % range after the move at Ts = 1 ms, and completes at Ts / 4."""
    pd4 = next(c for c in exact_runs.cases if c.controller == "pd" and c.n_modes == 4)
    assert not pd4.completed and pd4.who_failed == "model" and pd4.t_stop > 3.0
    assert pd4.quarter_ts is True and pd4.verdict == "controller (sampling)"
    assert "controller (sampling)" in exact_runs.table()


def test_first_order_stops_do_not_vanish_at_a_quarter_of_ts(first_order_sta):
    by_n = {c.n_modes: c for c in first_order_sta.cases}
    assert by_n[3].quarter_ts is False and by_n[3].verdict == "model"
