"""The import paths that the layer packages replaced, kept as aliases.

flexctl's modules moved into layer packages (`flexctl.model`,
`flexctl.laws`, `flexctl.blocks`, ...; see docs/architecture.md). The old
paths that users have in their scripts (``flexctl.arm``, ``flexctl.loops``,
``flexctl.controllers.nf_smc``, ...) still import: each is the *same module
object* as its new home, so attributes, monkeypatches and pickles agree.
This table is the one place that knows the old paths.

Examples
--------
>>> import flexctl.loops, flexctl.sim.loops
>>> flexctl.loops is flexctl.sim.loops
True
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import importlib.util
import sys
from types import ModuleType

__all__ = ["MOVED", "install", "register_loaded"]

_LAWS = ("sliding_surface", "equivalent_control", "neuro_fuzzy", "fuzzy_gain", "gains", "super_twisting",
         "nf_smc", "smc", "computed_torque", "composite")
_ROBUSTNESS = ("box", "heatmap", "result", "runs", "verdict")

#: Old module path -> the module it now is.
MOVED: dict[str, str] = {
    "flexctl.params": "flexctl.model.params", "flexctl.modes": "flexctl.model.modes",
    "flexctl.arm": "flexctl.model.arm", "flexctl.kinetics": "flexctl.model.kinetics",
    "flexctl.bending": "flexctl.model.bending",
    **{f"flexctl.controllers.{m}": f"flexctl.laws.{m}" for m in _LAWS},
    "flexctl.gain_sets": "flexctl.laws.gain_sets",
    "flexctl.controllers.block": "flexctl.blocks.controller", "flexctl.plant": "flexctl.blocks.plant",
    "flexctl.reference": "flexctl.signals.reference", "flexctl.shaping": "flexctl.analysis.shaping",
    "flexctl.sensors": "flexctl.signals.sensors",
    "flexctl.loops": "flexctl.sim.loops", "flexctl.results": "flexctl.sim.results",
    "flexctl.metrics": "flexctl.sim.metrics",
    "flexctl.engine": "flexctl.native.engine",
    "flexctl.modal": "flexctl.analysis.modal", "flexctl.margins": "flexctl.analysis.margins",
    "flexctl.paper": "flexctl.studies.paper", "flexctl.comparison": "flexctl.studies.comparison",
    "flexctl.tune": "flexctl.studies.tune", "flexctl.tune_robust": "flexctl.studies.tune_robust",
    "flexctl.vibration": "flexctl.studies.vibration", "flexctl.convergence": "flexctl.studies.convergence",
    "flexctl.sweep": "flexctl.studies.sweep", "flexctl.runner": "flexctl.studies.runner",
    "flexctl.stats": "flexctl.studies.stats", "flexctl.animate": "flexctl.studies.animate",
    "flexctl.robustness": "flexctl.studies.robustness",
    **{f"flexctl.robustness.{m}": f"flexctl.studies.robustness.{m}" for m in _ROBUSTNESS},
}


class _AliasLoader(importlib.abc.Loader):
    """Loads an old path as the module at its new path (imported once, shared)."""

    def __init__(self, target: str) -> None:
        self.target = target

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> ModuleType:
        module = importlib.import_module(self.target)
        self._spec = module.__spec__
        return module

    def exec_module(self, module: ModuleType) -> None:
        module.__spec__ = self._spec        # keep the module's own identity (its new path)
        module.__loader__ = self._spec.loader


class _AliasFinder(importlib.abc.MetaPathFinder):
    def find_spec(self, fullname: str, path=None, target=None):  # noqa: ANN001 - importlib's protocol
        new = MOVED.get(fullname)
        if new is None:
            return None
        return importlib.util.spec_from_loader(fullname, _AliasLoader(new))


def install() -> None:
    """Put the alias finder on `sys.meta_path` (once)."""
    if not any(isinstance(f, _AliasFinder) for f in sys.meta_path):
        sys.meta_path.insert(0, _AliasFinder())


def register_loaded() -> None:
    """Enter every old path whose module is already imported into `sys.modules`.

    Called at the end of ``flexctl/__init__``. Importing a submodule sets it as an
    attribute of its parent package; without this, ``import flexctl.sweep`` would
    replace the function `flexctl.sweep` by the module (and likewise
    ``flexctl.controllers.nf_smc``). A path found in `sys.modules` is not imported
    again, so the parent's attribute stays what the package defined.
    """
    for old, new in MOVED.items():
        if new in sys.modules and old not in sys.modules:
            sys.modules[old] = module = sys.modules[new]
            parent, _, child = old.rpartition(".")
            if parent in sys.modules and not hasattr(sys.modules[parent], child):
                setattr(sys.modules[parent], child, module)      # as a submodule import would
