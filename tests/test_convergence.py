"""The mode-convergence study: who fails with more modes, and how fast the responses converge."""

import math

import pytest

from flexctl.convergence import mode_convergence


@pytest.fixture(scope="module")
def first_order_sta():
    return mode_convergence(models=["first_order"], controllers=["sta"], horizon=6.0)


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
    with pytest.raises(ValueError, match="horizon must be > 4 s"):
        mode_convergence(horizon=3.0)
