"""Sweeps: streaming rows, kill-and-resume, executors, summaries."""

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

from flexctl.sweep import SweepGrid, read_rows, summarize, sweep

sys.path.insert(0, str(Path(__file__).parent))
from sweep_toy import failing_runner, toy_runner  # noqa: E402

TESTS = Path(__file__).parent


def _strip(rows):
    return [{k: v for k, v in r.items() if k != "elapsed_s"} for r in rows]


def test_rows_stream_one_per_point(tmp_path):
    grid = SweepGrid(controllers=("sta", "nfsmc"), sigma=(0, 20, 120), seeds=(0, 1))
    res = sweep(grid, executor=ThreadPoolExecutor(2), out=tmp_path / "s.jsonl", runner=toy_runner,
                progress=False)
    assert len(res.rows) == 12 and res.ran == 12 and res.skipped == 0
    assert [r["key"] for r in res.rows] == [p["key"] for p in grid.points()]
    on_disk = read_rows(tmp_path / "s.jsonl")
    assert sorted(r["key"] for r in on_disk) == sorted(r["key"] for r in res.rows)
    again = sweep(grid, executor=ThreadPoolExecutor(2), out=tmp_path / "s.jsonl", runner=toy_runner,
                  progress=False)
    assert again.ran == 0 and again.skipped == 12
    assert _strip(again.rows) == _strip(res.rows)


def test_killed_sweep_resumes_with_exactly_one_row_per_point(tmp_path):
    out = tmp_path / "killed.jsonl"
    script = textwrap.dedent(f"""
        import sys
        sys.path.insert(0, {str(TESTS)!r})
        from sweep_toy import toy_runner
        from flexctl.sweep import SweepGrid, sweep
        grid = SweepGrid(controllers=("sta",), sigma=(0, 6, 20, 120), seeds=tuple(range(6)),
                         options={{"sleep": 0.15}})
        sweep(grid, out={str(out)!r}, runner=toy_runner, workers=2, progress=False)
    """)
    proc = subprocess.Popen([sys.executable, "-c", script], start_new_session=True)
    deadline = time.time() + 60
    while time.time() < deadline and len(read_rows(out)) < 6:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    before = read_rows(out)
    assert 6 <= len(before) < 24, "the sweep was not killed half-way"
    with open(out, "a") as fh:                 # an interrupted write: half a row
        fh.write('{"key": "sta|sig')
    grid = SweepGrid(controllers=("sta",), sigma=(0, 6, 20, 120), seeds=tuple(range(6)), options={"sleep": 0.15})
    res = sweep(grid, out=out, runner=toy_runner, workers=2, progress=False)
    assert res.skipped == len(before) and res.ran == 24 - len(before)
    rows = read_rows(out)
    keys = [r["key"] for r in rows]
    assert len(rows) == 24 and len(set(keys)) == 24
    assert set(keys) == {p["key"] for p in grid.points()}
    kept = {r["key"]: r for r in rows}
    for r in before:                           # rows of the killed run are kept, not rerun
        assert kept[r["key"]]["elapsed_s"] == r["elapsed_s"]


def test_dask_executor_gives_the_same_rows(tmp_path):
    distributed = pytest.importorskip("distributed")
    grid = SweepGrid(controllers=("sta", "nfsmc"), sigma=(0, 6), seeds=(0, 1, 2))
    local = sweep(grid, out=tmp_path / "local.jsonl", runner=toy_runner, workers=2, progress=False)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        remote = sweep(grid, executor=client.get_executor(), out=tmp_path / "dask.jsonl", runner=toy_runner,
                       progress=False)
    assert _strip(remote.rows) == _strip(local.rows)


def test_runner_exception_becomes_error_row(tmp_path):
    grid = SweepGrid(controllers=("sta",), sigma=(0,), seeds=(0, 1, 2))
    res = sweep(grid, executor=ThreadPoolExecutor(1), out=tmp_path / "e.jsonl", runner=failing_runner,
                progress=False)
    status = [r["status"] for r in res.rows]
    assert status == ["ok", "error", "ok"]
    assert "RuntimeError: boom" in res.rows[1]["message"]


def test_summary_and_plots(tmp_path):
    grid = SweepGrid(controllers=("sta", "nfsmc"), sigma=(0, 20, 120), seeds=(0, 1, 2, 3))
    res = sweep(grid, executor=ThreadPoolExecutor(2), out=tmp_path / "s.jsonl", runner=toy_runner,
                progress=False)
    table = res.summary()
    assert len(table) == 6
    row = next(r for r in table if r["controller"] == "sta" and r["sigma"] == 20)
    vals = [1e-3 * 21 * (1 + 0.1 * s) for s in range(4)]
    assert row["rms_position_error_median"] == pytest.approx(np.median(vals))
    assert row["rms_position_error_p10"] == pytest.approx(np.percentile(vals, 10))
    assert row["diverged_rate"] == 0.0 and row["runs"] == 4
    assert next(r for r in table if r["sigma"] == 120)["diverged_rate"] == 1.0
    paths = res.write_summary(tmp_path / "summary")
    assert paths["png"].stat().st_size > 5000
    assert "| controller | sigma |" in paths["md"].read_text()
    assert paths["csv"].read_text().startswith("controller,sigma,mp,ei_scale,runs,diverged_rate")
    assert summarize([]) == []


