"""Wilson intervals, the sigma axis and the breaking sigma."""

import math

import numpy as np
import pytest

from flexctl.stats import breaking_sigma, sigma_axis, wilson_interval


@pytest.mark.parametrize("k,n,lo,hi", [
    # Brown, Cai & DasGupta (2001) / the closed form: the 95 % Wilson score interval
    (5, 10, 0.2366, 0.7634), (0, 20, 0.0, 0.1611), (20, 20, 0.8389, 1.0), (1, 20, 0.0089, 0.2361),
    (10, 20, 0.2993, 0.7007), (81, 263, 0.2553, 0.3662),
])
def test_wilson_interval_known_values(k, n, lo, hi):
    a, b = wilson_interval(k, n)
    assert a == pytest.approx(lo, abs=1e-4) and b == pytest.approx(hi, abs=1e-4)


def test_wilson_interval_is_symmetric_and_covers():
    for n in (5, 20, 50):
        for k in range(n + 1):
            lo, hi = wilson_interval(k, n)
            lo2, hi2 = wilson_interval(n - k, n)
            assert lo == pytest.approx(1 - hi2, abs=1e-12) and lo <= k / n <= hi
    # coverage of the 95 % interval for p = 0.3, n = 20, by simulation (Wilson's is close to nominal)
    rng = np.random.default_rng(0)
    ks = rng.binomial(20, 0.3, 4000)
    cover = np.mean([a <= 0.3 <= b for a, b in (wilson_interval(int(k), 20) for k in ks)])
    assert 0.93 <= cover <= 0.99


def test_wilson_interval_rejects_bad_counts():
    for k, n in ((3, 2), (-1, 5), (1, 0), (1.5, 4)):
        with pytest.raises(ValueError):
            wilson_interval(k, n)


def test_sigma_axis_locates_within_a_factor_1_5():
    ax = sigma_axis(2.0, 2e4)
    ratios = np.array(ax[1:]) / np.array(ax[:-1])
    assert ax[0] == 2.0 and ax[-1] >= 2e4 and np.all(np.abs(ratios - 1.5) < 0.01)


def test_breaking_sigma_and_interval():
    b = breaking_sigma([10, 15, 22.5, 33.8, 50.6], [0, 1, 9, 16, 20], 20)
    assert b.value == 33.8            # 9/20 < 1/2 at 22.5; 16/20 >= 1/2 at 33.8
    assert b.low == 15 and b.high == 33.8   # 15: upper < 1/2; 22.5: 9/20 is not confidently below; 33.8: lower > 1/2
    never = breaking_sigma([10, 20], [0, 3], 20)
    assert math.isinf(never.value) and never.label() == "> 20"
    first = breaking_sigma([10, 20], [15, 20], 20)
    assert first.value == 10 and first.low == 0.0
    with pytest.raises(ValueError, match="increase"):
        breaking_sigma([20, 10], [0, 0], 20)
