"""The verdict on both axes: its numbers re-measured independently, its missing sets, its files."""

import numpy as np
import pytest

from flexctl import gain_sets
from flexctl.loops import simulate_batch
from flexctl.paper import PaperSetup
from flexctl.robustness import DEFAULT_BOX, Plants
from flexctl.robustness.verdict import box_sample, two_axis_rows, write_two_axes

AXIS = (20.0, 120.0, 720.0)


@pytest.fixture(scope="module")
def pd_row():
    plants = Plants([DEFAULT_BOX.plant({}), DEFAULT_BOX.plant({"payload": 1.5, "EI0": 1.2, "EI1": 1.2})],
                    [DEFAULT_BOX.coordinates(DEFAULT_BOX.plant({}))] * 2)
    return two_axis_rows(["pd"], ["untuned"], seeds=2, t_end=7.0, axis=AXIS, plants=plants)[0], plants


def test_box_sample_is_sobol_plus_every_corner():
    s = box_sample(sobol=8)
    assert len(s.params) == 8 + 2 ** len(DEFAULT_BOX.axes)
    assert s.params[8:] == DEFAULT_BOX.corners().params


def test_box_fraction_is_what_the_plants_do(pd_row):
    row, plants = pd_row
    s = PaperSetup(t_end=7.0)
    b = simulate_batch(gain_sets.controller("pd", "untuned"), s.T, np.zeros((2, 2, s.T.size)), arm=plants.params)
    after = s.T >= 6.0
    ok = [not b.diverged[i] and np.max(np.abs(b.theta[i][after] - 0.5)) <= 1e-3 for i in range(2)]
    assert row.box_runs == 2 and row.box_fraction == pytest.approx(np.mean(ok))
    assert sum(row.failed.values()) == int(b.diverged.sum())


def test_worst_corner_breaking_sigma_is_the_smallest_corner(pd_row):
    from flexctl.comparison import SigmaRunner, bracket

    row, _ = pd_row
    block = gain_sets.controller("pd", "untuned")
    values = []
    for corner in DEFAULT_BOX.corners(["payload", "EI"]).params:
        run = SigmaRunner(block, 2, 7.0, arm=corner)
        values.append(0.0 if 2 * run.count(0.0) >= 2 else bracket(run, AXIS).value)
    assert row.worst.value == min(values)


def test_a_missing_gain_set_is_a_row_that_says_so(tmp_path):
    rows = two_axis_rows(["composite"], ["tuned"], seeds=1, t_end=7.0, axis=AXIS, plants=box_sample(sobol=1))
    assert rows[0].missing == "no 'tuned' gain set shipped"
    paths = write_two_axes(tmp_path, rows)
    assert "composite SMC | tuned | – | – | – | not run" in paths["two_axes.md"].read_text()
    assert paths["two_axes.csv"].read_text().splitlines()[1].endswith("no 'tuned' gain set shipped")


def test_bad_input_is_named():
    with pytest.raises(ValueError, match="unshaped key"):
        two_axis_rows(["sta+zvd"])
    with pytest.raises(ValueError, match="seeds must be an int >= 1"):
        two_axis_rows(["pd"], seeds=0)
