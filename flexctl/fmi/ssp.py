"""The closed loop as an SSP package (SSP 1.0): the plant FMU and a controller FMU, wired by name."""

from __future__ import annotations

import os
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path
from typing import Any, Mapping

from .._deprecate import renamed_keywords
from ..model.params import ArmParameters
from ..native.variables import arm_parameters
from .controller import CONTROLLER_STEP, build_controller, controller_inputs
from .description import DEFAULT_STOP_TIME, indent_xml, source_date_epoch, xml_number
from .plant import build, write_zip

__all__ = ["build_ssp"]

_SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
_SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"
_OSP = "http://opensimulationplatform.com/SSP/OSPAnnotations"


def _system_structure(controller: str, plant_md: bytes, ctrl_md: bytes, plant_src: str, ctrl_src: str,
                      Ts: float, stop: float) -> bytes:
    n_modes = sum(1 for v in ET.fromstring(ctrl_md).iter() if v.get("causality") == "input"
                  and v.get("name", "").startswith("delta[")) // 2
    fed = {"arm": {"tau[0]", "tau[1]"}, "controller": set(controller_inputs(n_modes))}  # inputs connected

    def connectors(parent: ET.Element, md: bytes, element: str) -> None:
        # Every output (to observe), but only the inputs that a connection feeds: fmpy's
        # simulate_ssp drives an unconnected input connector (the plant's d[0], d[1]) with
        # another connector's value (tau[1]).
        cs = ET.SubElement(parent, "ssd:Connectors")
        for v in ET.fromstring(md).iter():
            if v.get("causality") == "output" or (v.get("causality") == "input" and v.get("name") in fed[element]):
                c = ET.SubElement(cs, "ssd:Connector", name=v.get("name"), kind=v.get("causality"))
                ET.SubElement(c, "ssc:Real")

    root = ET.Element("ssd:SystemStructureDescription", {
        "xmlns:ssd": _SSD, "xmlns:ssc": _SSC, "xmlns:osp": _OSP, "version": "1.0",
        "name": f"flexctl closed loop ({controller})"})
    system = ET.SubElement(root, "ssd:System", name="loop",
                           description=f"the two-link flexible arm under the sampled-data {controller} controller")
    elements = ET.SubElement(system, "ssd:Elements")
    for name, src, md in (("arm", plant_src, plant_md), ("controller", ctrl_src, ctrl_md)):
        comp = ET.SubElement(elements, "ssd:Component", name=name, source=src, type="application/x-fmu-sharedlibrary")
        connectors(comp, md, name)
    conns = ET.SubElement(system, "ssd:Connections")
    for n in controller_inputs(n_modes):
        ET.SubElement(conns, "ssd:Connection", startElement="arm", startConnector=n, endElement="controller",
                      endConnector=n)
    for n in ("tau[0]", "tau[1]"):
        ET.SubElement(conns, "ssd:Connection", startElement="controller", startConnector=n, endElement="arm",
                      endConnector=n)
    ex = ET.SubElement(root, "ssd:DefaultExperiment", startTime="0.0", stopTime=xml_number(stop))
    ann = ET.SubElement(ET.SubElement(ex, "ssd:Annotations"), "ssc:Annotation", type="com.opensimulationplatform")
    ET.SubElement(ET.SubElement(ann, "osp:Algorithm"), "osp:FixedStepAlgorithm", baseStepSize=xml_number(Ts))
    return indent_xml(root)


@renamed_keywords(stop_time="t_end")
def build_ssp(path: str | os.PathLike, controller: str = "sta", gains: Mapping[str, Any] | None = None,
              params: ArmParameters | Mapping[str, Any] | None = None,
              nominal: ArmParameters | Mapping[str, Any] | None = None, Ts: float = CONTROLLER_STEP,
              t_end: float = DEFAULT_STOP_TIME, theta0: Any = 0.0, thetaF: Any = 0.5, tf: Any = 3.0) -> Path:
    """The closed loop as an SSP package: the plant FMU and a controller FMU, wired by name.

    Writes ``SystemStructure.ssd`` (SSP 1.0) and ``resources/arm.fmu``,
    ``resources/<controller>.fmu`` (FMI 2 co-simulation, the version that
    SSP tools such as libcosim load). Every controller input is connected
    from the plant output of the same name, and ``tau[0..1]`` back. The
    default experiment runs `t_end` seconds with a fixed step ``Ts``,
    also as the libcosim annotation ``osp:FixedStepAlgorithm``.

    A fixed-step SSP master exchanges values after every step (Jacobi), so the
    torque of sample k reaches the plant one step later than in the
    sampled-data loop of `flexctl.loops` (see docs/fmu.md).

    Parameters
    ----------
    path : path-like
        The ``.ssp`` file to write.
    controller : str
        A key of `flexctl.laws.registry` (`build_controller`).
    gains : dict, optional
        Controller gains (`build_controller`).
    params : ArmParameters or dict, optional
        The plant (default arm).
    nominal : ArmParameters or dict, optional
        The controller's nominal model (default: `params`).
    Ts : float
        Sample period and communication step [s].
    t_end : float
        End of the default experiment [s] (its ``stopTime``; ``stop_time=``,
        the old name, is a deprecated alias).
    theta0, thetaF, tf : float or pair
        The reference (eq. 41) in the controller.

    Returns
    -------
    pathlib.Path

    Raises
    ------
    ValueError
        For a bad argument (the message names it).
    BuildError
        Without a C compiler.

    Examples
    --------
    >>> import tempfile, pathlib, zipfile
    >>> from flexctl.fmi.ssp import build_ssp
    >>> out = build_ssp(pathlib.Path(tempfile.mkdtemp()) / "loop.ssp", "smc")
    >>> sorted(zipfile.ZipFile(out).namelist())
    ['SystemStructure.ssd', 'resources/arm.fmu', 'resources/smc.fmu']
    """
    out = Path(path)
    if out.suffix != ".ssp":
        raise ValueError(f"flexctl.fmu.build_ssp: path must end in .ssp, got {str(out)!r}")
    if isinstance(t_end, bool) or not isinstance(t_end, (int, float)) or not t_end > 0:
        raise ValueError(f"flexctl.fmu.build_ssp: t_end must be > 0, got {t_end!r}")
    if isinstance(Ts, (int, float)) and not isinstance(Ts, bool) and t_end < Ts:
        raise ValueError(f"flexctl.fmu.build_ssp: t_end must be >= Ts (one step), got t_end = "
                         f"{t_end!r}, Ts = {Ts!r}")
    p = arm_parameters(params)
    nom = p if nominal is None else arm_parameters(nominal)
    epoch = source_date_epoch()
    with tempfile.TemporaryDirectory(prefix="flexctl-ssp-") as tmp:
        ctrl = build_controller(Path(tmp) / f"{controller}.fmu", controller, gains, nom, 2, Ts, theta0, thetaF, tf)
        plant = build(Path(tmp) / "arm.fmu", p, 2)
        read = lambda f: zipfile.ZipFile(f).read("modelDescription.xml")  # noqa: E731
        ssd = _system_structure(controller, read(plant), read(ctrl), "resources/arm.fmu",
                                f"resources/{controller}.fmu", float(Ts), float(t_end))
        write_zip(out, {"SystemStructure.ssd": ssd, "resources/arm.fmu": plant.read_bytes(),
                         f"resources/{controller}.fmu": ctrl.read_bytes()}, epoch)
    return out

