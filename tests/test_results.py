"""Results: save/load round trips, metrics, plots, short reprs, the tip path."""

import numpy as np
import pytest

import flexctl
from flexctl.controllers import smc, super_twisting
from flexctl.loops import BatchResult, LoopResult, closed_loop, simulate, simulate_batch
from flexctl.results import (chatters, divergence_reason, envelope, load_result, plot_result, result_html,
                             plot_tip_path, result_repr, save_result)

T = np.arange(0, 0.3, 1e-3)


@pytest.fixture(scope="module")
def batch():
    return simulate_batch(smc(), T, np.zeros((3, 2, T.size)))


@pytest.fixture(scope="module")
def loop_result():
    return simulate(closed_loop(smc(dt=1e-3)), T)


def test_batch_round_trip_keeps_every_field_and_the_metadata(batch, tmp_path):
    path = batch.save(tmp_path / "b.npz", metadata={"gains": {"lam": 5.0}, "seed": 7, "sigma": float("inf")})
    again = BatchResult.load(path)
    for name in ("t", "theta", "dtheta", "delta", "ddelta", "tip_deflection", "tau", "s", "theta_d", "diverged"):
        np.testing.assert_array_equal(getattr(again, name), getattr(batch, name))
    assert again.metadata["gains"] == {"lam": 5.0} and again.metadata["seed"] == 7
    assert again.metadata["sigma"] == "inf"                       # JSON has no infinity
    assert again.metadata["versions"]["flexctl"] == flexctl.__version__ and "control" in again.metadata["versions"]
    assert list(tmp_path.iterdir()) == [path]                     # no temporary file left


def test_loop_round_trip(loop_result, tmp_path):
    again = LoopResult.load(loop_result.save(tmp_path / "l.npz"))
    assert again.status == "ok"
    np.testing.assert_array_equal(again.signal("tau[1]"), loop_result.signal("tau[1]"))
    assert again.response.output_labels == loop_result.response.output_labels


def test_diverged_loop_without_response_round_trips(tmp_path):
    res = LoopResult("diverged", None, "ModelValidityError: tip deflection too large")
    again = load_result(save_result(res, tmp_path / "d.npz"))
    assert again.diverged and again.response is None and again.message == res.message


def test_load_refuses_other_files_and_kinds(batch, tmp_path):
    np.savez(tmp_path / "plain.npz", a=np.zeros(3))
    with pytest.raises(ValueError, match="not a flexctl result file"):
        load_result(tmp_path / "plain.npz")
    with pytest.raises(FileNotFoundError, match="no result file"):
        load_result(tmp_path / "missing.npz")
    with pytest.raises(ValueError, match="holds a BatchResult, not a LoopResult"):
        LoopResult.load(batch.save(tmp_path / "b.npz"))
    with pytest.raises(ValueError, match="path must end in .npz"):
        batch.save(tmp_path / "b.csv")
    with pytest.raises(ValueError, match="result must be a LoopResult or a BatchResult"):
        save_result({"t": 1}, tmp_path / "x.npz")


def test_metrics_from_a_run_match_compute_metrics():
    from flexctl.metrics import Trajectory, compute_metrics
    from flexctl.reference import reference

    # precision is taken over t >= tf + 1 s: a 1 s move in a 2.2 s run
    TT = np.arange(0, 2.2, 1e-3)
    loop = simulate(closed_loop(smc(dt=1e-3), reference=reference(thetaF=0.1, tf=1.0)), TT)
    m = loop.metrics(thetaF=0.1, tf=1.0)
    assert m == compute_metrics(Trajectory.from_response(loop), 0.0, 0.1, 1.0)
    assert m.status == "ok" and m.peak_torque[0] > 0
    b = simulate_batch(smc(), TT, np.zeros((2, 2, TT.size)), thetaF=0.1, tf=1.0)
    ms = b.metrics(thetaF=0.1, tf=1.0)
    assert len(ms) == 2 and ms[1] == compute_metrics(Trajectory.from_batch(b, 1), 0.0, 0.1, 1.0)


def test_reprs_are_short(batch, loop_result):
    big = simulate_batch(smc(), np.arange(0, 1, 1e-3), np.zeros((20, 2, 1000)))
    assert len(repr(big)) < 200 and repr(big).startswith("BatchResult(20 runs x 1000 samples")
    assert repr(loop_result).startswith("LoopResult('ok', 300 samples")
    assert "<table>" in batch._repr_html_() and "runs" in result_html(batch)
    assert "status" in loop_result._repr_html_()
    assert len(repr(flexctl.modal_analysis())) < 200
    assert "<table>" in flexctl.modal_analysis()._repr_html_()
    assert result_repr(batch) == repr(batch)


