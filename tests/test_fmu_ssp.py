"""The closed loop in libcosimpy: connect_real_variables and the SSP package of flexctl.fmu.build_ssp.

libcosim's fixed-step algorithm is a Jacobi master: every simulator steps,
then the outputs are transferred (libcosim src/cosim/algorithm/
fixed_step_algorithm.cpp, and slave_simulator caches a set value until the
next step). So the torque of sample k reaches the plant one step later than in
the sampled-data loop of flexctl.loops, and the reference for libcosim is the
same Jacobi exchange driven by fmpy (test_fmu_controllers.cosimulate), which
the Gauss-Seidel master holds to simulate_batch.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
import pytest

from fmpy import extract, read_model_description

from flexctl.fmu import build_ssp, controller_inputs

from test_fmu_controllers import Slave, cosimulate

try:
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave
except ImportError:             # the fmpy test below runs without it
    CosimExecution = None

needs_libcosim = pytest.mark.skipif(CosimExecution is None,
                                    reason="libcosimpy (pip install libcosimpy) is not installed")
pytestmark = pytest.mark.needs_cc

TS, STOP = 1e-3, 10.0
NS = 1_000_000_000          # libcosim counts time in nanoseconds
INPUTS = controller_inputs(2)


@pytest.fixture(scope="module", autouse=True)
def quiet():
    if CosimExecution is not None:
        log_output_level(CosimLogLevel.ERROR)


@pytest.fixture(scope="module")
def fmus(plant_fmus, controller_fmus):
    """The FMI 2 plant and controller FMUs (built once per run, conftest)."""
    return {"arm": plant_fmus[2][0], **{name: controller_fmus[name, 2][0] for name in ("sta", "nfsmc", "smc")}}


def vrs(path) -> dict[str, int]:
    return {v.name: v.valueReference for v in read_model_description(path).modelVariables}


def run(execution: CosimExecution, plant: int, plant_vr: dict[str, int], stop: float) -> np.ndarray:
    """Step a prepared execution to `stop`; theta after every step (theta(0) first)."""
    obs = CosimObserver.create_last_value()
    execution.add_observer(obs)
    names = [plant_vr["theta[0]"], plant_vr["theta[1]"]]
    rows = []
    for _ in range(int(round(stop / TS))):
        execution.step(1)
        rows.append(obs.last_real_values(plant, names))
    return np.array(rows)


def connected(fmus, controller: str) -> tuple[CosimExecution, int]:
    ex = CosimExecution.from_step_size(step_size=int(round(TS * NS)))
    p = ex.add_local_slave(CosimLocalSlave(fmu_path=str(fmus["arm"]), instance_name="arm"))
    c = ex.add_local_slave(CosimLocalSlave(fmu_path=str(fmus[controller]), instance_name="controller"))
    vp, vc = vrs(fmus["arm"]), vrs(fmus[controller])
    for n in INPUTS:
        assert ex.connect_real_variables(p, vp[n], c, vc[n]) == 0   # libcosim status: 0 is success
    for n in ("tau[0]", "tau[1]"):
        assert ex.connect_real_variables(c, vc[n], p, vp[n]) == 0
    return ex, p


# NF-SMC at its default gains does not survive the extra sample of delay: the arm leaves the
# model's range between 6 and 8 s in both masters, so its comparison stops at 3 s.
@needs_libcosim
@pytest.mark.parametrize("controller, stop", [("sta", STOP), ("smc", STOP), ("nfsmc", 3.0)])
def test_libcosimpy_connect_real_variables_matches_the_jacobi_master(fmus, tmp_path, controller, stop):
    ex, p = connected(fmus, controller)
    got = run(ex, p, vrs(fmus["arm"]), stop)
    unz = {k: Path(extract(fmus[k], unzipdir=tmp_path / k)) for k in ("arm", controller)}
    ref = cosimulate(Slave(unz["arm"], "arm", tolerance=None), Slave(unz[controller], "c", tolerance=None),
                     stop=stop, jacobi=True, atol=None)["theta"]
    assert np.abs(got - ref[1:]).max() < 1e-12
    assert np.abs(got[:, 0]).max() > 0.2            # the arm moved


@needs_libcosim
def test_ssp_package_loads_in_libcosimpy_and_gives_the_same_result(fmus, tmp_path):
    ssp = build_ssp(tmp_path / "loop.ssp", "sta")
    with zipfile.ZipFile(ssp) as z:
        ssd = ET.fromstring(z.read("SystemStructure.ssd"))
    ns = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription"}
    conns = {(c.get("startElement"), c.get("startConnector"), c.get("endElement"), c.get("endConnector"))
             for c in ssd.iterfind(".//ssd:Connection", ns)}
    assert conns == ({("arm", n, "controller", n) for n in INPUTS}
                     | {("controller", n, "arm", n) for n in ("tau[0]", "tau[1]")})
    ex = CosimExecution.from_ssp_file(str(ssp))
    p = ex.slave_index_from_instance_name("arm")
    got = run(ex, p, vrs(fmus["arm"]), 2.0)
    ex2, p2 = connected(fmus, "sta")
    ref = run(ex2, p2, vrs(fmus["arm"]), 2.0)
    np.testing.assert_array_equal(got, ref)


def test_build_ssp_checks_its_arguments(tmp_path):
    with pytest.raises(ValueError, match=r"\.ssp"):
        build_ssp(tmp_path / "loop.zip")
    with pytest.raises(ValueError, match="t_end"):
        build_ssp(tmp_path / "loop.ssp", t_end=0.0)
    with pytest.raises(ValueError, match="controller"):
        build_ssp(tmp_path / "loop.ssp", "pid")


def test_ssp_declares_only_connected_inputs(tmp_path):
    """An input connector with no connection is not declared (fmpy would feed it another value)."""
    ssp = build_ssp(tmp_path / "loop.ssp", "sta")
    with zipfile.ZipFile(ssp) as z:
        ssd = ET.fromstring(z.read("SystemStructure.ssd"))
    ns = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription"}
    ends = {(c.get("endElement"), c.get("endConnector")) for c in ssd.iterfind(".//ssd:Connection", ns)}
    for comp in ssd.iterfind(".//ssd:Component", ns):
        inputs = {c.get("name") for c in comp.iterfind(".//ssd:Connector", ns) if c.get("kind") == "input"}
        assert inputs == {n for e, n in ends if e == comp.get("name")}
    arm_outputs = {c.get("name") for c in ssd.iterfind(".//ssd:Component[@name='arm']//ssd:Connector", ns)
                   if c.get("kind") == "output"}
    assert {"tip_deflection[0]", "tip_deflection[1]"} <= arm_outputs      # outputs stay observable


def test_ssp_runs_in_fmpy_simulate_ssp_and_matches_the_jacobi_master(fmus, tmp_path):
    """fmpy's SSP master (step every FMU, then exchange: Jacobi) runs the package of build_ssp for the
    whole 10 s and gives the documented Jacobi result: 2.3e-5 rad from simulate_batch (docs/fmu.md), and
    the fmpy Jacobi master of test_fmu_controllers to 1e-12 rad until fmpy's accumulated time
    (``time += step_size``) drifts past the controller's sample tolerance, 1e-9 Ts, at t = 7.98 s."""
    from fmpy.ssp.simulation import simulate_ssp

    from flexctl.controllers import super_twisting
    from flexctl.loops import simulate_batch

    ssp = build_ssp(tmp_path / "loop.ssp", "sta")
    rows = simulate_ssp(str(ssp), stop_time=STOP, step_size=TS)
    n = int(round(STOP / TS))
    assert len(rows) >= n                                                  # no fmi2DoStep error
    got = np.column_stack([rows["arm.theta[0]"], rows["arm.theta[1]"]])[:n]  # row k: after step k + 1
    T = np.arange(n + 1) * TS
    batch = simulate_batch(super_twisting(dt=TS), T, np.zeros((2, T.size)), substeps=20).theta[0]
    err = np.abs(got - batch[1:]).max()
    assert 2.0e-5 < err < 2.6e-5, err                                      # docs/fmu.md: STA, 2.3e-5 rad
    unz = {k: Path(extract(fmus[k], unzipdir=tmp_path / k)) for k in ("arm", "sta")}
    ref = cosimulate(Slave(unz["arm"], "arm", tolerance=None), Slave(unz["sta"], "c", tolerance=None),
                     stop=7.9, jacobi=True, atol=None)["theta"]
    assert np.abs(got[:len(ref) - 1] - ref[1:]).max() < 1e-12
    assert abs(got[-1, 0] - 0.5) < 1e-3                                    # the move was made
