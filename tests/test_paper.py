"""Tests of the paper reproduction (small setup: short horizon, one seed)."""

import csv
import math
from pathlib import Path

import numpy as np
import pytest

from flexctl.metrics import Metrics
from flexctl.paper import (PAPER_TABLE1, PaperSetup, breaking_sigma, make_controller, reproduce,
                           robustness_label)


def _metrics(status="ok", precision=1e-4):
    two = (0.0, 0.0)
    return Metrics(status, two, two, two, precision if status == "ok" else math.nan, 0.0, 0.0,
                   two, two, two, two)


@pytest.mark.slow
@pytest.mark.needs_cc
def test_reproduce_writes_figures_and_tables(tmp_path):
    setup = PaperSetup(t_end=4.5, sigmas=(0.0, 6.0, 120.0), seeds=1)
    rep = reproduce(tmp_path, setup, workers=2, break_sigmas=(6.0, 200.0),
                    break_sigmas_torque=(0.001, 1.0), break_seeds=1, rigid_sample_times=(1e-3,))
    names = {p.name for p in rep.files}
    for n in ("fig02_link0_modes.png", "fig03_link1_modes.png", "fig04_torques.png",
              "fig05_position_error_sigma0.png", "fig06_velocity_error_sta.png",
              "fig07_velocity_error_nfsmc.png", "fig08_position_error_sigma6.png",
              "fig10_position_error_sigma120.png", "fig_vibration_surfaces.png",
              "table1.md", "table1.csv", "breaking_sigma.md", "decoupling.md", "vibration.md"):
        assert n in names and (tmp_path / n).stat().st_size > 0
    rows = list(csv.DictReader(open(tmp_path / "table1.csv")))
    assert len(rows) == 2 * 3
    sta6 = next(r for r in rows if r["controller"] == "STA" and float(r["sigma"]) == 6.0)
    assert float(sta6["paper_precision_rad"]) == float(PAPER_TABLE1[("STA", 6)][1])
    # at sigma = 0 both controllers track (precision < 1e-3 rad, not diverged)
    for r in rep.table1:
        if r["sigma"] == 0.0:
            assert r["diverged"] == 0 and r["runs"] == 1 and r["precision_rad"] < 1e-3
    # a 1 N m torque disturbance breaks every controller; 1e-3 N m breaks none
    torque = {r["controller"]: r["breaking_sigma"] for r in rep.breaking if r["scaling"] == "torque"}
    assert torque == {"STA": 1.0, "NF-SMC": 1.0, "SMC": 1.0}
    # the rigid-block equivalent control with the paper's gains diverges at 1 kHz
    rigid = [r for r in rep.decoupling if r["decoupling"] == "rigid"]
    assert rigid and all(r["status"] == "diverged" for r in rigid)
    assert all(r["status"] == "ok" for r in rep.decoupling if r["decoupling"] == "reduced")
    # the elastic surface with lam below the mode's 2.75 rad/s damps link 1 already during
    # the move: peak deflection 4.7 cm against 7.5 cm with the joint surface (10 s runs:
    # 1.4 mm against 62 mm over the last 2 s, see docs/controllers.md)
    vib = {(r["controller"], r["surface"]): r["peak_tip_m[0]"] for r in rep.vibration}
    for c in ("STA", "NF-SMC"):
        assert vib[(c, "elastic kappa=2, lam=1")] < 0.7 * vib[(c, "joint, lam=5")]


def test_robustness_label_and_breaking_sigma():
    assert robustness_label([_metrics(precision=1e-5)] * 3) == "Very good"
    assert robustness_label([_metrics(precision=1e-2)] * 3) == "Good"
    assert robustness_label([_metrics(), _metrics("diverged")]) == "Bad"
    assert robustness_label([_metrics("diverged")] * 2) == "Very bad"
    grid = {"A": ([_metrics(), _metrics(), _metrics(), _metrics("diverged"), _metrics("diverged"),
                   _metrics("diverged")], None)}
    assert breaking_sigma(grid, (1.0, 2.0, 3.0), 2) == {"A": 2.0}
    assert breaking_sigma({"B": ([_metrics()] * 4, None)}, (1.0, 2.0), 2) == {"B": math.inf}


@pytest.mark.parametrize("kwargs, field", [
    (dict(tf=0.0), "tf"), (dict(Ts=-1e-3), "Ts"), (dict(t_end=3.5), "t_end"),
    (dict(seeds=0), "seeds"), (dict(sigmas=(0.0, -6.0)), "sigmas"), (dict(Tw=np.nan), "Tw"),
])
def test_setup_rejects_bad_input(kwargs, field):
    with pytest.raises(ValueError, match=field):
        PaperSetup(**kwargs)


def test_make_controller_names():
    assert make_controller("STA", PaperSetup()).dt == 1e-3
    with pytest.raises(ValueError, match="controller"):
        make_controller("PID", PaperSetup())


