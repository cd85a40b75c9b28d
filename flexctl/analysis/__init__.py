"""Linear analysis of the arm and its loops: modal analysis, Bode plots, stability margins.

Layer 5 (docs/architecture.md), beside the simulations.
"""