def test_plot_labels_every_signal_by_its_name(batch, loop_result):
    import matplotlib.pyplot as plt

    for res in (batch, loop_result):
        fig = res.plot(title="x").figure                # plot() returns a control.ControlPlot
        labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
        assert "e[0] = theta[0] - theta_d[0]" in labels[0]
        assert any("tau[1]" in t.get_text() for t in fig.axes[2].get_legend().get_texts())
        plt.close(fig)
    with pytest.raises(ValueError, match="runs must be indices"):
        plot_result(batch, runs=[5])


def test_chattering_torque_is_drawn_as_a_band_and_divergence_is_marked():
    import matplotlib.pyplot as plt

    TT = np.arange(0, 1.0, 1e-3)
    b = simulate_batch(super_twisting(), TT, np.zeros((2, TT.size)))
    b.diverged[0] = True                        # pretend, to see the mark
    fig = plot_result(b)
    texts = [t.get_text().replace("\n", " ") for ax in fig.axes for t in ax.texts]   # notes wrap to the axes
    assert any(t.startswith("diverged at t =") for t in texts)
    assert divergence_reason(b, 0) != "" and divergence_reason(b, 0) in texts[0]
    plt.close(fig)


def test_envelope_and_chatter_detection():
    t = np.arange(2000.0)
    saw = (-1.0) ** t
    assert chatters(saw) and not chatters(np.sin(t / 300))
    tm, lo, mean, hi = envelope(t, saw, bins=20)
    assert tm.shape == (20,) and np.all(lo == -1) and np.all(hi == 1)
    with pytest.raises(ValueError, match="bins must be an int >= 1"):
        envelope(t, saw, bins=0)


def test_tip_path_from_a_batch_and_a_loop_agree(batch, loop_result):
    import matplotlib.pyplot as plt

    a = flexctl.plot_tip_path(batch).axes[0].lines[0].get_xydata()
    b = flexctl.plot_tip_path(loop_result).axes[0].lines[0].get_xydata()
    np.testing.assert_allclose(a[:5], b[:5], atol=1e-9)
    assert a[0] == pytest.approx([1.0, 0.0])                      # both links straight out along x
    plt.close("all")
    with pytest.raises(ValueError, match="run must be an index"):
        flexctl.plot_tip_path(batch, run=3)
    with pytest.raises(ValueError, match="every must be an int >= 1"):
        flexctl.plot_tip_path(batch, every=0)


def test_plot_of_a_diverged_run_marks_every_curve_where_it_stops_and_keeps_the_note_inside():
    """The crosses sit on the curves' last finite samples (not at y = 0 of another signal), and the note
    stays inside its panel (no overlap with the legend or the next panel)."""
    from flexctl.studies.cases import _run

    _, b, _ = _run("nfsmc", 120.0, 0, 4.5, "acceleration", None, 1.0)
    assert b.diverged[0]
    fig = plot_result(b)
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    n_cross = 0
    for ax in fig.axes:
        ends = []
        for ln in ax.lines:
            y = np.asarray(ln.get_ydata(), float)
            if ln.get_marker() in ("None", "", None) and y.size > 2 and np.isfinite(y).any():
                ok = np.flatnonzero(np.isfinite(y))
                ends.append((float(np.asarray(ln.get_xdata())[ok[-1]]), float(y[ok[-1]])))
        for ln in ax.lines:
            if ln.get_marker() == "x":
                n_cross += 1
                x, y = (float(v) for v in ln.get_xydata()[0])
                assert any(abs(x - ex) < 1e-9 and abs(y - ey) < 1e-12 for ex, ey in ends), (ax.get_ylabel(), x, y)
        for t in ax.texts:
            box = t.get_bbox_patch().get_window_extent(renderer)
            a = ax.get_window_extent(renderer)
            assert a.x0 - 1 <= box.x0 and box.x1 <= a.x1 + 1 and a.y0 - 1 <= box.y0 and box.y1 <= a.y1 + 1
            legend = ax.get_legend().get_window_extent(renderer)
            assert not box.overlaps(legend)
    assert n_cross >= 5        # e[0], e[1], tip_deflection[0], tip_deflection[1], tau[1] (tau[0] is a band)
    import matplotlib.pyplot as plt

    plt.close(fig)


# ------------------------------------------------- python-control conventions (control.TimeResponseData)
def test_loop_result_reads_like_a_time_response(loop_result):
    r = loop_result.response
    assert loop_result.time is r.time or np.array_equal(loop_result.time, r.time)
    assert loop_result.output_labels == list(r.output_labels)
    assert loop_result.outputs.shape == (len(r.output_labels), T.size)
    assert loop_result.states.shape == (len(r.state_labels), T.size)
    assert loop_result.inputs.shape == (2, T.size) and loop_result.input_labels == ["d[0]", "d[1]"]
    np.testing.assert_array_equal(loop_result.outputs["theta[1]"], loop_result.signal("theta[1]"))
    assert loop_result(squeeze=False).outputs.shape == (len(r.output_labels), T.size)


