"""Simulation: the sampled-data loops (`closed_loop`, `simulate`, `simulate_batch`), results, metrics.

Modules: `loops` (interconnects and `simulate`; re-exports the rest of the
public loop API), `zoh` (the ZOH plant and the one Python RK4), `batch`
(`simulate_batch`, the fast path and its Python fallback), `records` (the
result types), `results` (save, load, metrics, display; re-exports `plots`),
`plots` (result figures), `metrics`.

Layer 5 (docs/architecture.md).
"""
