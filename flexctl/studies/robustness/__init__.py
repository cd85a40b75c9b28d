"""Robustness that names its uncertainty: the box of true plants and the atlas over it.

`UncertaintyBox` and `DEFAULT_BOX` (`flexctl.robustness.box`) say which
plants a claim holds for; `atlas` (`flexctl.robustness.runs`) runs every
controller over box x sigma x seeds on the engine and reports divergence
(and who failed), precision, residual tip vibration and peak torque;
`flexctl.robustness.heatmap` draws it. The controllers always keep their
nominal model.
"""

from .box import DEFAULT_BOX, HEATMAP_GROUP, REFERENCE_FRICTION, Axis, Plants, UncertaintyBox
from .runs import CONTROLLERS, AtlasResult, atlas, default_plants, make_controller, who_failed

__all__ = ["Axis", "UncertaintyBox", "Plants", "DEFAULT_BOX", "REFERENCE_FRICTION", "HEATMAP_GROUP",
           "CONTROLLERS", "atlas", "AtlasResult", "default_plants", "make_controller", "who_failed"]
