"""python-control adapters: the plant and controller `NonlinearIOSystem` blocks.

Layer 4 (docs/architecture.md). Blocks wrap the model (`flexctl.model`) and the laws (`flexctl.laws`) and
never re-derive physics.
"""
