"""The benchmark command: it runs and prints a table (timings are never asserted)."""

import numpy as np
import pytest

from flexctl import bench


def test_plant_suite_prints_table(capsys):
    assert bench.main(["--repeats", "1", "--suite", "plant"]) == 0
    out = capsys.readouterr().out
    assert "| benchmark | median | target |" in out
    assert "plant rhs call" in out and " us " in out


def test_model_suite_times_both_models(capsys):
    assert bench.main(["--repeats", "1", "--suite", "model"]) == 0
    out = capsys.readouterr().out
    assert "C arm_rhs call, plain exact model, 3 links" in out and "exact / first-order cost" in out


def test_rows_and_ratios():
    row = bench.Row("x", 20.0, "us", target=25.0)
    assert row.meets_target is True
    assert bench.Row("y", 2.0, "runs/s", target=1.8, higher_is_better=True).meets_target is True
    assert bench.Row("z", 30.0, "us", target=25.0).meets_target is False
    assert bench.Row("n", 1.0, "s").meets_target is None
    table = bench.format_table([row])
    assert "0.8" in table and "yes" in table


def test_unknown_suite_is_a_user_error(capsys):
    with pytest.raises(SystemExit) as exc:
        bench.main(["--suite", "nope"])
    assert exc.value.code == 2
    assert "unknown benchmark suite 'nope'" in capsys.readouterr().err


def test_median_time_counts_calls():
    calls = []
    t = bench.median_time(lambda: calls.append(1), repeats=3, number=4)
    assert len(calls) == 1 + 3 * 4 and t >= 0


def test_engine_batch_throughput_is_runs_per_second():
    """The engine suite's per-core figure: a rate of whole simulate_batch calls (not asserted against a target)."""
    import math

    from flexctl.benchmarks.engine import batch_throughput

    rate = batch_throughput(1, nb=2, name="SMC")
    assert math.isfinite(rate) and rate > 0


def test_links_suite_times_the_two_link_arm_and_says_why_not_for_three():
    """One row per arm of the links suite: a time, or 'unavailable' with the reason (never silently absent)."""
    from flexctl.benchmarks import links

    rows = links.run(1)
    by_arm = {name: [r for r in rows if name in r.name] for name in links.ARMS}
    two = by_arm["two-link (paper, first-order)"]
    assert len(two) == 1 and two[0].unit == "ms" and 0 < two[0].value < float("inf")
    for name, found in by_arm.items():
        assert len(found) == 1, name
        assert np.isfinite(found[0].value) or found[0].note.startswith("unavailable: ")
    ratio = [r for r in rows if "three-link / two-link" in r.name]
    assert len(ratio) == int(all(np.isfinite(f[0].value) for f in by_arm.values()))
    assert all("both the exact default" in r.name for r in ratio)
