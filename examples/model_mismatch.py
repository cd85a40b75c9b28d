"""Model mismatch: each controller on true plants other than its nominal model (docs/controllers.md).

sigma = 0, the paper's 10 s move and gains (`flexctl.paper.PaperSetup`), one
engine batch per controller with one true plant per run. Prints the
Markdown table of docs/controllers.md: the precision (max |e| over
t >= 4 s) or the time at which the run leaves the model's validity range.
"""

from __future__ import annotations

import numpy as np

from flexctl.loops import simulate_batch
from flexctl.metrics import Trajectory, compute_metrics
from flexctl.paper import PaperSetup, make_controller


def main() -> str:
    """The table as Markdown (also printed)."""
    setup = PaperSetup()
    p0 = setup.arm                      # the nominal model of the paper's controllers (first order)
    cases = [("mp = 0.105 kg (+5 %)", p0.replace(mp=0.105)), ("mp = 0.12 kg (+20 %)", p0.replace(mp=0.12)),
             ("mp = 0.15 kg (+50 %)", p0.replace(mp=0.15)),
             ("EI1 = 0.95 (−5 %)", p0.replace(EI1=0.95 * p0.EI1)),
             ("EI1 = 1.05 (+5 %)", p0.replace(EI1=1.05 * p0.EI1))]
    cells: dict[str, list[str]] = {c: [] for c, _ in cases}
    for name in ("STA", "NF-SMC", "SMC"):
        b = simulate_batch(make_controller(name, setup), setup.T, np.zeros((len(cases), 2, setup.T.size)),
                           arm=[a for _, a in cases], theta0=setup.theta0, thetaF=setup.thetaF, tf=setup.tf)
        for i, (c, _) in enumerate(cases):
            if b.diverged[i]:
                cells[c].append(f"diverges at {b.t_diverged[i]:.1f} s")
            else:
                m = compute_metrics(Trajectory.from_batch(b, i), setup.theta0, setup.thetaF, setup.tf)
                mant, exp = f"{m.precision:.1e}".split("e")
                cells[c].append(f"{m.precision:.2g} rad" if m.precision >= 0.01 else f"{mant}e{int(exp)} rad")
    lines = ["| true arm (nominal: the paper's arm) | STA | NF-SMC | SMC |", "|---|---|---|---|"]
    lines += [f"| {c} | " + " | ".join(r) + " |" for c, r in cells.items()]
    table = "\n".join(lines)
    print(table)
    return table


if __name__ == "__main__":
    main()
