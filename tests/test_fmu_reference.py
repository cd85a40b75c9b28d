"""FMI-LS-REF reference results packaged in the plant FMU, replayed with fmpy."""

from __future__ import annotations

import shutil
import xml.etree.ElementTree as ET
import zipfile

import numpy as np
import pytest

from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu

from flexctl.fmu import LS_REF_DIR, build, reference_result

pytestmark = pytest.mark.skipif(shutil.which("cc") is None and shutil.which("gcc") is None,
                                reason="needs a C compiler")

FMI_LS = "{http://fmi-standard.org/fmi-ls-manifest}"


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    d = tmp_path_factory.mktemp("ref")
    return {v: build(d / f"arm{v}.fmu", fmi_version=v) for v in (2, 3)}


def packaged_result(path) -> tuple[list[str], np.ndarray]:
    """The reference CSV named by the manifest's role="result" entry."""
    with zipfile.ZipFile(path) as z:
        root = ET.fromstring(z.read(f"{LS_REF_DIR}/fmi-ls-manifest.xml"))
        assert root.tag == "fmiReferences"
        assert root.get(f"{FMI_LS}fmi-ls-name") == "org.fmi-standard.fmi-ls-ref"
        related = [r for r in root.findall("Related") if r.get("role") == "result"]
        assert len(related) == 1 and related[0].get("type") == "text/csv"
        text = z.read(f"{LS_REF_DIR}/{related[0].get('source')}").decode()
    header, *rows = text.strip().splitlines()
    return header.split(","), np.array([[float(x) for x in r.split(",")] for r in rows])


@pytest.mark.parametrize("version", [2, 3])
def test_fmu_validates_and_carries_the_ls_ref_manifest(fmus, version):
    assert validate_fmu(str(fmus[version])) == []
    names, values = packaged_result(fmus[version])
    md = read_model_description(fmus[version])
    assert names == ["time"] + [v.name for v in md.modelVariables if v.causality == "output"]
    ex = md.defaultExperiment
    assert values[0, 0] == float(ex.startTime) and values[-1, 0] == float(ex.stopTime)
    assert np.allclose(np.diff(values[:, 0]), float(ex.stepSize))
    ref_names, ref = reference_result()
    assert ref_names == names and np.array_equal(ref, values)   # repr round-trips exactly


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("interface", ["CoSimulation", "ModelExchange"])
def test_replaying_the_default_experiment_matches_the_reference_csv(fmus, version, interface):
    names, values = packaged_result(fmus[version])
    step = float(read_model_description(fmus[version]).defaultExperiment.stepSize)
    # start, stop and tolerance from DefaultExperiment; fmpy's output grid set to its stepSize
    res = simulate_fmu(str(fmus[version]), fmi_type=interface, output=names[1:], output_interval=step)
    idx = np.searchsorted(res["time"], values[:, 0] - 1e-9)
    assert np.allclose(res["time"][idx], values[:, 0], atol=1e-9)
    for k, name in enumerate(names[1:], start=1):
        np.testing.assert_allclose(res[name][idx], values[:, k], rtol=0, atol=1e-9, err_msg=name)
