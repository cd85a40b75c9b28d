"""The plant FMU's reference result (FMI-LS-REF): the default experiment computed by the Python plant.

The layout is that of modelica/Reference-FMUs PR #684: a manifest and the
reference result of the default experiment in ``extra/<layered standard name>/``.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import control as ct

from ..blocks.plant import arm_plant
from ..model.params import ArmParameters
from ..native.variables import arm_parameters, plant_layout
from .description import DEFAULT_STEP_SIZE, DEFAULT_STOP_TIME, indent_xml

__all__ = ["LS_REF_NAME", "LS_REF_VERSION", "LS_REF_DIR", "reference_result", "reference_csv", "ls_ref_manifest"]

LS_REF_NAME = "org.fmi-standard.fmi-ls-ref"
LS_REF_VERSION = "1.0.0-alpha.1"
LS_REF_DIR = f"extra/{LS_REF_NAME}"


def reference_result(params: ArmParameters | None = None) -> tuple[list[str], np.ndarray]:
    """The reference result of the default experiment, from the Python plant.

    The default experiment (``DefaultExperiment``: 0 to 10 s, output every
    ``stepSize`` = 1 ms) runs the FMU with its start values: the arm at rest,
    no torque. The result is computed by `flexctl.arm_plant` (not by the FMU),
    so the CSV packaged in the FMU is an independent reference.

    Returns
    -------
    names : list of str
        ``"time"`` and the outputs, in model-description order.
    values : numpy.ndarray, shape (n_times, len(names))

    Examples
    --------
    >>> from flexctl.fmi.reference import reference_result
    >>> names, values = reference_result()
    >>> names[:3], values.shape
    (['time', 'theta[0]', 'theta[1]'], (10001, 19))
    >>> float(values[-1, names.index("tip[0]")])   # l1 + l2: the stretched-out arm
    1.0
    """
    p = arm_parameters(params)
    lay = plant_layout(p)
    T = np.linspace(0.0, DEFAULT_STOP_TIME, int(round(DEFAULT_STOP_TIME / DEFAULT_STEP_SIZE)) + 1)
    plant = arm_plant(p)
    x0 = [v.start for v in lay.variables if v.vr < lay.blocks["STATE"][1]]
    u = np.array([[v.start] * T.size for v in lay.variables if v.causality == "input"])
    res = ct.input_output_response(plant, T, u, x0, solve_ivp_method="DOP853",
                                   solve_ivp_kwargs=dict(rtol=1e-12, atol=1e-14))
    names = [v.name for v in lay.variables if v.causality == "output"]
    return ["time", *names], np.column_stack([T] + [res.outputs[n] for n in names])


def reference_csv(names: list[str], values: np.ndarray) -> bytes:
    """`values` under the header `names` as CSV, every number in full (``repr``).

    Examples
    --------
    >>> import numpy as np
    >>> from flexctl.fmi.reference import reference_csv
    >>> reference_csv(["time", "x"], np.array([[0.0, 0.1]]))
    b'time,x\\n0.0,0.1\\n'
    """
    lines = [",".join(names)] + [",".join(repr(float(v)) for v in row) for row in values]
    return ("\n".join(lines) + "\n").encode()


def ls_ref_manifest(csv_name: str) -> bytes:
    """The FMI-LS-REF manifest that names `csv_name` the result of the default experiment.

    Examples
    --------
    >>> from flexctl.fmi.reference import ls_ref_manifest
    >>> b'source="flexarm_out.csv"' in ls_ref_manifest("flexarm_out.csv")
    True
    """
    root = ET.Element("fmiReferences", {
        "xmlns:xsi": "http://www.w3.org/2001/XMLSchema-instance",
        "xmlns:fmi-ls": "http://fmi-standard.org/fmi-ls-manifest",
        "fmi-ls:fmi-ls-name": LS_REF_NAME, "fmi-ls:fmi-ls-version": LS_REF_VERSION,
        "fmi-ls:fmi-ls-description": "Related files of the flexctl plant FMU"})
    ET.SubElement(root, "Related", type="text/csv", source=csv_name, role="result",
                  description="Output of the default experiment")
    return indent_xml(root)

