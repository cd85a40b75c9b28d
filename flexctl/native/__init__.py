"""The compiled C twin: the closed-loop engine and its bindings.

Layer 3 (docs/architecture.md). The C sources live in ``fmu/`` (shipped as ``flexctl/fmu_src``).
"""
