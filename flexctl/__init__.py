"""flexctl: flexible-link robot models and controllers for python-control.

The plant is the planar two-link flexible arm of De Luca & Siciliano (1991)
with clamped-mass assumed modes; `arm_plant` wraps it as a
`control.NonlinearIOSystem`.
"""

from .params import ArmParameters
from .modes import LinkModes, arm_modes, clamped_mass_modes, frequency_roots
from .arm import Energy, FlexibleArm, ModelValidityError
from .plant import arm_plant, plant_signals
from .modal import ModalResult, frequency_map, linearize_arm, modal_analysis

__all__ = [
    "ArmParameters",
    "LinkModes", "arm_modes", "clamped_mass_modes", "frequency_roots",
    "Energy", "FlexibleArm", "ModelValidityError",
    "arm_plant", "plant_signals",
    "ModalResult", "frequency_map", "linearize_arm", "modal_analysis",
]

__version__ = "0.1.0"
