"""Closed-loop agreement and the in-process Table 1 grid (timings of the loops: suite ``engine``)."""

from __future__ import annotations

import time

import numpy as np

from ..bench import Row
from ..sim.loops import closed_loop, simulate, simulate_batch
from ..studies.paper import PaperSetup, make_controller, run_grid
from ..signals.reference import disturbance

__all__ = ["run"]


def run(repeats: int) -> list[Row]:
    """Engine vs interconnect agreement over 10 s, and the Table 1 grid inside this process."""
    setup = PaperSetup()
    T = setup.T
    d = disturbance(T, 6.0, seed=0, scaling="acceleration")
    rows = []
    for name in ("STA", "NF-SMC", "SMC"):
        ctrl = make_controller(name, setup)
        ref = simulate(closed_loop(ctrl), T, d).response
        fast = simulate_batch(ctrl, T, d)
        theta = np.column_stack([ref.outputs["theta[0]"], ref.outputs["theta[1]"]])
        diff = float(np.max(np.abs(fast.theta[0] - theta)))
        rows.append(Row(f"engine vs interconnect {name}, max |theta diff| over 10 s", diff, "rad", 1e-12,
                        note="sigma = 6 rad/s^2, Python blocks"))
    samples = []
    for _ in range(max(1, min(repeats, 3))):
        t0 = time.perf_counter()
        grid = run_grid(setup, workers=1)
        samples.append(time.perf_counter() - t0)
    n = sum(len(m) for m, _ in grid.values())
    rows.append(Row("Table 1 grid (2 ctrl x 5 sigma x 10 seeds x 10 s), in process", sorted(samples)[len(samples) // 2],
                    "s", 3.0, note=f"{n} runs on the engine, metrics included"))
    return rows
