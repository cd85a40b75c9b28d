"""Plant benchmarks: one right-hand-side call, and a 10 s free vibration."""

from __future__ import annotations

import numpy as np
import control as ct

from ..bench import Row, median_time
from ..blocks.plant import arm_plant

__all__ = ["run"]


def run(repeats: int) -> list[Row]:
    """Time the plant right-hand side and a 10 s open-loop simulation."""
    plant = arm_plant()
    x = np.zeros(plant.nstates)
    x[2], x[4] = 0.02, 0.005            # deformed links
    x[7] = 0.1
    u = np.zeros(plant.ninputs)
    rhs = median_time(lambda: plant._rhs(0.0, x, u), repeats, number=2000)
    direct = median_time(lambda: plant.updfcn(0.0, x, u, plant.params), repeats, number=2000)
    T = np.linspace(0.0, 10.0, 1001)
    U = np.zeros((plant.ninputs, T.size))
    sim = median_time(lambda: ct.input_output_response(
        plant, T, U, X0=x, solve_ivp_method="RK45", solve_ivp_kwargs=dict(rtol=1e-8, atol=1e-10)),
        max(1, repeats // 2))
    return [
        Row("plant rhs call (python-control _rhs)", rhs * 1e6, "us", 25.0, note="2 modes/link"),
        Row("plant rhs call (updfcn direct)", direct * 1e6, "us", 25.0),
        Row("10 s free vibration, input_output_response rtol 1e-8", sim, "s", None, note="RK45, 1001 points"),
    ]
