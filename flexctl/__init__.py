"""flexctl: flexible-link robot models and controllers for python-control."""
from .params import ArmParameters
from .arm import FlexibleArm, ModelValidityError
from .plant import arm_plant, plant_signals
