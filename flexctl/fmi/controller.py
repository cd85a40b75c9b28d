"""Sampled-data controllers as co-simulation FMUs: the C laws of ``fmu/arm_control.c`` behind FMI.

`law_block` is the one place that maps a controller key to the block whose
law an FMU runs; the law's gains become tunable parameters
(`_controller`) and the packed law (`flexctl.native.packing`) the
``CTRL_*`` constants of the FMU's ``arm_config.h``.
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from ..blocks.plant import plant_signals
from ..laws.registry import controller_keys, make_block
from ..model.arm import FlexibleArm
from ..model.params import ArmParameters
from ..native.codegen import c_string, config_header, control_headers, data_header
from ..native.packing import law_spec, pack_gains, reference_vector
from ..native.toolchain import BuildError, source_dir
from ..native.variables import Layout, Variable, arm_parameters, plant_layout
from .description import controller_description, fmi_version_number, source_date_epoch
from .plant import fmu_guid, package_fmu, read_sources

__all__ = ["CONTROLLERS", "CONTROLLER_STEP", "controller_inputs", "law_block", "build_controller"]

#: The controller keys an FMU can be built for: every key of `flexctl.laws.registry`.
CONTROLLERS = controller_keys()
CONTROLLER_STEP = 1e-3       # default sample period Ts [s]
_CTRL_STATIC_SOURCES = ("arm_model.h", "arm_model.c", "arm_control.h", "arm_control.c", "arm_solver.h",
                        "arm_instance.h", "fmi_common.c", "ctrl_instance.h", "ctrl_instance.c")
_REFERENCE_PARAMS = (("theta0", "rad", "start angle of the reference (eq. 41)"),
                     ("thetaF", "rad", "final angle of the reference (eq. 41)"),
                     ("tf", "s", "duration of the reference move (eq. 41)"))


def controller_inputs(n_modes: int | Sequence[int] = 2, n_links: int = 2) -> list[str]:
    """The inputs of a controller FMU: the plant outputs it reads, by the plant's names.

    Parameters
    ----------
    n_modes : int or sequence of int
        Modes per link (`flexctl.plant.plant_signals`).
    n_links : int
        Links (joints) of the arm.

    Examples
    --------
    >>> from flexctl.fmi.controller import controller_inputs
    >>> controller_inputs(2)[:5]
    ['theta[0]', 'theta[1]', 'dtheta[0]', 'dtheta[1]', 'delta[0]']
    >>> controller_inputs(1, n_links=3)[:4]
    ['theta[0]', 'theta[1]', 'theta[2]', 'dtheta[0]']
    """
    measured = ("theta", "dtheta", "delta", "ddelta")
    return [s for s in plant_signals(n_modes, n_links).names("outputs") if s.split("[")[0] in measured]


@dataclass(frozen=True)
class _Controller:
    block: Any                       # the python-control block whose law the FMU runs
    gains: dict[str, Any]            # validated gains
    params: tuple[Variable, ...]     # gain parameters of the FMU
    entries: tuple[tuple[int, int], ...]   # (first entry of g, count) per gain parameter
    positive: tuple[bool, ...]


def law_block(controller: str, nominal: ArmParameters | Mapping[str, Any] | None = None,
              Ts: float = CONTROLLER_STEP) -> Any:
    """The python-control block whose law the controller FMU `controller` runs: the registry's block
    (`flexctl.laws.registry.make_block`, its default gains) with ``dt = Ts``.

    Parameters
    ----------
    controller : str
        A key of `flexctl.laws.registry` (`CONTROLLERS`).
    nominal : ArmParameters or dict, optional
        The controller's nominal model (default arm).
    Ts : float
        Sample period [s], > 0.

    Raises
    ------
    ValueError
        For an unknown key or a bad `Ts` (the message names it).

    Examples
    --------
    >>> from flexctl.fmi.controller import law_block
    >>> type(law_block("sta").law).__name__
    'STALaw'
    """
    if controller not in CONTROLLERS:
        raise ValueError(f"flexctl.fmu: controller must be one of {', '.join(CONTROLLERS)}, got {controller!r}")
    if isinstance(Ts, bool) or not isinstance(Ts, (int, float)) or not np.isfinite(Ts) or not Ts > 0:
        raise ValueError(f"flexctl.fmu: Ts must be a finite number > 0, got {Ts!r}")
    return make_block(controller, arm_parameters(nominal), dt=float(Ts))


def _controller(controller: str, gains: Mapping[str, Any] | None, nominal: ArmParameters | None,
                Ts: float) -> _Controller:
    """The block of `controller` (`law_block`), its validated gains and the FMU's gain parameters."""
    block = law_block(controller, nominal, Ts)
    law = block.law
    n = arm_parameters(nominal).n_links
    given = dict(gains or {})
    unknown = sorted(set(given) - set(law.gain_names))
    if unknown:
        raise ValueError(f"flexctl.fmu: unknown gain {unknown[0]!r} for {controller} "
                         f"(gains: {', '.join(law.gain_names)})")
    g = law.validate({**law.defaults, **given})
    params, entries, positive = [], [], []
    for k, name in enumerate(law.gain_names):
        value = g[name]
        try:
            law.validate({**g, name: np.zeros_like(np.asarray(value, dtype=float))})
            pos = False
        except ValueError:
            pos = True
        doc = f"gain {name} of the {controller} law"
        if np.ndim(value) == 0:
            params.append((name, float(value), doc + (" (both joints)" if n == 2 else " (every joint)")))
            entries.append((n * k, n))
            positive.append(pos)
        else:
            for j in range(n):
                params.append((f"{name}[{j}]", float(np.asarray(value)[j]), f"{doc}, joint {j}"))
                entries.append((n * k + j, 1))
                positive.append(pos)
    variables = tuple(Variable(name=n, vr=-1, causality="parameter", variability="tunable", initial="exact",
                               start=v, unit="", description=d) for n, v, d in params)
    return _Controller(block, g, variables, tuple(entries), tuple(positive))


