"""Engine benchmarks: the compiled closed loop beside the python-control loop, measured in one run.

Figures of the engine issue: one 10 s NF-SMC run on the engine and its ratio
to the interconnect loop; the throughput of a batch of 64 such runs on one
thread (runs per second per core, Python-side packing and result assembly
included); the Table 1 grid and a 1000-run ``flexctl sweep``
as whole processes (start-up included); the interconnect loop with Python
and with C-backed blocks; the sweep on 2 workers vs 1. Every row notes the
machine's load average at the time it was taken.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time

from ..bench import Row, median_time

__all__ = ["run", "batch_throughput"]

#: runs in the one-thread batch of the throughput figure
BATCH = 64

_TABLE1 = ("from flexctl.paper import PaperSetup, run_grid; "
           "g = run_grid(PaperSetup(), workers=1); assert sum(len(m) for m, _ in g.values()) == 100")
#: 2 controllers x 5 sigma x 20 seeds x 5 payloads = 1000 runs of 10 s
_SWEEP_ARGS = ["sweep", "--controllers", "sta,nfsmc", "--sigma", "0,6,20,60,120", "--seeds", "20",
               "--mp", "0.08,0.09,0.1,0.11,0.12", "--t-end", "10", "--quiet"]


def _load() -> str:
    return "load avg {:.2f}".format(os.getloadavg()[0])


def _wall(cmd: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    return time.perf_counter() - t0


def _flexctl(*args: str) -> list[str]:
    return [sys.executable, "-m", "flexctl", *args]


def batch_throughput(repeats: int, nb: int = BATCH, name: str = "NF-SMC") -> float:
    """Median runs per second of one thread on a batch of `nb` 10 s runs (distinct disturbances).

    Everything `simulate_batch` does is inside the timing: validation, packing,
    the engine, the `BatchResult` (tip deflections, failure messages).
    """
    import numpy as np

    from ..sim.loops import simulate_batch
    from ..studies.paper import PaperSetup, make_controller
    from ..signals.reference import disturbance

    setup = PaperSetup()
    T = setup.T
    d = np.stack([disturbance(T, 6.0, seed=s, scaling="acceleration") for s in range(nb)])
    ctrl = make_controller(name, setup)
    return nb / median_time(lambda: simulate_batch(ctrl, T, d, threads=1), max(repeats, 3))


def run(repeats: int) -> list[Row]:
    """The engine's figures beside the interconnect loop, measured in this process."""
    import flexctl
    from ..native.engine import engine_library
    from ..sim.loops import closed_loop, simulate, simulate_batch
    from ..studies.paper import PaperSetup, make_controller
    from ..signals.reference import disturbance

    engine_library(2)                               # compile once, outside the timings
    setup = PaperSetup()
    T = setup.T
    d = disturbance(T, 6.0, seed=0, scaling="acceleration")
    n = max(1, min(repeats, 3))
    rows = []
    ctrl = make_controller("NF-SMC", setup)
    eng = median_time(lambda: simulate_batch(ctrl, T, d), max(repeats, 5))
    loops = {}
    for name in ("STA", "NF-SMC", "SMC"):
        py = closed_loop(make_controller(name, setup))
        cb = closed_loop(make_controller(name, setup, backend="c"), flexctl.arm_plant(backend="c"))
        loops[name] = (median_time(lambda: simulate(py, T, d), n), median_time(lambda: simulate(cb, T, d), n))
    ic = loops["NF-SMC"][0]
    rows.append(Row("one 10 s NF-SMC run, engine", 1e3 * eng, "ms", 40.0, note=_load()))
    rows.append(Row("  speed-up vs 10 s NF-SMC interconnect (same run)", ic / eng, "x", 60.0,
                    higher_is_better=True, note=f"interconnect {ic:.2f} s"))
    per_core = batch_throughput(repeats)
    rows.append(Row(f"batch of {BATCH} x 10 s NF-SMC runs on 1 thread: runs per second per core", per_core,
                    "runs/s", 111.0 / 2, higher_is_better=True,
                    note=f"{1e3 / per_core:.1f} ms per run, Python overhead included; {_load()}"))
    for name, (py, cb) in loops.items():
        rows.append(Row(f"10 s interconnect {name}, Python blocks", py, "s", 3.0, note=_load()))
        rows.append(Row(f"10 s interconnect {name}, C-backed plant + controller", cb, "s", 1.5,
                        note=f"{py / cb:.2f}x faster than Python blocks"))
    t1 = sorted(_wall([sys.executable, "-c", _TABLE1]) for _ in range(n))[n // 2]
    rows.append(Row("Table 1 grid (2 ctrl x 5 sigma x 10 seeds x 10 s), process start included", t1, "s", 3.0,
                    note=f"1 process, {_load()}"))
    walls = {}
    for workers in (2, 1):
        with tempfile.TemporaryDirectory() as tmp:
            walls[workers] = _wall(_flexctl(*_SWEEP_ARGS, "--workers", str(workers), "--out", tmp))
    rows.append(Row("1000-run flexctl sweep (10 s runs), 2 workers", walls[2], "s", 60.0,
                    note=f"process start included, {_load()}"))
    rows.append(Row("1000-run flexctl sweep, 1 worker", walls[1], "s"))
    rows.append(Row("  sweep speed-up, 2 vs 1 workers", walls[1] / walls[2], "x", 1.8, higher_is_better=True,
                    note="nothing else of ours running; see load avg"))
    return rows
