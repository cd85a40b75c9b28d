"""flexctl.fmu is a thin facade over flexctl.fmi and flexctl.native, and the engine stands without the FMU code."""

import importlib
import subprocess
import sys
from pathlib import Path

import pytest

import flexctl
import flexctl.fmu as fmu

#: The public names of flexctl.fmu before the split, and where each lives now.
HOMES = {
    "BuildError": "native.toolchain", "source_dir": "native.toolchain", "fmi_headers_dir": "native.toolchain",
    "require_compiler": "native.toolchain",
    "TUNABLE": "native.variables", "SOLVER_SETTINGS": "native.variables", "DEFAULT_TOLERANCE": "native.variables",
    "Variable": "native.variables", "nominal_values": "native.variables", "tunable": "native.variables",
    "arm_data_parts": "native.codegen", "model_headers": "native.codegen",
    "MODEL_IDENTIFIER": "fmi.description", "Dependencies": "fmi.description", "model_variables": "fmi.description",
    "model_dependencies": "fmi.description", "source_date_epoch": "fmi.description",
    "reference_result": "fmi.reference", "LS_REF_DIR": "fmi.reference",
    "build": "fmi.plant", "build_controller": "fmi.controller", "controller_inputs": "fmi.controller",
    "CONTROLLERS": "fmi.controller", "build_ssp": "fmi.ssp", "ModelProbe": "fmi.probe", "main": "cli.fmu",
}
ROOT = Path(flexctl.__file__).resolve().parent


def test_the_facade_exports_the_same_objects_as_before():
    assert sorted(fmu.__all__) == sorted(HOMES)
    for name, home in HOMES.items():
        assert getattr(fmu, name) is getattr(importlib.import_module(f"flexctl.{home}"), name), name


def test_python_m_flexctl_fmu_runs_the_fmu_command(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "flexctl.fmu", "build", "-o", "arm.txt"], cwd=tmp_path,
                          capture_output=True, text=True)
    assert proc.returncode == 2
    assert proc.stderr.startswith("flexctl: error: -o/--output") and len(proc.stderr.splitlines()) == 1


def test_the_engine_builds_and_runs_without_the_fmu_exporter():
    code = ("import sys, numpy as np; from flexctl.native import engine; "
            "lib = engine.engine_library(2); assert lib.engine_nq() == 6; "
            "assert engine.pack_arm(None).size == lib.engine_data_size(); "
            "print(sorted(m for m in sys.modules if m.startswith(('flexctl.fmi', 'flexctl.fmu'))))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT.parent)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "[]"


@pytest.mark.parametrize("package", ["native", "fmi"])
def test_no_module_of_the_split_is_over_600_lines(package):
    sizes = {p.name: len(p.read_text().splitlines()) for p in (ROOT / package).glob("*.py")}
    assert sizes and max(sizes.values()) <= 600, sizes
    assert len((ROOT / "fmu.py").read_text().splitlines()) <= 100