def _controller_layout(ctrl: _Controller, p: ArmParameters, Ts: float, ref: Sequence[float]) -> Layout:
    n = p.n_links
    sig = {s.name: s for s in plant_signals(p.n_modes, n).outputs}
    variables: list[Variable] = []
    blocks: dict[str, tuple[int, int]] = {}

    def block(name: str, items: list[Variable]) -> None:
        first = len(variables)
        blocks[name] = (first, len(items))
        variables.extend([Variable(**{**v.__dict__, "vr": first + i}) for i, v in enumerate(items)])

    block("INPUT", [Variable(name=n, vr=-1, causality="input", variability="continuous", initial=None, start=0.0,
                             unit=sig[n].unit, description=f"measured {sig[n].description} (plant output)")
                    for n in controller_inputs(p.n_modes, n)])
    out = ([(f"tau[{j}]", "N.m", f"joint torque {j}") for j in range(n)]
           + [(f"s[{j}]", "rad/s", f"sliding variable of joint {j}") for j in range(n)])
    block("OUTPUT", [Variable(name=n, vr=-1, causality="output", variability="discrete", initial="calculated",
                              start=None, unit=u, description=d + ", held between samples") for n, u, d in out])
    block("GAIN", list(ctrl.params))
    refs = [Variable(name=f"{base}[{j}]", vr=-1, causality="parameter", variability="tunable", initial="exact",
                     start=float(ref[n * i + j]), unit=unit,
                     description=f"{doc}, joint {j}")
            for i, (base, unit, doc) in enumerate(_REFERENCE_PARAMS) for j in range(n)]
    block("REF", refs)
    block("TS", [Variable(name="Ts", vr=-1, causality="parameter", variability="fixed", initial="exact",
                          start=float(Ts), unit="s", description="sample period of the law")])
    block("TIME", [Variable(name="time", vr=-1, causality="independent", variability="continuous", initial=None,
                            start=None, unit="s", description="simulation time")])
    return Layout(tuple(variables), blocks, ())


def _controller_config(p: ArmParameters, ctrl: _Controller, lay: Layout, guid: str) -> str:
    spec = law_spec(ctrl.block.law)
    st = spec.law
    b = lay.blocks
    arr = lambda xs: "{" + ", ".join(repr(float(x)) for x in xs) + "}"  # noqa: E731
    ints = lambda xs: "{" + ", ".join(str(int(x)) for x in xs) + "}"  # noqa: E731
    big = 1.7976931348623157e308
    n = p.n_links
    tau_max = [min(float(st.tau_max[i]), big) for i in range(n)]
    lines = [config_header(p, plant_layout(p), guid).replace("#endif /* ARM_CONFIG_H */", ""),
             "/* ---- controller FMU (flexctl.fmu.build_controller) ---- */",
             "#define ARM_MODEL_CONTROLLER 1",
             f"#define CTRL_KIND {st.kind}", f"#define CTRL_DECOUPLING {st.decoupling}",
             f"#define CTRL_INPUTS {st.inputs}", f"#define CTRL_PREDICTION {float(st.prediction)!r}",
             f"#define CTRL_TAU_MAX {arr(tau_max)}", f"#define CTRL_SINGLETONS {arr(st.singletons)}",
             f"#define CTRL_N_G {spec.n_gains}", f"#define CTRL_G_START {arr(pack_gains(spec, ctrl.gains))}",
             f"#define CTRL_N_GAIN_PARAMS {len(ctrl.params)}",
             f"#define CTRL_GAIN_FIRST {ints(e[0] for e in ctrl.entries)}",
             f"#define CTRL_GAIN_COUNT {ints(e[1] for e in ctrl.entries)}",
             f"#define CTRL_GAIN_POSITIVE {ints(ctrl.positive)}",
             "#define CTRL_GAIN_NAMES {" + ", ".join(c_string(v.name) for v in ctrl.params) + "}",
             f"#define CTRL_REF_START {arr(v.start for v in lay.variables[b['REF'][0]:b['REF'][0] + 3 * n])}",
             f"#define CTRL_TS_START {lay.variables[b['TS'][0]].start!r}",
             f"#define CTRL_VR_INPUT {b['INPUT'][0]}", f"#define CTRL_VR_OUTPUT {b['OUTPUT'][0]}",
             f"#define CTRL_VR_GAIN {b['GAIN'][0]}", f"#define CTRL_VR_REF {b['REF'][0]}",
             f"#define CTRL_VR_TS {b['TS'][0]}", f"#define CTRL_VR_TIME {b['TIME'][0]}",
             "", "#endif /* ARM_CONFIG_H */", ""]
    return "\n".join(lines)


