"""FMU benchmarks: one C right-hand-side call, fmpy.simulate_fmu, raw doStep loops.

All runs are a 10 s free vibration of the default arm (links deformed,
joint 2 moving, no torque) at the FMU's default tolerance. The FMU is built
once into a temporary directory (needs a C compiler).
"""

from __future__ import annotations

import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from ..bench import Row, median_time
from ..model.params import ArmParameters

__all__ = ["run"]

_START = {"delta[0]": 0.02, "delta[2]": 0.005, "dtheta[1]": 0.1}   # as the plant benchmark


def run(repeats: int) -> list[Row]:
    """Time the FMU's C model, fmpy.simulate_fmu and raw doStep loops."""
    from fmpy import extract, instantiate_fmu, read_model_description, simulate_fmu

    from ..fmi.plant import build
    from ..fmi.probe import ModelProbe
    from ..native.toolchain import BuildError
    from ..native.variables import DEFAULT_TOLERANCE
    from ..blocks.plant import plant_signals

    p = ArmParameters()
    names = plant_signals(p.n_modes).names("states")
    x0 = np.array([_START.get(n, 0.0) for n in names])
    u0 = np.zeros(4)
    with tempfile.TemporaryDirectory(prefix="flexctl-bench-fmu-") as tmp:
        try:
            fmu = build(Path(tmp) / "arm.fmu", p)
        except BuildError as exc:   # e.g. no C compiler: say so in the table, measure nothing
            return [Row("FMU benchmarks", float("nan"), "-", note=f"skipped: {str(exc).splitlines()[0]}")]
        probe = ModelProbe(fmu, Path(tmp) / "probe")
        rhs = statistics.median(probe.time_rhs(p, x0, u0, 200_000) for _ in range(max(1, repeats)))

        def c_loop(H: float) -> float:
            n = int(round(10.0 / H))
            walls = [probe.time_steps(p, x0, u0, H, n, DEFAULT_TOLERANCE)[0] for _ in range(max(1, repeats))]
            return 10.0 / statistics.median(walls)

        sim = median_time(lambda: simulate_fmu(str(fmu), stop_time=10.0, output_interval=1e-3,
                                               start_values=_START), max(1, repeats // 2))
        unz = extract(fmu, unzipdir=Path(tmp) / "x")
        md = read_model_description(unz)
        vr = {v.name: v.valueReference for v in md.modelVariables}

        def fmpy_loop() -> float:
            slave = instantiate_fmu(unz, md, fmi_type="CoSimulation")
            slave.setupExperiment(tolerance=DEFAULT_TOLERANCE)
            slave.enterInitializationMode()
            slave.setReal([vr[n] for n in _START], list(_START.values()))
            slave.exitInitializationMode()
            t0 = time.perf_counter()
            for k in range(10_000):
                slave.doStep(k * 1e-3, 1e-3)
            wall = time.perf_counter() - t0
            slave.terminate()
            slave.freeInstance()
            return wall

        loop = statistics.median(fmpy_loop() for _ in range(max(1, repeats // 2)))
        c1, c100 = c_loop(1e-3), c_loop(0.1)
    note = f"rtol {DEFAULT_TOLERANCE:g}, 2 modes/link"
    return [
        Row("FMU C rhs call (arm_rhs, timed inside C)", rhs * 1e6, "us", 2.0, note="200k calls, 2 modes/link"),
        Row("FMU 10 s at 1 ms, fmpy.simulate_fmu (FMI 2 CS)", sim, "s", 0.5, note=note),
        Row("FMU raw doStep loop, 1 ms steps, fmpy ctypes", 10.0 / loop, "x real time", 1e4, True, note),
        Row("FMU doStep work in C (arm_solver_advance), 1 ms steps", c1, "x real time", 1e4, True, note),
        Row("FMU doStep work in C (arm_solver_advance), 0.1 s steps", c100, "x real time", 1e4, True, note),
    ]
