"""Simulation: the sampled-data loops (`closed_loop`, `simulate`, `simulate_batch`), results, metrics.

Layer 5 (docs/architecture.md).
"""
