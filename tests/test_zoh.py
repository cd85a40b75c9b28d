"""flexctl.sim.zoh: the one Python RK4 and the zero-order-hold plant built on it."""

import numpy as np
import pytest

from flexctl.sim.zoh import rk4, zoh_plant


def _oscillator(t, x):
    """x'' = -x as a first-order system; a batch (nb, 2) or one state (2,)."""
    return np.stack([x[..., 1], -x[..., 0]], axis=-1)


def test_rk4_is_fourth_order_on_the_harmonic_oscillator():
    x0 = np.array([1.0, 0.0])
    errors = []
    for n in (10, 20, 40):
        x = rk4(_oscillator, 0.0, x0, 1.0 / n, n)          # to t = 1
        errors.append(np.abs(x - [np.cos(1.0), -np.sin(1.0)]).max())
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    assert np.all((ratios > 14) & (ratios < 18)), ratios     # 2^4 = 16 per halving of h


def test_rk4_checks_every_stage_and_steps_a_batch_as_its_rows():
    seen = []
    X0 = np.array([[1.0, 0.0], [0.0, 2.0], [0.5, -0.5]])
    batch = rk4(_oscillator, 0.0, X0, 0.01, 3, check=lambda x: seen.append(x.copy()))
    assert len(seen) == 3 * 4 and np.array_equal(seen[0], X0)
    rows = np.array([rk4(_oscillator, 0.0, x, 0.01, 3) for x in X0])
    assert np.array_equal(batch, rows)                       # bit for bit: the fallback's batch is its runs


def test_rk4_passes_the_stage_times():
    times = []
    rk4(lambda t, x: times.append(t) or np.zeros_like(x), 1.0, np.zeros(1), 0.5, 2)
    assert times == [1.0, 1.25, 1.25, 1.5, 1.5, 1.75, 1.75, 2.0]


def test_zoh_plant_steps_the_plant_by_rk4_under_a_held_input():
    import flexctl

    plant = flexctl.arm_plant()
    dp = zoh_plant(plant, Ts=1e-3, substeps=2)
    x = np.zeros(plant.nstates)
    x[0], x[2] = 0.1, 0.005
    u = np.array([0.2, -0.1, 0.0, 0.0])
    expected = rk4(lambda t, xi: plant.updfcn(t, xi, u, plant.params), 0.0, x, 5e-4, 2)
    assert np.array_equal(dp.updfcn(0.0, x, u, plant.params), expected)
    with pytest.raises(ValueError, match="substeps must be an int >= 1, got 0"):
        zoh_plant(plant, substeps=0)
