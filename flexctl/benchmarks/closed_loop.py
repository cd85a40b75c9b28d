"""Closed-loop benchmarks: 10 s at 1 kHz through ct.interconnect, the Table 1 grid, agreement."""

from __future__ import annotations

import time

import numpy as np

from ..bench import Row, median_time
from ..loops import closed_loop, simulate, simulate_batch
from ..paper import PaperSetup, make_controller, run_grid
from ..reference import disturbance

__all__ = ["run"]


def run(repeats: int) -> list[Row]:
    """Time 10 s of sampled-data closed loop per controller and the Table 1 grid."""
    setup = PaperSetup()
    T = setup.T
    d = disturbance(T, 6.0, seed=0, scaling="acceleration")
    rows = []
    for name in ("STA", "NF-SMC", "SMC"):
        loop = closed_loop(make_controller(name, setup))
        sec = median_time(lambda: simulate(loop, T, d), max(1, min(repeats, 3)))
        rows.append(Row(f"10 s closed loop {name}, interconnect, 1 kHz", sec, "s", 3.0,
                        note="ct.interconnect + input_output_response, sigma = 6"))
    ctrl = make_controller("NF-SMC", setup)
    ref = simulate(closed_loop(ctrl), T, d).response
    fast = simulate_batch(ctrl, T, d)
    theta = np.column_stack([ref.outputs["theta[0]"], ref.outputs["theta[1]"]])
    diff = float(np.max(np.abs(fast.theta[0] - theta)))
    rows.append(Row("fast path vs interconnect, max |theta diff| over 10 s", diff, "rad", 1e-6,
                    note="NF-SMC, sigma = 6 rad/s^2"))
    t0 = time.perf_counter()
    grid = run_grid(setup, processes=2)
    wall = time.perf_counter() - t0
    n = sum(len(m) for m, _ in grid.values())
    rows.append(Row("Table 1 grid (2 ctrl x 5 sigma x 10 seeds x 10 s), fast path", wall, "s", 30.0,
                    note=f"{n} runs, 2 processes, batched numpy"))
    return rows
