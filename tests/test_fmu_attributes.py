"""Model-description attributes of the plant FMU: nominals, version, generation data, types and units."""

from __future__ import annotations

import ctypes
import re
import time

import numpy as np
import pytest

import fmpy
from fmpy import extract, read_model_description

from flexctl import ArmParameters, FlexibleArm, __version__, plant_signals
from flexctl.fmu import build, nominal_values, source_date_epoch

from conftest import FMU_EPOCH as EPOCH      # 2026-01-01T00:00:00Z, the session FMUs' build time

pytestmark = pytest.mark.needs_cc


@pytest.fixture(scope="module")
def fmus(plant_fmus):
    """The plant FMUs, FMI 2 and 3, built once per run with SOURCE_DATE_EPOCH = EPOCH (conftest)."""
    return {v: path for v, (path, _) in plant_fmus.items()}


@pytest.mark.parametrize("model", ["first_order", "exact"])
def test_nominals_are_the_quasi_static_modal_response(model):
    arm = FlexibleArm(ArmParameters(model=model))
    nom = nominal_values(arm.params)
    omega = np.concatenate([arm.link1.omega, arm.link2.omega])
    # the inertial coupling of the modes with the joints: the first-order model's constant part A0,
    # the exact model's B at the straight arm (A0 + A1 of the closed form, which it equals at rest)
    paper = FlexibleArm(ArmParameters(model="first_order"))
    coupling = paper.A0 if model == "first_order" else paper.A0 + paper.A1
    for j in range(4):
        # the modal deflection that a 1 rad/s2 acceleration of both joints produces statically:
        # K_jj delta_j = -coupling[j, :2] . [1, 1] (largest when the joint terms add up)
        static = np.abs(coupling[2 + j, :2]).sum() / arm.K[2 + j, 2 + j]
        assert nom[f"delta[{j}]"] == pytest.approx(static, rel=0.05)
        assert nom[f"ddelta[{j}]"] == pytest.approx(omega[j] * static, rel=0.05)
        assert nom[f"der(ddelta[{j}])"] == pytest.approx(omega[j] ** 2 * static, rel=0.05)
        assert nom[f"der(delta[{j}])"] == nom[f"ddelta[{j}]"]
    assert 1e-3 < nom["delta[0]"] < 1.0 and nom["delta[3]"] < 1e-4   # the stiff mode is small
    for s in ("theta[0]", "dtheta[1]", "der(dtheta[0])"):
        assert nom[s] == 1.0


@pytest.mark.parametrize("version", [2, 3])
def test_nominal_attributes_and_get_nominals(fmus, tmp_path, version):
    md = read_model_description(fmus[version])
    nom = nominal_values()
    var = {v.name: v for v in md.modelVariables}
    for name, value in nom.items():
        assert float(var[name].nominal) == value, name
    if version == 2:   # the ME interface returns the same numbers
        unz = extract(fmus[version], unzipdir=tmp_path / "x")
        fmu = fmpy.fmi2.FMU2Model(guid=md.guid, unzipDirectory=unz, modelIdentifier="flexarm", instanceName="n")
        fmu.instantiate()
        buf = (ctypes.c_double * 12)()
        fmu.getNominalsOfContinuousStates(buf, 12)
        assert list(buf) == [nom[s] for s in plant_signals(2).names("states")]
        fmu.freeInstance()


@pytest.mark.parametrize("version", [2, 3])
def test_version_generation_tool_and_time(fmus, version):
    md = read_model_description(fmus[version])
    assert md.version == __version__
    assert md.generationTool == f"flexctl {__version__} (flexctl.fmu)"
    assert md.generationDateAndTime == "2026-01-01T00:00:00Z"
    t = next(v for v in md.modelVariables if v.causality == "independent")
    assert (t.name, t.unit, t.start) == ("time", "s", None)


def test_builds_are_byte_identical_with_source_date_epoch(fmus, tmp_path, monkeypatch):
    monkeypatch.setenv("SOURCE_DATE_EPOCH", str(EPOCH))
    again = build(tmp_path / "again.fmu", fmi_version=2)
    assert again.read_bytes() == fmus[2].read_bytes()


def test_source_date_epoch_is_checked(monkeypatch):
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "yesterday")
    with pytest.raises(ValueError, match="SOURCE_DATE_EPOCH"):
        source_date_epoch()
    monkeypatch.delenv("SOURCE_DATE_EPOCH")
    assert abs(source_date_epoch() - time.time()) < 5


def test_types_units_and_variables_agree_between_fmi2_and_fmi3(fmus):
    md2, md3 = (read_model_description(fmus[v]) for v in (2, 3))

    def types(md):
        return {(t.name, t.quantity, t.unit) for t in md.typeDefinitions}

    def units(md):
        return {u.name: repr(u.baseUnit) for u in md.unitDefinitions}

    def variables(md):
        return {v.name: (v.valueReference, v.causality, v.variability, v.initial, v.unit, v.nominal,
                         v.declaredType.name if v.declaredType else None, v.start) for v in md.modelVariables}

    assert types(md2) == types(md3) and ("Angle", "Angle", "rad") in types(md2)
    assert units(md2) == units(md3)
    assert variables(md2) == variables(md3)
    for v in md2.modelVariables:   # a declared type carries the variable's own unit
        if v.declaredType is not None:
            assert v.declaredType.unit == v.unit, v.name
    assert re.fullmatch(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\dZ", md3.generationDateAndTime)
