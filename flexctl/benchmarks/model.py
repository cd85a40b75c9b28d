"""C model benchmarks: one right-hand-side call of ``fmu/arm_model.c``, every model kind vs first order.

One ``arm_rhs`` call is B(q), h(q, q'), the elastic and damping forces and
the Cholesky solve. It is timed inside C (``arm_flat_rhs_time``: a loop of
20000 calls, no Python in between), as the fastest of the repeats' medians
interleaved over the cases, so that the ratio compares like with like on a
shared machine. Target of issue 16: the exact model costs at most 1.5 times
the first-order model on the paper's arm (two links, two modes per link).
"""

from __future__ import annotations

import os
import statistics

import numpy as np

from ..bench import Row

__all__ = ["run", "rhs_times"]

#: calls per timing loop
CALLS = 20000


def rhs_times(params: list, repeats: int) -> list[float]:
    """Time of one C ``arm_rhs`` call [ns] for each parameter set (median over rounds, cases interleaved)."""
    from ..model.arm import FlexibleArm
    from ..native.engine import model_library, pack_arm, pack_params

    timers = []
    for p in params:
        arm, lib = FlexibleArm(p), model_library(p.modes_per_link)
        data, pp = pack_arm(p), pack_params(p)
        x = np.zeros(2 * arm.n_q)
        x[:arm.n_links] = 0.3
        x[arm.n_links:arm.n_q] = 1e-3       # deformed links
        x[arm.n_q:] = 0.1
        u = np.full(2 * arm.n_links, 0.05)
        keep = (data, pp, x, u)
        timers.append((lib.arm_flat_rhs_time, tuple(a.ctypes.data for a in keep), keep))
    samples: list[list[float]] = [[] for _ in params]
    for _ in range(max(3, repeats)):
        for k, (fn, ptrs, _) in enumerate(timers):
            samples[k].append(fn(*ptrs, CALLS))
    return [statistics.median(s) for s in samples]


def run(repeats: int) -> list[Row]:
    """The C right-hand side of both models, two and three links."""
    from ..model.params import ArmParameters

    plain = dict(model="exact", foreshortening=False, curvature=False)     # the exact energy, linear beam
    cases = [ArmParameters(model="first_order"), ArmParameters(**plain),
             ArmParameters(n_links=3, n_modes=2, **plain),
             ArmParameters(n_links=3, n_modes=(1, 2, 3), **plain),
             ArmParameters(model="exact", foreshortening=True, curvature=False),
             ArmParameters(model="exact", foreshortening=True, curvature=True)]
    first, exact, three, mixed, fs, fsc = rhs_times(cases, repeats)
    load = "load avg {:.2f}".format(os.getloadavg()[0])
    return [
        Row("C arm_rhs call, first-order model, 2 links x 2 modes", first, "ns", None, note=load),
        Row("C arm_rhs call, plain exact model, 2 links x 2 modes", exact, "ns", None),
        Row("  plain exact / first-order cost, 2 links x 2 modes", exact / first, "x", 1.5,
            note="same run, cases interleaved"),
        Row("C arm_rhs call, plain exact model, 3 links x 2 modes", three, "ns", None),
        Row("C arm_rhs call, plain exact model, 3 links x (1, 2, 3) modes", mixed, "ns", None),
        Row("C arm_rhs call, exact + foreshortening, 2 links x 2 modes", fs, "ns", None),
        Row("C arm_rhs call, exact + foreshortening + curvature (the default), 2 links x 2 modes", fsc, "ns", None),
        Row("  exact + fs / first-order cost, 2 links x 2 modes", fs / first, "x", None,
            note="same run, cases interleaved"),
        Row("  exact + fs + curv / first-order cost, 2 links x 2 modes", fsc / first, "x", None,
            note="same run, cases interleaved"),
    ]
