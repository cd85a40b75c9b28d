"""FMI-LS-REF reference results of the plant FMU, replayed with fmpy.

Two references: the default experiment packaged in the FMU (the arm at rest, no torque: it checks
the packaging and the round trip, not the dynamics), and a DRIVEN one, written here with the FMU's
reference-CSV writer: torque pulses that swing both links and excite their modes, computed by the
Python plant (`flexctl.arm_plant`, the specification) and replayed by fmpy through both interfaces.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
import zipfile

import control as ct
import numpy as np
import pytest

from fmpy import read_model_description, simulate_fmu
from fmpy.util import read_csv
from fmpy.validation import validate_fmu

from flexctl import ArmParameters, arm_plant
from flexctl.fmi.reference import LS_REF_DIR, reference_csv, reference_result

pytestmark = pytest.mark.needs_cc

FMI_LS = "{http://fmi-standard.org/fmi-ls-manifest}"

# The driven experiment: piecewise-constant torques [N m] from each time on, then free vibration
# to STOP. Steps fall on communication points, so a co-simulation master (input held over a step)
# and model exchange (an input event at the step) both see exactly this input. Peak tip deflections
# 2.2 cm and 0.3 cm (4.5 % and 0.6 % of the links): well inside the exact model's validity range.
PULSES = [(0.0, (0.1, 0.02)), (0.25, (-0.1, -0.02)), (0.5, (0.0, 0.0))]
STOP, H = 2.0, 1e-3
# Largest |FMU - Python| per output, relative to the output's largest |value| over the run.
# Measured worst case (ddelta[3], the fastest mode's rate): 7.2e-9 through co-simulation (the FMU's
# own Dormand-Prince 5(4) at the experiment tolerance 1e-9) and 2.4e-6 through model exchange
# (fmpy's CVode at the same tolerance); the Python reference (DOP853, rtol 1e-10) is within 1e-10
# of one at rtol 1e-12. An FMU built with EI1 0.1 % too stiff misses on every output by >= 1.7e-3
# (85 times the looser bound; 5e-2 on the fastest mode's rate); one with zeta1 1 % higher misses by
# more than 10 times the bound on every output that moves (asserted below).
TOLERANCE = {"CoSimulation": 1e-7, "ModelExchange": 2e-5}


@pytest.fixture(scope="module")
def fmus(plant_fmus):
    """The plant FMUs of the default arm, FMI 2 and 3 (built once per run, conftest)."""
    return {v: path for v, (path, _) in plant_fmus.items()}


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


@pytest.fixture(scope="module")
def default_reference():
    """`reference_result()` of the default arm, computed once for both versions (a 10 s run)."""
    return reference_result()


@pytest.mark.parametrize("version", [2, 3])
def test_fmu_validates_and_carries_the_ls_ref_manifest(fmus, default_reference, version):
    assert validate_fmu(str(fmus[version])) == []
    names, values = packaged_result(fmus[version])
    md = read_model_description(fmus[version])
    assert names == ["time"] + [v.name for v in md.modelVariables if v.causality == "output"]
    ex = md.defaultExperiment
    assert values[0, 0] == float(ex.startTime) and values[-1, 0] == float(ex.stopTime)
    assert np.allclose(np.diff(values[:, 0]), float(ex.stepSize))
    ref_names, ref = default_reference
    assert ref_names == names and np.array_equal(ref, values)   # repr round-trips exactly


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("interface", ["CoSimulation", "ModelExchange"])
def test_replaying_the_default_experiment_matches_thereference_csv(fmus, version, interface):
    names, values = packaged_result(fmus[version])
    step = float(read_model_description(fmus[version]).defaultExperiment.stepSize)
    # start, stop and tolerance from DefaultExperiment; fmpy's output grid set to its stepSize
    res = simulate_fmu(str(fmus[version]), fmi_type=interface, output=names[1:], output_interval=step)
    idx = np.searchsorted(res["time"], values[:, 0] - 1e-9)
    assert np.allclose(res["time"][idx], values[:, 0], atol=1e-9)
    for k, name in enumerate(names[1:], start=1):
        np.testing.assert_allclose(res[name][idx], values[:, k], rtol=0, atol=1e-9, err_msg=name)


# ------------------------------------------------------------ the driven reference
def python_plant_response(params: ArmParameters) -> tuple[list[str], np.ndarray]:
    """The Python plant under `PULSES` from rest: "time" and the outputs, every H to STOP.

    One `control.input_output_response` per constant-torque segment, each starting from the state
    the previous one ended in, so that no solver step straddles a torque step.
    """
    plant = arm_plant(params)
    edges = [t for t, _ in PULSES] + [STOP]
    x, parts = np.zeros(plant.nstates), []
    for k, (t0, tau) in enumerate(PULSES):
        T = np.linspace(t0, edges[k + 1], int(round((edges[k + 1] - t0) / H)) + 1)
        U = np.zeros((plant.ninputs, T.size))
        U[:len(tau)] = np.array(tau)[:, None]
        res = ct.input_output_response(plant, T, U, x, solve_ivp_method="DOP853", return_x=True,
                                       solve_ivp_kwargs=dict(rtol=1e-10, atol=1e-12))
        x = res.states[:, -1]
        parts.append(np.column_stack([T, res.outputs.T])[(1 if k else 0):])
    return ["time", *plant.output_labels], np.vstack(parts)


def input_table() -> tuple[list[str], np.ndarray]:
    """`PULSES` as an input table: a repeated time row at each step, every input of the FMU."""
    edges = [t for t, _ in PULSES] + [STOP]
    rows = [(t, *tau, 0.0, 0.0) for k, (_, tau) in enumerate(PULSES) for t in (edges[k], edges[k + 1])]
    return ["time", "tau[0]", "tau[1]", "d[0]", "d[1]"], np.array(rows)


def read_reference(path) -> tuple[list[str], np.ndarray]:
    header, *rows = path.read_text().strip().splitlines()
    return header.split(","), np.array([[float(x) for x in r.split(",")] for r in rows])


@pytest.fixture(scope="module")
def driven(fmus, tmp_path_factory):
    """The driven reference as files, input.csv and result.csv, written by the FMU's reference-CSV
    writer with the outputs in model-description order."""
    d = tmp_path_factory.mktemp("driven")
    names, values = python_plant_response(ArmParameters())
    outputs = [v.name for v in read_model_description(str(fmus[2])).modelVariables if v.causality == "output"]
    assert sorted(outputs) == sorted(names[1:])
    order = [0] + [names.index(n) for n in outputs]
    (d / "input.csv").write_bytes(reference_csv(*input_table()))
    (d / "result.csv").write_bytes(reference_csv(["time", *outputs], values[:, order]))
    return d


def replay(fmu, driven, interface: str, **start_values) -> tuple[list[str], np.ndarray, dict[str, float]]:
    """fmpy runs `fmu` on input.csv; the reference and the error of each output relative to its
    largest |value| in the reference."""
    names, ref = read_reference(driven / "result.csv")
    res = simulate_fmu(str(fmu), fmi_type=interface, input=read_csv(str(driven / "input.csv")),
                       output=names[1:], output_interval=H, stop_time=STOP, start_values=start_values)
    idx = np.searchsorted(res["time"], ref[:, 0] - 1e-9)    # model exchange adds a row at each input event
    assert np.allclose(res["time"][idx], ref[:, 0], rtol=0, atol=1e-9)
    err = {n: float(np.abs(res[n][idx] - ref[:, k]).max() / np.abs(ref[:, k]).max())
           for k, n in enumerate(names[1:], start=1)}
    return names, ref, err


def test_the_driven_reference_moves_the_arm_and_its_csv_round_trips(driven):
    names, ref = read_reference(driven / "result.csv")
    assert names[:3] == ["time", "theta[0]", "theta[1]"] and ref.shape == (int(round(STOP / H)) + 1, 19)
    assert np.allclose(np.diff(ref[:, 0]), H, rtol=0, atol=1e-12) and ref[-1, 0] == STOP
    col = {n: ref[:, k] for k, n in enumerate(names)}
    # the pulses swing both joints and bend both links (not an arm at rest), within the model's range
    assert np.abs(col["theta[0]"]).max() > 0.02 and np.abs(col["theta[1]"]).max() > 0.02      # rad
    assert 0.02 < np.abs(col["tip_deflection[0]"]).max() < 0.1 and np.abs(col["tip_deflection[1]"]).max() > 2e-3
    # free vibration after the last pulse: the links still ring at STOP
    late = ref[:, 0] > 1.5
    assert np.ptp(col["tip_deflection[0]"][late]) > 1e-3
    inputs, u = read_reference(driven / "input.csv")
    assert inputs == ["time", "tau[0]", "tau[1]", "d[0]", "d[1]"] and np.array_equal(u, input_table()[1])


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("interface", ["CoSimulation", "ModelExchange"])
def test_fmpy_replays_the_driven_reference_of_the_python_plant(fmus, driven, version, interface):
    _, _, err = replay(fmus[version], driven, interface)
    worst = max(err, key=err.get)
    assert err[worst] <= TOLERANCE[interface], (worst, err[worst])


@pytest.mark.parametrize("interface", ["CoSimulation", "ModelExchange"])
def test_the_replay_tells_a_one_percent_damping_change_apart(fmus, driven, interface):
    """The comparison can fail: the FMU with zeta1 1 % higher (a tunable parameter) misses the
    reference by far more than the tolerance on every output that moves by more than 1 % of its
    size (all but tip[0], the reach of the nearly stretched arm, about 1 m +- 1 mm)."""
    names, ref, err = replay(fmus[2], driven, interface, zeta1=1.01 * ArmParameters().zeta1)
    moving = [n for k, n in enumerate(names[1:], start=1) if np.ptp(ref[:, k]) > 0.01 * np.abs(ref[:, k]).max()]
    assert len(moving) == 17 and "tip[0]" not in moving          # of 18 outputs
    assert min(err[n] for n in moving) > 10 * TOLERANCE[interface], err