@pytest.mark.needs_cc
def test_table1_columns_are_numeric_per_joint_and_explained():
    """Issue 12: a rise-time column that is the reference's own, a chattering sum over joints,
    a 'torque std' that was G sigma, paper columns mixing numbers and words."""
    from flexctl.paper import COLUMNS, run_grid, table1_rows
    from flexctl.reference import disturbance

    setup = PaperSetup(t_end=4.5, sigmas=(0.0, 120.0), seeds=1)
    rows = table1_rows(run_grid(setup, workers=1), setup)
    keys = list(rows[0])
    assert "rise_time_s" not in keys and "rise_lag_s" in keys
    assert {"chattering_Nm[0]", "chattering_Nm[1]", "d_std_Nm[0]", "d_std_Nm[1]"} <= set(keys)
    assert all(k in COLUMNS and COLUMNS[k] for k in keys)
    for r in rows:
        for k in ("paper_rise_time_s", "paper_precision_rad"):
            assert isinstance(r[k], float)
    sta120 = next(r for r in rows if r["controller"] == "STA" and r["sigma"] == 120.0)
    assert math.isnan(sta120["paper_rise_time_s"]) and "rise time 'Bad'" in sta120["paper_note"]
    # the d_std columns are the standard deviation of the torque actually applied: the table prints
    # sigma |G[i]| / sqrt(2); here the eq. 42 torques are drawn on the setup's own grid for 40 seeds
    # and their std is taken over seeds and time (180 000 samples per joint). The estimate's relative
    # standard error is sqrt(Var(w^2 sin^2) / N) / (2 E[w^2 sin^2]) = 0.94 / sqrt(N) = 0.22 %, so
    # 1 % is 4.5 standard errors; a missing sqrt(2) is 41 % off, the torque scaling 10 times.
    for r in rows:
        if r["sigma"] == 0.0:
            assert r["d_std_Nm[0]"] == r["d_std_Nm[1]"] == 0.0
            continue
        raw = np.stack([disturbance(setup.T, r["sigma"], seed=k, Tw=setup.Tw, scaling=setup.scaling)
                        for k in range(40)])                          # (seeds, joints, times)
        for i in range(2):
            assert r[f"d_std_Nm[{i}]"] == pytest.approx(np.std(raw[:, i]), rel=0.01), (r["controller"], i)
    assert sum(r["sigma"] > 0 for r in rows) == 2                      # STA and NF-SMC at sigma = 120
    sta0 = next(r for r in rows if r["controller"] == "STA" and r["sigma"] == 0.0)
    assert abs(sta0["rise_lag_s"]) < 0.05              # a controller that tracks well hardly lags


def test_write_index_lists_every_file_and_column(tmp_path):
    from flexctl.paper import write_index

    (tmp_path / "paper").mkdir()
    (tmp_path / "paper" / "table1.csv").write_text("controller,sigma,chattering_Nm[0]\nSTA,0,1\n")
    (tmp_path / "paper" / "fig04_torques.png").write_bytes(b"png")
    text = write_index(tmp_path).read_text()
    assert "[paper/fig04_torques.png](paper/fig04_torques.png) | Fig. 4: control torques" in text
    assert "- `chattering_Nm[0]`: median over seeds of the total variation of tau[0]" in text


@pytest.mark.parametrize("kwargs,match", [
    (dict(workers=0), "workers must be an int >= 1, got 0"),
    (dict(break_seeds=1.5), "break_seeds must be an int >= 1"),
    (dict(break_sigmas=()), "break_sigmas must hold finite numbers >= 0"),
    (dict(setup=PaperSetup(sigmas=(6.0,))), "setup.sigmas must include 0"),
    (dict(setup={"horizon": 5}), "setup must be a PaperSetup"),
])
def test_reproduce_refuses_bad_input_before_any_work(kwargs, match, tmp_path):
    with pytest.raises(ValueError, match=match):
        reproduce(tmp_path / "out", **kwargs)
    assert not (tmp_path / "out").exists()
    (tmp_path / "afile").write_text("x")
    with pytest.raises(ValueError, match="is a file, not a folder"):
        reproduce(tmp_path / "afile")


def test_paper_setup_horizon_message_says_why():
    with pytest.raises(ValueError, match=r"t_end must exceed tf \+ 1 s = 4 s \(precision is measured"):
        PaperSetup(t_end=3.5)


# ------------------------------------------------------------------ figures, inspected as drawn
def _figure_set(tmp_path_factory):
    """The paper figures of a small setup (both controllers diverge at sigma = 120), kept open."""
    import matplotlib.pyplot as plt
    from matplotlib.figure import Figure

    from flexctl.paper import _vibration_rows, run_grid
    from flexctl.studies.paper_figures import paper_figures as draw

    setup = PaperSetup(t_end=4.5, sigmas=(0.0, 120.0), seeds=1)
    grid = run_grid(setup, workers=1)
    _, vib = _vibration_rows(setup, {"joint, lam=5": {}}, 1)
    figs, close, savefig = {}, plt.close, Figure.savefig

    def keep(self, fname, *a, **kw):
        savefig(self, fname, *a, **kw)
        figs[Path(fname).name] = self

    plt.close, Figure.savefig = (lambda fig=None: None), keep
    try:
        draw(tmp_path_factory.mktemp("figs"), grid, setup, setup.sigmas, vib)
    finally:
        plt.close, Figure.savefig = close, savefig
    return figs, grid