def build_controller(path: str | os.PathLike, controller: str = "sta", gains: Mapping[str, Any] | None = None,
                     nominal: ArmParameters | Mapping[str, Any] | None = None, fmi_version: int = 2,
                     Ts: float = CONTROLLER_STEP, theta0: Any = 0.0, thetaF: Any = 0.5, tf: Any = 3.0) -> Path:
    """Build a sampled-data controller as a co-simulation FMU and write it to `path`.

    The FMU runs ``ctrl_step`` / ``ctrl_reference`` of ``fmu/arm_control.c``,
    the C twins of `flexctl.controllers` and of eq. 41 that the closed-loop
    engine runs: no second copy of a control law. For an arm of ``n`` links
    (``nominal.n_links``) its inputs are the plant outputs it needs, by the
    plant's names (``theta[0..n-1]``, ``dtheta[0..n-1]``, ``delta[*]``,
    ``ddelta[*]``); its outputs are ``tau[0..n-1]`` and ``s[0..n-1]``. The gains and the reference are tunable
    parameters, ``Ts`` a fixed one. See ``fmu/ctrl_instance.h`` for the
    sampling rule.

    Parameters
    ----------
    path : path-like
        The ``.fmu`` file to write.
    controller : str
        A key of `flexctl.laws.registry` (``"sta"``, ``"nfsmc"``, ``"smc"``,
        ``"pd"``, ``"composite"``): its block (`law_block`) with ``dt = Ts`` (so the equivalent control looks ``Ts/2`` ahead, as
        the sampled-data blocks do).
    gains : dict, optional
        Start values of the gains, by the law's gain names (the block's
        defaults otherwise). Per-joint gains become ``name[0]`` ..
        ``name[n-1]``; a scalar gain (NF-SMC's ``gamma``) one parameter.
    nominal : ArmParameters or dict, optional
        The controller's nominal model of the arm (default arm).
    fmi_version : {2, 3}
    Ts : float
        Sample period [s], > 0.
    theta0, thetaF, tf : float or sequence of n floats
        Start values of the reference parameters (eq. 41), per joint.

    Returns
    -------
    pathlib.Path

    Raises
    ------
    ValueError
        For a bad controller, gain, Ts, reference or path (the message names it).
    BuildError
        Without a C compiler, or if compiling fails.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from fmpy import read_model_description
    >>> from flexctl.fmi.controller import build_controller
    >>> out = build_controller(pathlib.Path(tempfile.mkdtemp()) / "sta.fmu", "sta", gains={"k1": 12.0})
    >>> md = read_model_description(out)
    >>> [v.name for v in md.modelVariables if v.causality == "output"]
    ['tau[0]', 'tau[1]', 's[0]', 's[1]']
    >>> {v.name: float(v.start) for v in md.modelVariables if v.name.startswith("k1")}
    {'k1[0]': 12.0, 'k1[1]': 12.0}
    """

    version = fmi_version_number(fmi_version)
    out = Path(path)
    if out.suffix != ".fmu":
        raise ValueError(f"flexctl.fmu.build_controller: path must end in .fmu, got {str(out)!r}")
    p = arm_parameters(nominal)
    ref = reference_vector(theta0, thetaF, tf, p.n_links)
    ctrl = _controller(controller, gains, p, Ts)
    lay = _controller_layout(ctrl, p, float(Ts), ref)
    src = source_dir()
    missing = [f for f in _CTRL_STATIC_SOURCES if not (src / f).is_file()]
    if missing:
        raise BuildError(f"flexctl.fmu: controller sources missing in {src}: {', '.join(missing)}")
    files = read_sources(_CTRL_STATIC_SOURCES, version)
    files["arm_data.h"] = data_header(FlexibleArm(p)).encode()
    files.update(control_headers())
    h = hashlib.sha256(repr((controller, sorted((k, np.asarray(v).tolist()) for k, v in ctrl.gains.items()),
                             float(Ts), ref.tolist())).encode())
    files["controller.txt"] = h.hexdigest().encode()  # keys the GUID to the law and its start values
    guid = fmu_guid(p, version, files)
    del files["controller.txt"]
    files["arm_config.h"] = _controller_config(p, ctrl, lay, guid).encode()
    epoch = source_date_epoch()
    md = controller_description(controller, lay, guid, version, [name for name in files if name.endswith(".c")],
                                epoch, float(Ts))
    package_fmu(out, version, files, md, epoch)
    return out

