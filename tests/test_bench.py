"""The benchmark command: it runs and prints a table (timings are never asserted)."""

from types import SimpleNamespace

import numpy as np
import pytest

from flexctl import bench


def test_plant_suite_prints_table(plant_bench, monkeypatch, capsys):
    """The plant suite's rows (run once per session, shared with test_cli) as `main` prints them."""
    monkeypatch.setattr(bench, "run_suites", plant_bench.replay)
    assert bench.main(["--repeats", "1", "--suite", "plant"]) == 0
    assert plant_bench.calls == [(["plant"], 1)]
    out = capsys.readouterr().out
    assert out.splitlines()[0] == "running suite plant ..."
    table = _table(out)
    assert list(table) == ["plant rhs call (python-control _rhs)", "plant rhs call (updfcn direct)",
                           "10 s free vibration, input_output_response rtol 1e-8"]
    for name in list(table)[:2]:         # target 25 us; ratio to 3 significant digits of a 4-digit value
        median, target, ratio, met, _ = table[name]
        us = _value(median, "us")
        assert np.isfinite(us) and us > 0 and target == "<= 25 us"
        assert float(ratio) == pytest.approx(us / 25.0, rel=5.5e-3) and met == ("yes" if us <= 25.0 else "NO")
    median, *rest = table["10 s free vibration, input_output_response rtol 1e-8"]
    assert _value(median, "s") > 0 and rest == ["-", "-", "-", "RK45, 1001 points"]


def _table(out: str) -> dict[str, list[str]]:
    """The printed Markdown table: row name -> its other cells (median, target, ratio, met, note)."""
    lines = [ln for ln in out.splitlines() if ln.startswith("|")]
    assert lines[:2] == ["| benchmark | median | target | ratio to target | met | note |",
                         "|---|---|---|---|---|---|"], lines[:2]
    cells = [[c.strip() for c in ln.strip("|").split("|")] for ln in lines[2:]]
    assert all(len(c) == 6 for c in cells), cells
    table = {c[0]: c[1:] for c in cells}
    assert len(table) == len(cells)                                  # no row printed twice
    return table


def _value(cell: str, unit: str) -> float:
    number, got = cell.split(" ", 1)
    assert got == unit, (cell, unit)
    return float(number)


@pytest.mark.needs_cc
def test_model_suite_times_both_models(capsys):
    assert bench.main(["--repeats", "1", "--suite", "model"]) == 0
    table = _table(capsys.readouterr().out)
    first = "C arm_rhs call, first-order model, 2 links x 2 modes"
    times = {name: _value(cells[0], "ns") for name, cells in table.items() if name.startswith("C arm_rhs call")}
    assert len(times) == 6 and "C arm_rhs call, plain exact model, 3 links x 2 modes" in times
    assert all(np.isfinite(v) and v > 0 for v in times.values()), times
    assert table[first][4].startswith("load avg ")
    # each ratio row is the quotient of the medians printed above it: both printed to 4 significant
    # digits (relative rounding <= 5e-4 each), so the quotient of the printed values agrees to 1.5e-3
    ratios = {"plain exact / first-order cost, 2 links x 2 modes": "plain exact model, 2 links x 2 modes",
              "exact + fs / first-order cost, 2 links x 2 modes": "exact + foreshortening, 2 links x 2 modes",
              "exact + fs + curv / first-order cost, 2 links x 2 modes":
                  "exact + foreshortening + curvature (the default), 2 links x 2 modes"}
    assert sorted(n for n in table if not n.startswith("C arm_rhs call")) == sorted(ratios)
    for name, over in ratios.items():
        ratio = _value(table[name][0], "x")
        assert ratio == pytest.approx(times[f"C arm_rhs call, {over}"] / times[first], rel=1.5e-3), name
        assert table[name][4] == "same run, cases interleaved"
    # the one row with a target (issue 16: at most 1.5 x): its ratio to target and verdict agree
    cells = table["plain exact / first-order cost, 2 links x 2 modes"]
    ratio = _value(cells[0], "x")
    # "ratio to target" is printed to 3 significant digits (relative rounding <= 5e-3), of a value
    # printed to 4 (<= 5e-4): the two agree to 5.5e-3
    assert cells[1] == "<= 1.5 x" and float(cells[2]) == pytest.approx(ratio / 1.5, rel=5.5e-3)
    assert cells[3] == ("yes" if float(cells[2]) <= 1 else "NO")
    assert all(table[n][1:4] == ["-", "-", "-"] for n in table if n != "plain exact / first-order cost, 2 links x 2 modes")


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


def test_median_time_is_the_median_per_call_after_one_warm_up(monkeypatch):
    """On a fake clock whose every call of `fn` costs a known time: the warm-up is not timed, each
    repeat is divided by `number`, and the middle repeat (not the mean) is returned."""
    clock = [0.0]
    cost = iter([100.0] + [1.0] * 4 + [7.0] * 4 + [2.0] * 4)       # warm-up, then 3 repeats x 4 calls

    def fn():
        clock[0] += next(cost)

    monkeypatch.setattr(bench, "time", SimpleNamespace(perf_counter=lambda: clock[0]))
    assert bench.median_time(fn, repeats=3, number=4) == 2.0          # mean would be 3.33, with warm-up 11.67
    assert next(cost, None) is None                                   # 1 + 3 x 4 calls, no more


@pytest.mark.needs_cc
def test_engine_batch_throughput_is_runs_per_second():
    """The engine suite's per-core figure: a rate of whole simulate_batch calls (not asserted against a target)."""
    import math

    from flexctl.benchmarks.engine import batch_throughput

    rate = batch_throughput(1, nb=2, name="SMC")
    assert math.isfinite(rate) and rate > 0


@pytest.mark.needs_cc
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
