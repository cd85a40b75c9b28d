"""Statistics of Monte Carlo robustness: Wilson intervals, a geometric sigma axis, the breaking sigma.

A divergence fraction ``k/n`` from ``n`` seeds is reported with its 95 %
Wilson score interval (Wilson 1927; Brown, Cai & DasGupta 2001 recommend it
over the normal interval for small ``n`` and fractions near 0 or 1)::

    centre = (p + z^2/(2n)) / (1 + z^2/n),
    half   = z sqrt(p (1 - p)/n + z^2/(4 n^2)) / (1 + z^2/n),    p = k/n, z = 1.96.

The *breaking sigma* of a controller is the smallest sigma of a geometric
axis (ratio 1.5 by default, so it is located within a factor 1.5) at which
at least half of the seeds diverge. Its interval runs from the largest sigma
whose Wilson upper bound is below one half (there, fewer than half diverge
with 95 % confidence) to the smallest sigma whose Wilson lower bound is
above one half.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

__all__ = ["Z95", "wilson_interval", "sigma_axis", "BreakingSigma", "breaking_sigma", "bisect_first"]

#: The two-sided 95 % normal quantile.
Z95 = 1.959963984540054


def wilson_interval(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a binomial fraction ``k/n``.

    Raises
    ------
    ValueError
        Unless ``0 <= k <= n`` are integers and ``n >= 1``.

    Examples
    --------
    >>> from flexctl.stats import wilson_interval
    >>> [round(v, 4) for v in wilson_interval(5, 10)]
    [0.2366, 0.7634]
    >>> [round(v, 4) for v in wilson_interval(0, 20)]
    [0.0, 0.1611]
    """
    for name, v in (("k", k), ("n", n)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
            raise ValueError(f"{name} must be an integer, got {v!r}")
    if n < 1 or not 0 <= k <= n:
        raise ValueError(f"need 0 <= k <= n and n >= 1, got k={k!r}, n={n!r}")
    if not (math.isfinite(z) and z > 0):
        raise ValueError(f"z must be > 0, got {z!r}")
    p = k / n
    den = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    lo = 0.0 if k == 0 else max(0.0, centre - half)        # exact ends: no rounding residue at 0 and 1
    hi = 1.0 if k == n else min(1.0, centre + half)
    return lo, hi


def sigma_axis(lo: float = 1.0, hi: float = 5000.0, ratio: float = 1.5) -> tuple[float, ...]:
    """The geometric sigma axis ``lo * ratio^j`` up to the first value >= `hi` (rounded to 3 digits).

    Examples
    --------
    >>> from flexctl.stats import sigma_axis
    >>> sigma_axis(4.0, 20.0)
    (4.0, 6.0, 9.0, 13.5, 20.2)
    """
    if not (lo > 0 and hi > lo and ratio > 1):
        raise ValueError(f"need 0 < lo < hi and ratio > 1, got lo={lo!r}, hi={hi!r}, ratio={ratio!r}")
    out, v = [], float(lo)
    while True:
        out.append(float(f"{v:.3g}"))
        if v >= hi:
            return tuple(out)
        v *= ratio


@dataclass(frozen=True)
class BreakingSigma:
    """Breaking sigma with its interval, from divergence counts on a sigma axis.

    ``value`` is inf if fewer than half diverge everywhere on the axis;
    ``low``/``high`` bound it (``high`` inf when no sigma of the axis is
    confidently above one half).
    """

    value: float
    low: float
    high: float
    sigmas: tuple
    diverged: tuple
    n: int

    def label(self) -> str:
        """``"60 [40, 90]"``-style text for tables.

        Examples
        --------
        >>> from flexctl.stats import breaking_sigma
        >>> breaking_sigma([10, 20, 40, 80], [0, 2, 11, 20], 20).label()
        '40 [20, 80]'
        """
        f = lambda v: "inf" if math.isinf(v) else f"{v:.3g}"  # noqa: E731
        return f"> {f(self.sigmas[-1])}" if math.isinf(self.value) else f"{f(self.value)} [{f(self.low)}, {f(self.high)}]"


def breaking_sigma(sigmas: Sequence[float], diverged: Sequence[int], n: int) -> BreakingSigma:
    """The breaking sigma of divergence counts `diverged` (of `n` seeds) at increasing `sigmas`.

    Examples
    --------
    >>> from flexctl.stats import breaking_sigma
    >>> b = breaking_sigma([10, 20, 40, 80], [0, 2, 11, 20], 20)
    >>> b.value, b.low, b.high
    (40.0, 20.0, 80.0)
    """
    s = [float(v) for v in sigmas]
    k = [int(v) for v in diverged]
    if len(s) != len(k) or not s:
        raise ValueError(f"sigmas and diverged must have the same non-zero length, got {len(s)} and {len(k)}")
    if any(b <= a for a, b in zip(s, s[1:])):
        raise ValueError(f"sigmas must increase, got {s}")
    ci = [wilson_interval(x, n) for x in k]
    value = next((v for v, x in zip(s, k) if 2 * x >= n), math.inf)
    below = [v for v, (_, hi) in zip(s, ci) if hi < 0.5 and v <= value]
    above = [v for v, (lo, _) in zip(s, ci) if lo > 0.5 and v >= value]
    return BreakingSigma(value, below[-1] if below else 0.0, above[0] if above else math.inf, tuple(s), tuple(k), n)


def bisect_first(n: int, broken: Callable[[int], bool]) -> tuple[int, int]:
    """Bisection for the first of `n` ordered levels at which `broken` holds (taken as monotone).

    Returns ``(lo, hi)`` with ``hi - lo == 1``: `broken` is false at `lo`
    (or ``lo == -1``) and true at `hi` (or ``hi == n``: never broken).
    Evaluates `broken` about ``log2(n)`` times.

    Examples
    --------
    >>> from flexctl.stats import bisect_first
    >>> bisect_first(10, lambda j: j >= 7)
    (6, 7)
    >>> bisect_first(4, lambda j: False)
    (3, 4)
    """
    lo, hi = -1, n
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if broken(mid):
            hi = mid
        else:
            lo = mid
    return lo, hi