@pytest.mark.parametrize("kwargs,match", [
    (dict(sigma=(-1.0,)), r"SweepGrid\.sigma must hold finite values >= 0"),
    (dict(sigma=(float("nan"),)), r"SweepGrid\.sigma"),
    (dict(seeds=(0.5,)), r"SweepGrid\.seeds must hold integers"),
    (dict(ei_scale=(0.0,)), r"SweepGrid\.ei_scale must hold finite values > 0"),
    (dict(controllers="sta"), r"SweepGrid\.controllers must be a sequence"),
    (dict(mp=()), r"SweepGrid\.mp must not be empty"),
    (dict(t_end=0), r"SweepGrid\.t_end must be a finite number > 0"),
])
def test_bad_grid(kwargs, match):
    with pytest.raises(ValueError, match=match):
        SweepGrid(**kwargs)


def test_bad_sweep_arguments(tmp_path):
    with pytest.raises(ValueError, match="grid must be a SweepGrid"):
        sweep({"sigma": 1}, out=tmp_path / "x.jsonl")
    with pytest.raises(ValueError, match="executor must be a concurrent.futures.Executor"):
        sweep(SweepGrid(), executor=object(), out=tmp_path / "x.jsonl")
    with pytest.raises(ValueError, match="workers must be an int >= 1"):
        sweep(SweepGrid(), workers=0, out=tmp_path / "x.jsonl")


def test_rows_are_json_lines(tmp_path):
    grid = SweepGrid(controllers=("sta",), sigma=(0,), seeds=(0,))
    sweep(grid, executor=ThreadPoolExecutor(1), out=tmp_path / "j.jsonl", runner=toy_runner, progress=False)
    line = (tmp_path / "j.jsonl").read_text().splitlines()[0]
    row = json.loads(line)
    assert row["controller"] == "sta" and row["status"] == "ok" and "elapsed_s" in row


def test_real_runner_dask_equals_local_pool(tmp_path):
    """The paper's closed loop (fast path) gives identical rows on dask and on the process pool."""
    distributed = pytest.importorskip("distributed")
    grid = SweepGrid(controllers=("sta", "nfsmc"), sigma=(6.0,), seeds=(0,), mp=(0.1, 0.11), t_end=4.5)
    local = sweep(grid, out=tmp_path / "local.jsonl", workers=2, progress=False)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        remote = sweep(grid, executor=client.get_executor(), out=tmp_path / "dask.jsonl", progress=False)
    assert _strip(remote.rows) == _strip(local.rows)
    sta = {r["mp"]: r for r in local.rows if r["controller"] == "sta"}
    assert sta[0.1]["status"] == sta[0.11]["status"] == "ok"
    # model mismatch is real: a 10 % heavier payload changes the response
    assert sta[0.11]["rms_position_error"] > 1.05 * sta[0.1]["rms_position_error"]


def test_real_runner_killed_and_resumed_equals_uninterrupted_and_dask(tmp_path):
    """Engine chunks: a SIGKILL mid-sweep, a resume, then exactly one row per point, the same rows
    as an uninterrupted sweep (other chunking) and as a dask LocalCluster sweep."""
    distributed = pytest.importorskip("distributed")
    kw = dict(controllers=("sta", "nfsmc"), sigma=(0.0, 6.0, 20.0), seeds=tuple(range(8)), mp=(0.1, 0.12),
              t_end=10.0)
    grid = SweepGrid(**kw)
    n = len(grid.points())
    out = tmp_path / "killed.jsonl"
    script = textwrap.dedent(f"""
        from flexctl.sweep import SweepGrid, sweep
        sweep(SweepGrid(**{kw!r}), out={str(out)!r}, workers=1, chunk_size=2, progress=False)
    """)
    proc = subprocess.Popen([sys.executable, "-c", script], start_new_session=True)
    deadline = time.time() + 120
    while time.time() < deadline and len(read_rows(out)) < 8 and proc.poll() is None:
        time.sleep(0.01)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    before = read_rows(out)
    assert 8 <= len(before) < n, "the sweep was not killed half-way"
    resumed = sweep(grid, out=out, workers=2, chunk_size=5, progress=False)
    assert resumed.skipped == len(before) and resumed.ran == n - len(before)
    rows = read_rows(out)
    assert len(rows) == n and len({r["key"] for r in rows}) == n
    whole = sweep(grid, out=tmp_path / "whole.jsonl", workers=2, progress=False)
    assert _strip(resumed.rows) == _strip(whole.rows)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        remote = sweep(grid, executor=client.get_executor(), out=tmp_path / "dask.jsonl", chunk_size=3,
                       progress=False)
    assert _strip(remote.rows) == _strip(whole.rows)