@pytest.fixture(scope="module")
def paper_figures(tmp_path_factory):
    import matplotlib.pyplot as plt

    figs, grid = _figure_set(tmp_path_factory)
    yield figs, grid
    for f in figs.values():
        plt.close(f)


def _inside(inner, outer, tol=1.0):
    return (inner.x0 >= outer.x0 - tol and inner.x1 <= outer.x1 + tol and inner.y0 >= outer.y0 - tol
            and inner.y1 <= outer.y1 + tol)


@pytest.mark.needs_cc
def test_divergence_notes_stay_inside_their_panel_and_crosses_sit_on_curves(paper_figures):
    figs, _ = paper_figures
    fig = figs["fig10_position_error_sigma120.png"]
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    notes = [(ax, t) for ax in fig.axes for t in ax.texts if "diverged at t =" in t.get_text()]
    assert len(notes) == 2                              # STA and NF-SMC both diverge at sigma = 120
    boxes = []
    for ax, t in notes:
        box = t.get_bbox_patch().get_window_extent(renderer) if t.get_bbox_patch() else t.get_window_extent(renderer)
        assert _inside(box, ax.get_window_extent(renderer)), (t.get_text(), box, ax.get_window_extent(renderer))
        boxes.append(box)
    assert not boxes[0].overlaps(boxes[1])
    crosses = 0
    for ax in fig.axes:
        curves = [ln for ln in ax.lines if ln.get_marker() in ("None", None, "") and len(ln.get_xdata()) > 2]
        for ln in ax.lines:
            if ln.get_marker() == "x":
                crosses += 1
                (x,), (y,) = ln.get_xdata(), ln.get_ydata()
                ends = []
                for c in curves:
                    cx, cy = np.asarray(c.get_xdata(), float), np.asarray(c.get_ydata(), float)
                    ok = np.flatnonzero(np.isfinite(cy))
                    ends.append((cx[ok[-1]], cy[ok[-1]]))
                assert any(abs(ex - x) < 1e-12 and abs(ey - y) < 1e-12 for ex, ey in ends), (x, y, ends)
    assert crosses == 4                                 # two controllers x two joints


@pytest.mark.needs_cc
def test_difference_panels_have_units_and_the_range_of_the_difference(paper_figures):
    figs, grid = paper_figures
    for name in ("fig02_link0_modes.png", "fig04_torques.png", "fig10_position_error_sigma120.png"):
        fig = figs[name]
        right = [ax for ax in fig.axes if "NF-SMC - STA" in ax.get_ylabel()]
        assert right, [ax.get_ylabel() for ax in fig.axes]
        for ax in right:
            assert ax.get_ylabel().rstrip().endswith("]"), ax.get_ylabel()       # a unit
            data = [ln for ln in ax.lines if len(ln.get_xdata()) > 2]
            x = np.concatenate([np.asarray(ln.get_xdata(), float)[np.isfinite(np.asarray(ln.get_ydata(), float))]
                                for ln in data])
            lo, hi = ax.get_xlim()
            span = x.max() - x.min()
            assert lo <= x.min() and hi >= x.max() and (hi - lo) < 1.2 * span, (name, (lo, hi), x.min(), x.max())


@pytest.mark.needs_cc
def test_torque_figure_shows_both_controllers_once_each(paper_figures):
    figs, _ = paper_figures
    fig = figs["fig04_torques.png"]
    labels = [t.get_text() for leg in fig.legends for t in leg.get_texts()]
    assert len(labels) == len(set(labels))
    assert sum(lab.startswith("STA") for lab in labels) == 1, labels
    assert sum(lab.startswith("NF-SMC") and " - " not in lab for lab in labels) == 1, labels
    ax = fig.axes[0]                                     # tau[0]: STA must not hide under NF-SMC
    sta = [ln for ln in ax.lines if ln.get_color() == "C0" or ln.get_label().startswith("STA")]
    nf = [ln for ln in ax.lines if ln.get_label().startswith("NF-SMC")]
    assert sta and nf
    assert max(ln.get_linewidth() for ln in sta) > max(ln.get_linewidth() for ln in nf)
    assert all(ln.get_linestyle() == "--" for ln in nf)


@pytest.mark.needs_cc
def test_link_figures_are_named_like_their_titles(paper_figures):
    figs, _ = paper_figures
    for name, link in (("fig02_link0_modes.png", 0), ("fig03_link1_modes.png", 1)):
        assert name in figs, sorted(figs)
        assert f"link {link}'s" in figs[name]._suptitle.get_text()
