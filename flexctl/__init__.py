"""flexctl: flexible-link robot models and controllers for python-control.

The plant is the planar two-link flexible arm of De Luca & Siciliano (1991)
with clamped-mass assumed modes; `arm_plant` wraps it as a
`control.NonlinearIOSystem`. The controllers (`smc`, `super_twisting`,
`nf_smc`) are blocks too; `closed_loop` wires them to the plant by signal
name, `simulate_batch` runs the same sampled-data loop for many runs at
once, `sweep` runs Monte Carlo robustness studies, and `flexctl.fmu`
builds the plant as a native co-simulation FMU.

The reference block of eq. 41 is `flexctl.reference.reference`. Results
(`LoopResult`, `BatchResult`) save, load, plot and report their metrics
(`flexctl.results`); `plot_tip_path` draws the end effector's x-y path.
"""

from ._moved import install as _install_moved, register_loaded as _register_moved

_install_moved()

from .model.params import ArmParameters
from .model.modes import LinkModes, arm_modes, clamped_mass_modes, frequency_roots
from .model.arm import Energy, FlexibleArm, ModelValidityError
from .blocks.plant import arm_plant, plant_signals
from .analysis.modal import ModalResult, frequency_map, linearize_arm, modal_analysis
from .controllers import (composite_smc, computed_torque, levant_gains, nf_smc, smc, sta_bound_gains,
                          super_twisting)
from .sim.loops import closed_loop, simulate, simulate_batch, zoh_plant
from .signals.reference import disturbance
from .studies.sweep import SweepGrid, sweep
from .sim.results import load_result, plot_tip_path, save_result
from .analysis.shaping import modal_shaper, shaped_reference

__all__ = [
    "ArmParameters",
    "LinkModes", "arm_modes", "clamped_mass_modes", "frequency_roots",
    "Energy", "FlexibleArm", "ModelValidityError",
    "arm_plant", "plant_signals",
    "ModalResult", "frequency_map", "linearize_arm", "modal_analysis",
    "smc", "super_twisting", "nf_smc", "composite_smc", "computed_torque", "levant_gains", "sta_bound_gains",
    "modal_shaper", "shaped_reference",
    "closed_loop", "simulate", "simulate_batch", "zoh_plant", "disturbance",
    "SweepGrid", "sweep", "fmu",
    "load_result", "save_result", "plot_tip_path",
]

from ._version import __version__

_register_moved()


def __getattr__(name: str):
    """`flexctl.fmu` is imported on first use, so that ``python -m flexctl.fmu`` runs it cleanly."""
    if name == "fmu":
        import importlib

        return importlib.import_module(".fmu", __name__)
    raise AttributeError(f"module 'flexctl' has no attribute {name!r}")
