"""Tip metrics (flexctl.metrics, tip section) on signals computed by hand, and the vibration study
(flexctl.vibration) of the demo."""

import math

import numpy as np
import pytest

from flexctl import ArmParameters, FlexibleArm
from flexctl.metrics import (residual_tip_vibration, rigid_tip_path, rms_tip_deflection, tip_metrics, tip_path,
                             tip_path_error, tip_settling_time)
from flexctl.vibration import CONTROLLERS, PLANTS, write_study

T = np.arange(0, 10, 1e-3)


def test_residual_and_settling_of_a_decaying_oscillation():
    """w0 = 10 mm exp(-(t - 3)/2) cos(2 pi t) after t = 3 s: residual over [4, 8] is its value at the first
    crest after 4 s (t = 4, cos = 1): 10 exp(-1/2) = 6.065 mm; it leaves the 1 mm band last at the crest before
    3 + 2 ln 10 = 7.605 s, i.e. t = 7.5 s (10 exp(-2.25) = 1.054 mm > 1 mm; the next crest at 8 s is below)."""
    env = np.where(T < 3, 0.01, 0.01 * np.exp(-(T - 3) / 2))
    w = np.column_stack([env * np.cos(2 * np.pi * T), np.zeros_like(T)])
    res = residual_tip_vibration(T, w, 3.0)
    assert res[0] == pytest.approx(0.01 * math.exp(-0.5), rel=1e-9) and res[1] == 0.0
    settle = tip_settling_time(T, w, 3.0)
    assert 7.5 - 3.0 < settle[0] < 7.6 - 3.0 and settle[1] == 0.0
    assert tip_settling_time(T, np.full((T.size, 2), 2e-3), 3.0) == (math.inf, math.inf)


def test_rms_of_a_sine_is_amplitude_over_root_two():
    w = np.column_stack([0.004 * np.sin(2 * np.pi * T), 0.002 * np.ones_like(T)])
    r = rms_tip_deflection(w)
    assert r[0] == pytest.approx(0.004 / math.sqrt(2), rel=1e-9) and r[1] == pytest.approx(0.002, rel=1e-12)


def test_tip_path_is_the_arms_kinematics_and_the_rigid_path_its_delta_zero_case():
    arm = FlexibleArm()
    rng = np.random.default_rng(2)
    th, d = rng.normal(0, 1, (20, 2)), rng.normal(0, 2e-3, (20, 4))
    ref = np.array([arm.tip_position(np.r_[a, b]) for a, b in zip(th, d)])
    np.testing.assert_allclose(tip_path(arm, th, d), ref, rtol=0, atol=1e-15)
    np.testing.assert_allclose(rigid_tip_path(arm, th), [arm.tip_position(np.r_[a, np.zeros(4)]) for a in th],
                               rtol=0, atol=1e-15)


@pytest.mark.parametrize("model", ["first_order", "exact"])
def test_path_error_of_a_static_deflection_of_the_last_link(model):
    """Straight arm along x, link 1 bent so that its tip deflects by w: the tip moves by w along y and,
    with the default exact model's foreshortening, inward by s = 1/2 int w'^2 (by adaptive quadrature)."""
    from scipy.integrate import quad

    arm = FlexibleArm(ArmParameters(model=model))
    w = 0.005
    d = np.zeros((5, 4))
    d[:, 2] = w / arm.link2.phi_e[0]                   # first mode of link 1 only
    s = 0.0
    if arm.params.foreshortening:
        s = 0.5 * quad(lambda x: (d[0, 2] * arm.link2.derivative(x, 1)[0]) ** 2, 0.0, arm.params.l2,
                       epsabs=0.0, epsrel=1e-13)[0]
        assert 0.5 * w * w / arm.params.l2 < s < w * w / arm.params.l2
    e_max, e_rms = tip_path_error(arm, np.zeros((5, 2)), d, np.zeros((5, 2)))
    assert e_max == pytest.approx(math.hypot(w, s), rel=1e-12) and e_rms == pytest.approx(math.hypot(w, s), rel=1e-12)
    m = tip_metrics(np.linspace(0, 9, 5), np.zeros((5, 2)), d, np.zeros((5, 2)), arm, t_end=3.0)
    assert m.residual_vibration[1] == pytest.approx(w) and m.rms_tip_deflection[0] == 0.0


def test_window_beyond_the_run_is_refused():
    with pytest.raises(ValueError, match="residual window"):
        residual_tip_vibration(T, np.zeros((T.size, 2)), 6.0)
    with pytest.raises(ValueError, match="band"):
        tip_settling_time(T, np.zeros((T.size, 2)), 3.0, band=0.0)


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    """The study written once, its tip-deflection figure kept open for inspection."""
    import matplotlib.pyplot as plt

    tmp_path = tmp_path_factory.mktemp("vibration")
    figs, close = {}, plt.close
    plt.close = lambda fig=None: figs.setdefault(len(figs), fig)
    try:
        written = write_study(tmp_path)
    finally:
        plt.close = close
    yield tmp_path, written, figs[0]
    for f in figs.values():
        plt.close(f)


def test_vibration_study_table_figures_and_gifs(study):
    tmp_path, written, _ = study
    rows = (tmp_path / "vibration.csv").read_text().splitlines()
    assert len(rows) == 1 + len(CONTROLLERS) * len(PLANTS)
    for key in ("figure", "sensitivity", "best_gif", "worst_gif"):
        assert written[key].exists() and written[key].stat().st_size > 1000
    assert "STA___ZVD" in written["best_gif"].name            # ZVD: 0.27 mm nominal
    table = (tmp_path / "vibration.md").read_text()
    assert "| STA + ZVD | nominal | ok |" in table and "diverged" in table


def test_tip_deflection_figure_separates_the_small_curves_and_keeps_the_legend_off_them(study):
    """A log panel of |w| tells the near-zero curves apart; the legend sits outside every panel; each
    controller has its own colour."""
    _, _, fig = study
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    assert not any(ax.get_legend() for ax in fig.axes) and fig.legends
    legend = fig.legends[0].get_window_extent(renderer)
    for ax in fig.axes:
        assert not legend.overlaps(ax.get_window_extent(renderer))
    logs = [ax for ax in fig.axes if ax.get_yscale() == "log"]
    assert len(logs) == 2 and all("|" in ax.get_ylabel() for ax in logs)
    for ax in fig.axes:
        curves = [ln for ln in ax.lines if len(ln.get_xdata()) > 2]       # not the 1 mm target line
        assert len(curves) == len({ln.get_color() for ln in curves}) == len(CONTROLLERS)
