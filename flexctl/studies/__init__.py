"""Studies: the paper's reproduction, the tuned comparison, tuning, vibration, robustness, sweeps.

Layer 6 (docs/architecture.md): everything that runs many simulations and reports tables and figures.
"""
