"""The progress bar and the demo's time-left estimate, on a fake clock."""

import io
import json

import numpy as np
import pytest

from flexctl.paper import REPRODUCE_STAGES
from flexctl.progress import Progress
from flexctl.runner import DEMO_STAGE_SECONDS, DEMO_STAGES, TIMINGS_FILE, demo_weights, write_timings


class Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def _etas(true_durations, weights):
    """The ETA shown after each stage, and the true time left then."""
    clock = Clock()
    bar = Progress(len(true_durations), "demo", stream=io.StringIO(), weights=weights, clock=clock)
    shown, left = [], []
    for k, d in enumerate(true_durations):
        clock.t += d
        bar.advance(note=f"stage {k}")
        shown.append(bar.eta())
        left.append(sum(true_durations[k + 1:]))
    return np.array(shown[:-1]), np.array(left[:-1]), bar


def test_demo_stages_extend_the_reproduction_stages():
    assert DEMO_STAGES[:len(REPRODUCE_STAGES)] == REPRODUCE_STAGES
    assert all(len(v) == len(DEMO_STAGES) for v in DEMO_STAGE_SECONDS.values())


@pytest.mark.parametrize("quick", [False, True])
@pytest.mark.parametrize("slowdown", [0.5, 1.0, 3.0])
def test_eta_is_within_a_factor_of_two_of_the_time_left_at_every_stage(quick, slowdown):
    """A machine `slowdown` times slower than the one that measured the defaults, and each stage off by
    up to 40 % on its own (seeded): the estimate after every stage is within 2x of the true time left."""
    rng = np.random.default_rng(7)
    base = np.array(DEMO_STAGE_SECONDS[quick])
    for _ in range(20):
        true = base * slowdown * rng.uniform(0.6, 1.4, base.size)
        shown, left, _ = _etas(list(true), demo_weights("/nonexistent", quick))
        ratio = shown / left
        assert np.all((ratio > 0.5) & (ratio < 2.0)), ratio


def test_equal_items_estimate_is_unchanged_and_fails_for_the_demo():
    """Without weights the estimate is the mean item time (the sweep's runs), which for the demo's long
    last stage is far too short: the reason for the weights."""
    true = list(DEMO_STAGE_SECONDS[False])
    shown, left, bar = _etas(true, None)
    k = len(true) - 2                                  # before the controller comparison
    assert shown[k] == pytest.approx(sum(true[:k + 1]) / (k + 1))
    assert shown[k] / left[k] < 0.5
    assert bar.durations == pytest.approx(true)


def test_timings_of_a_previous_run_are_the_next_runs_weights(tmp_path):
    measured = [float(k + 1) for k in range(len(DEMO_STAGES))]
    path = write_timings(tmp_path, False, measured)
    assert path.name == TIMINGS_FILE
    rec = json.loads(path.read_text())
    assert [n for n, _ in rec["stages"]] == list(DEMO_STAGES) and "cores" in rec["machine"]
    assert demo_weights(tmp_path, False) == measured
    assert demo_weights(tmp_path, True) == list(DEMO_STAGE_SECONDS[True])      # a quick run: its own defaults
    (tmp_path / TIMINGS_FILE).write_text("{broken")
    assert demo_weights(tmp_path, False) == list(DEMO_STAGE_SECONDS[False])


def test_bad_weights_are_refused():
    with pytest.raises(ValueError, match="weights"):
        Progress(3, weights=[1.0, 0.0, 1.0])
    with pytest.raises(ValueError, match="weights"):
        Progress(3, weights=[1.0, 1.0])
