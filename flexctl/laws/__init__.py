"""The control laws: sliding surfaces, the equivalent control, the neuro-fuzzy pieces and each law.

Layer 2 (docs/architecture.md). A law maps a measured state and a reference to torques; it works on one
state ``(n,)`` or a batch ``(nb, n)`` alike and knows nothing of python-control. The python-control blocks
that wrap the laws are in `flexctl.blocks`; the factories users call are re-exported by
`flexctl.controllers`. `flexctl.laws.registry` is the one controller table (key, factory, label, law,
C kind, gain layout, defaults) that the CLI, sweeps, tuning, studies and the engine read.
"""
