"""Build the plant as a native FMU (FMI 2.0 or FMI 3.0, Co-Simulation and Model Exchange).

The C sources in ``fmu/`` are the C twin of `flexctl.arm` (see
``fmu/arm_model.h``). Everything that depends on the physical parameters is
computed in Python -- the mode data and the constant matrices ``A0``,
``A1``, ``G``, ``K`` of `flexctl.FlexibleArm` -- and baked into two generated
headers, ``arm_config.h`` (sizes, value references, log categories) and
``arm_data.h`` (numbers) by `flexctl.native.codegen`. ``modelDescription.xml``
(`flexctl.fmi.description`) is generated from `flexctl.plant.plant_signals`,
the same table that names the python-control block's signals, so that the two
cannot drift.

Tunable in the FMU (``causality="parameter"``, ``variability="tunable"``):
the damping ratios ``zeta1``, ``zeta2`` and the joint friction
``viscous1``, ``viscous2``, ``coulomb1``, ``coulomb2``, ``coulomb_velocity``,
plus the integrator settings ``solver_atol`` and ``solver_h_max`` (the
relative tolerance is the FMI experiment tolerance). Everything that
changes the modes (lengths, densities, rigidities, hub and payload masses and
inertias, ``n_modes``) is fixed at build time; those values can be read
from the FMU (``causality="local"``, ``variability="constant"``) but not set.

This module is the public face of `flexctl.fmi` and `flexctl.native`: it
re-exports their public names (the same objects); the code lives there.

Command line::

    python -m flexctl.fmu build [--fmi-version 2|3] [--params file.json] -o arm.fmu

Examples
--------
>>> import flexctl.fmu, flexctl.fmi.plant
>>> flexctl.fmu.build is flexctl.fmi.plant.build
True
"""

from __future__ import annotations

# CFLAGS, CONTROLLER_STEP, DEFAULT_STEP_SIZE, DEFAULT_STOP_TIME, LOG_CATEGORIES, LS_REF_NAME and
# LS_REF_VERSION were public names of this module too (not in __all__): they stay importable.
from .cli.fmu import main
from .fmi.controller import CONTROLLER_STEP, CONTROLLERS, build_controller, controller_inputs
from .fmi.description import (DEFAULT_STEP_SIZE, DEFAULT_STOP_TIME, MODEL_IDENTIFIER, Dependencies,
                              model_dependencies, model_variables, source_date_epoch)
from .fmi.plant import build
from .fmi.probe import ModelProbe
from .fmi.reference import LS_REF_DIR, LS_REF_NAME, LS_REF_VERSION, reference_result
from .fmi.ssp import build_ssp
from .native.codegen import arm_data_parts, model_headers
from .native.toolchain import CFLAGS, BuildError, fmi_headers_dir, require_compiler, source_dir
from .native.variables import (DEFAULT_TOLERANCE, LOG_CATEGORIES, SOLVER_SETTINGS, TUNABLE, Variable,
                               nominal_values, tunable)

__all__ = [
    "BuildError",
    "MODEL_IDENTIFIER",
    "TUNABLE",
    "SOLVER_SETTINGS",
    "DEFAULT_TOLERANCE",
    "Variable",
    "Dependencies",
    "model_variables",
    "model_dependencies",
    "reference_result",
    "LS_REF_DIR",
    "nominal_values",
    "source_dir",
    "source_date_epoch",
    "fmi_headers_dir",
    "build",
    "build_controller",
    "build_ssp",
    "controller_inputs",
    "CONTROLLERS",
    "arm_data_parts",
    "tunable",
    "model_headers",
    "require_compiler",
    "ModelProbe",
    "main",
]

if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
