"""Signals around the loop: the eq. 41 reference and eq. 42 disturbance, input shapers, sensors.

Layer 2 (docs/architecture.md), beside the laws.
"""