def test_chunked_rows_equal_single_point_rows(tmp_path):
    from flexctl.runner import run_point, run_points

    grid = SweepGrid(controllers=("smc",), sigma=(6.0, 180.0), seeds=(0, 1), mp=(0.1, 0.12), t_end=4.5)
    pts = grid.points()
    assert json.dumps(run_points(pts)) == json.dumps([run_point(p) for p in pts])   # NaN-aware equality
    diverged = [r for r in run_points(pts) if r["status"] == "diverged"]
    assert diverged and all(r["message"].startswith("diverged at t = ") for r in diverged)


def test_bad_chunk_size(tmp_path):
    with pytest.raises(ValueError, match="chunk_size must be an int >= 1"):
        sweep(SweepGrid(controllers=("sta",), sigma=(0.0,), seeds=(0,)), out=tmp_path / "x.jsonl", chunk_size=0)


def test_sweep_result_repr_is_short_and_robustness_plot_tells_the_series_apart(tmp_path):
    """repr: sizes and counts, not every row. robustness.png: one colour per controller x mismatch."""
    import matplotlib.pyplot as plt

    from flexctl.sweep import SweepResult, plot_robustness, summarize

    rows = [{"key": f"k{i}", "controller": c, "sigma": s, "seed": i, "mp": mp, "ei_scale": 1.0, "t_end": 10.0,
             "status": "ok" if s < 20 else "diverged", "rms_position_error": 1e-3 * (1 + s)}
            for i, (c, s, mp) in enumerate((c, s, mp) for c in ("sta", "nfsmc") for s in (0.0, 6.0, 20.0)
                                            for mp in (0.1, 0.105) for _ in range(27))]
    res = SweepResult(rows, tmp_path / "runs.jsonl", ran=len(rows), skipped=0)
    text = repr(res)
    assert len(text) < 300 and f"{len(rows)} rows" in text and "diverged" in text, text[:300]
    captured = {}
    orig = plt.close
    plt.close = lambda fig=None: captured.setdefault("fig", fig)
    try:
        plot_robustness(summarize(rows), tmp_path / "r.png")
    finally:
        plt.close = orig
    fig = captured["fig"]
    for ax in fig.axes:
        series = [ln for ln in ax.lines if not ln.get_label().startswith("_")]
        assert len(series) == 4
        assert len({(ln.get_color(), ln.get_linestyle(), ln.get_marker()) for ln in series}) == 4
        assert len({ln.get_color() for ln in series}) == 4, [ln.get_color() for ln in series]
    plt.close(fig)


def test_grid_refuses_values_that_would_share_a_resume_key():
    """Repeated values (or values equal to the 6 digits of the resume key) would run one point twice and
    count it twice in the summary."""
    from flexctl.sweep import SweepGrid

    for kw, name in ((dict(sigma=(0, 6, 0)), "sigma"), (dict(mp=(0.1, 0.1000001)), "mp"),
                     (dict(ei_scale=(1, 1.0)), "ei_scale"), (dict(controllers=("sta", "sta")), "controllers"),
                     (dict(seeds=(1, 1)), "seeds")):
        with pytest.raises(ValueError, match=f"SweepGrid.{name} must not repeat"):
            SweepGrid(**kw)
    from flexctl.sweep import sweep

    with pytest.raises(ValueError, match="workers"):
        sweep(SweepGrid(seeds=(0,)), workers=True)


def test_summary_and_plot_refuse_a_metric_no_row_has(tmp_path):
    from flexctl.sweep import plot_robustness, summarize

    rows = [{"key": "k", "controller": "sta", "sigma": 0.0, "seed": 0, "mp": 0.1, "ei_scale": 1.0, "t_end": 10.0,
             "status": "ok", "precision": 1e-4}]
    with pytest.raises(ValueError, match="'precison'"):
        summarize(rows, ["precison"])
    with pytest.raises(ValueError, match="metric 'rms'"):
        plot_robustness(summarize(rows), tmp_path / "r.png", metric="rms")
    assert not (tmp_path / "r.png").exists()


def test_a_nominal_arm_option_is_checked_and_part_of_the_resume_key():
    from flexctl import ArmParameters
    from flexctl.runner import arm_option

    plain = SweepGrid(controllers=("sta",), sigma=(0.0,), seeds=(0,), t_end=4.5)
    three = ArmParameters.uniform(3, model="exact")
    armed = SweepGrid(controllers=("sta",), sigma=(0.0,), seeds=(0,), t_end=4.5, options={"arm": three})
    assert "arm" not in plain.points()[0]["key"] and plain.points()[0]["options"] == {}
    assert armed.options["arm"] == three.to_dict() and armed.points()[0]["key"] != plain.points()[0]["key"]
    assert arm_option(armed.points()[0]["options"]) == three
    with pytest.raises(ValueError, match=r"SweepGrid.options\['arm'\]: ArmParameters.EI3 must be > 0"):
        SweepGrid(controllers=("sta",), sigma=(0.0,), seeds=(0,), t_end=4.5,
                  options={"arm": {**three.to_dict(), "EI3": -1.0}})
