"""The engine against the number of links: one 10 s STA closed loop of the two- and the three-link arm.

One run of `flexctl.engine.run` (1 kHz, 10 s, an eq. 41 move of every
joint, no disturbance, one thread, trajectories recorded) of the
super-twisting law with its default gains on the paper's two-link arm
(first-order model; the paper's move, 0 -> 0.5 rad in 3 s) and on three
0.5 m paper links of 2 modes each (the exact default; 0 -> (0.1, -0.1, 0.1) rad
in 1 s: with the two-link arm's gains the three-link chain leaves the
model's deflection range on the 0.5 rad move). The target of issue 16 is
a three-link run at most 3 times the two-link one (both on the exact default). The paper's arm is
also run with the exact model, with the foreshortened field, and with
the foreshortened field and the curvature energy, beside the first-order run.
A row whose arm the compiled engine or the laws cannot run yet says why
instead of a time.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from ..bench import Row, median_time
from ..model.params import ArmParameters

__all__ = ["ARMS", "run", "sta_run_time"]

#: the measured arms and their moves (thetaF, tf): the paper's two-link arm, three paper links
ARMS = {"two-link (paper, first-order)": (ArmParameters(model="first_order"), 0.5, 3.0),
        "three-link (3 x 0.5 m, 2 modes each, the exact default)": (ArmParameters.uniform(3), (0.1, -0.1, 0.1), 1.0),
        "two-link (paper, plain exact)": (ArmParameters(foreshortening=False, curvature=False), 0.5, 3.0),
        "two-link (paper, exact with foreshortening only)": (ArmParameters(curvature=False), 0.5, 3.0),
        "two-link (paper, the exact default)": (ArmParameters(), 0.5, 3.0)}
#: 10 s at 1 kHz
_T = np.arange(10001) * 1e-3


def sta_run_time(params: ArmParameters, repeats: int, thetaF: Any = 0.5, tf: Any = 3.0) -> float:
    """Median wall time [s] of one 10 s STA closed loop of the arm `params` on the engine (one thread).

    The move is eq. 41 from 0 to `thetaF` in `tf` per joint.

    Raises whatever the engine or the law raises for an arm they cannot run.
    """
    from ..controllers import super_twisting
    from ..native.engine import law_spec, pack_gains, reference_vector, run

    law = super_twisting(params, dt=1e-3).law
    spec = law_spec(law)
    n, nq = params.n_links, params.n_links + params.n_delta
    gains = pack_gains(spec, law.defaults)[None]
    d, x0 = np.zeros((1, n, _T.size)), np.zeros((1, 2 * nq))
    z0 = np.asarray(law.initial_state(), dtype=float)[None]
    ref = reference_vector(0.0, thetaF, tf, n)

    def once() -> None:
        out = run(spec, _T, gains, d, x0, z0, [params], ref, threads=1)
        if out.status[0] != 0:
            raise RuntimeError(f"the {n}-link STA run failed at sample {out.k_fail[0]} (status {out.status[0]})")

    return median_time(once, max(repeats, 3))


def run(repeats: int) -> list[Row]:
    """The two- and three-link run times and their ratio (target <= 3)."""
    load = f"load avg {os.getloadavg()[0]:.2f}"
    times: dict[str, float] = {}
    rows = []
    for name, (params, thetaF, tf) in ARMS.items():
        try:
            times[name] = sta_run_time(params, repeats, thetaF, tf)
        except Exception as exc:        # noqa: BLE001 -- reported in the table, not hidden
            rows.append(Row(f"10 s STA run on the engine, {name}", float("nan"), "ms",
                            note=f"unavailable: {type(exc).__name__}: {str(exc)[:120]}"))
            continue
        rows.append(Row(f"10 s STA run on the engine, {name}", 1e3 * times[name], "ms", note=f"1 thread, {load}"))
    two, three, *kinds = (times.get(k) for k in ARMS)
    default = kinds[-1]
    if default and three:
        rows.append(Row("  three-link / two-link run time (both the exact default)", three / default, "x", 3.0,
                        note=load))
    for name, t in zip(list(ARMS)[2:], kinds):
        if two and t:
            rows.append(Row(f"  {name.split('(paper, ')[1][:-1]} / first-order two-link run time", t / two, "x",
                            note=load))
    return rows
