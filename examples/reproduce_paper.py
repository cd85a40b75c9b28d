"""Regenerate the paper's Figures 2-11 and Table 1 with our numbers.

Usage: python examples/reproduce_paper.py [output_folder]

Writes PNGs and Markdown/CSV tables into the folder (default
./flexctl-out/paper) and prints Table 1 and the breaking sigma. Takes about
20 s on two cores. Every table's .md file ends with what each column means.
"""

import sys
import time

from flexctl.paper import reproduce

t0 = time.perf_counter()
rep = reproduce(sys.argv[1] if len(sys.argv) > 1 else "flexctl-out/paper")
print((rep.out_dir / "table1.md").read_text())
print((rep.out_dir / "breaking_sigma.md").read_text())
print((rep.out_dir / "vibration.md").read_text())
print((rep.out_dir / "decoupling.md").read_text())
print(f"wrote {len(rep.files)} files into {rep.out_dir} in {time.perf_counter() - t0:.0f} s")
