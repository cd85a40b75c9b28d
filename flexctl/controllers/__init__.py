"""Sliding-mode controllers for the flexible arm as python-control blocks.

- `smc`: classic SMC (eq. 20, corrected);
- `super_twisting`: STA, simplified (eqs. 14-15) or saturated (eqs. 7-11);
- `nf_smc`: neuro-fuzzy SMC (eqs. 28-40, corrected);
- `computed_torque`: computed-torque PD baseline (the SMC law with ``kc = 0``);
- `composite_smc`: slow joint STA plus a fast modal-damping loop (`fast_gain`);

plus the gain helpers `levant_gains`, `moreno_osorio_k2`, `sta_bound_gains`,
`smc_gain`, and the shared pieces (sliding surface, equivalent control,
neuro-fuzzy network, fuzzy gain) in their own modules.
"""

from ..laws.composite import composite_smc, fast_gain
from ..laws.computed_torque import computed_torque
from ..laws.equivalent_control import EquivalentControl
from ..laws.gains import levant_gains, moreno_osorio_k2, smc_gain, sta_bound_gains
from ..laws.nf_smc import nf_smc
from ..laws.smc import smc
from ..laws.super_twisting import super_twisting

__all__ = ["smc", "super_twisting", "nf_smc", "levant_gains", "moreno_osorio_k2",
           "sta_bound_gains", "smc_gain", "EquivalentControl", "composite_smc", "fast_gain", "computed_torque"]