def test_batch_result_is_signal_run_time_with_the_loops_names(batch, loop_result):
    """(signal, run, time), as control.TimeResponseData holds several traces, with the names of
    closed_loop's outputs: the batch and the interconnect of the same law agree signal by signal."""
    nb, nt = batch.theta.shape[:2]
    y = batch.outputs
    assert y.shape == (len(batch.output_labels), nb, nt)
    np.testing.assert_array_equal(batch.time, batch.t)
    np.testing.assert_array_equal(y["theta[1]"], batch.theta[:, :, 1])          # old layout kept as alias
    for run in range(nb):                                                         # the reference, per run
        np.testing.assert_array_equal(y["theta_d[0]"][run], batch.theta_d[:, 0])
    assert batch.states.shape == (len(batch.state_labels), nb, nt)
    assert batch.state_labels == flexctl.arm_plant().state_labels                # the plant's [q, q']
    shared = [n for n in batch.output_labels if n in loop_result.output_labels]
    assert {"theta[0]", "tip_deflection[1]", "tau[0]", "s[1]", "theta_d[1]", "ddelta[3]"} <= set(shared)
    for n in shared:                                                              # same name, same signal
        assert np.abs(y[n][0] - loop_result.outputs[n]).max() < 1e-9, n
    one = simulate_batch(smc(), T, np.zeros((2, T.size)))
    assert one.outputs.shape == (len(one.output_labels), 1, T.size)
    assert one(squeeze=True).outputs.shape == (len(one.output_labels), T.size)
    assert one.inputs is None                                                    # d is not kept by the batch


def test_to_pandas_or_a_clear_import_error(batch, loop_result):
    try:
        import pandas  # noqa: F401
    except ImportError:
        for res in (batch, loop_result):
            with pytest.raises(ImportError, match="pip install pandas"):
                res.to_pandas()
        return
    df = batch.to_pandas()
    assert {"time", "trace", "theta[0]", "tau[1]"} <= set(df.columns) and len(df) == batch.theta.shape[0] * T.size
    assert "theta[0]" in loop_result.to_pandas().columns


def test_plot_returns_a_control_plot(batch, loop_result):
    import control as ct
    import matplotlib.pyplot as plt

    for res in (batch, loop_result):
        cp = res.plot()
        assert isinstance(cp, ct.ControlPlot)
        assert cp.axes.shape == (3, 1) and cp.figure is cp.axes[0, 0].figure
        assert cp.lines.shape == (3, 1) and all(len(cp.lines[i, 0]) >= 2 for i in range(3))
        assert cp.axes[2, 0].get_ylabel().startswith("torque")
        plt.close(cp.figure)


def test_simulate_and_envelope_refuse_what_cannot_be_right():
    d = np.zeros((2, T.size))
    d[0, 5] = np.nan
    with pytest.raises(ValueError, match="d must be finite"):
        simulate(closed_loop(smc(dt=1e-3)), T, d)
    with pytest.raises(ValueError, match="bins"):
        envelope(np.arange(10.0), np.zeros(10), bins=True)


# ------------------------------------------------------------------ n links
@pytest.fixture(scope="module")
def three():
    from nlink_toy import three_link_batch

    return three_link_batch()


def test_three_link_batch_round_trips_and_reads_with_its_names(three, tmp_path):
    p, b, _ = three
    path = b.save(tmp_path / "three.npz", metadata={"arm": p.to_dict()})
    back = BatchResult.load(path)
    for k in ("theta", "delta", "tau", "tip_deflection", "theta_d", "s"):
        np.testing.assert_array_equal(getattr(back, k), getattr(b, k))
    r = b.time_response()
    assert r.outputs["theta[2]"].shape == (2, b.t.size) and "tau[2]" in r.output_labels
    assert r.state_labels[:4] == ["theta[0]", "theta[1]", "theta[2]", "delta[0]"] and len(r.state_labels) == 18
    np.testing.assert_array_equal(r.outputs["tip_deflection[2]"], b.tip_deflection[:, :, 2])


def test_three_link_plots_draw_every_joint_and_the_tip_of_the_last_link(three):
    p, b, _ = three
    fig = plot_result(b, runs=[0])
    labels = [line.get_label() for line in fig.axes[0].lines]
    assert [f"e[{i}] = theta[{i}] - theta_d[{i}]" for i in range(3)] == labels[:3]
    fig = plot_tip_path(b, run=1, arm=p)
    xy = fig.axes[0].lines[0].get_xydata()
    q = np.concatenate([b.theta[1, -1], b.delta[1, -1]])
    np.testing.assert_allclose(xy[-1], flexctl.FlexibleArm(p).link_tips(q)[2], atol=1e-14)
