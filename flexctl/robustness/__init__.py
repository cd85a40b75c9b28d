"""Robustness that names its uncertainty: the box of true plants and the atlas over it.

`UncertaintyBox` and `DEFAULT_BOX` (`flexctl.robustness.box`) say which
plants a claim holds for; the controllers always keep their nominal model.
"""

from .box import DEFAULT_BOX, HEATMAP_GROUP, REFERENCE_FRICTION, Axis, Plants, UncertaintyBox

__all__ = ["Axis", "UncertaintyBox", "Plants", "DEFAULT_BOX", "REFERENCE_FRICTION", "HEATMAP_GROUP"]
