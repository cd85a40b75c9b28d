"""The compiled closed-loop engine: C controllers on the C plant, many runs at once.

`flexctl.controllers` (the readable specification) and ``fmu/arm_control.c``
(its C twin) hold the same control laws; ``fmu/arm_model.c`` is the C twin of
`flexctl.arm`; ``fmu/arm_engine.c`` runs ``nb`` sampled-data closed-loop
runs of ``nt`` samples with per-run disturbance, true plant, gains and
initial state. Tests hold the engine to the python-control blocks to 1e-12.
Each thread advances up to ``ARM_LANES`` (4) runs in lockstep (``arm_rhs_lanes``,
docs/engine.md "Lanes"); a run's numbers do not depend on the lanes, the
threads or the other runs. ``sensors=`` of `run` is the sensor model of
`flexctl.sensors` (``arm_engine_run_sensed``).

How it is built. On first use, the C sources shipped with flexctl (the
``fmu/`` folder, installed as ``flexctl/fmu_src``) are compiled with the
generated headers of `flexctl.native.codegen.model_headers` into a shared
library in a user cache directory (`flexctl.native.toolchain.cache_dir`:
``$FLEXCTL_CACHE_DIR``, else ``$XDG_CACHE_HOME/flexctl``, else
``~/.cache/flexctl``), one per count of modes of each link (an int for the
two-link arm, else a tuple, e.g. ``(1, 2, 3)``), keyed by a hash of the
sources, the headers, the compiler and its flags
(`flexctl.native.toolchain.cached_library`). The kinetic energy
(first order or exact, ``ArmParameters.model``) is a member of each
``ArmData``, so one library serves a true plant of one model and a
controller model of the other. `model_library` is the C model alone
(``arm_model.c`` and its flat entry points ``arm_flat.c``), for any number
of links; `CPlant` evaluates through it. Later uses load the cached
library (a few ms). Without a C compiler the first use raises
`EngineUnavailable` with a one-line message; ``simulate_batch(...,
backend="python")`` is the documented fallback.

The flat arrays (``ArmData``, tunable parameters, gains, the eq. 41
reference) are packed by `flexctl.native.packing` (see ``fmu/arm_engine.h``);
torques and sliding variables have ``n`` entries per sample for an arm of
``n`` links. This module imports the toolchain, the code generator and the
packing of `flexctl.native`, never the FMU exporter.
"""

from __future__ import annotations

import ctypes
import os
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from ..model.arm import FlexibleArm, ModelValidityError, arm_of, arm_params
from ..model.params import ArmParameters
from .codegen import model_headers
from .packing import (KINDS, EngineSensors, LawSpec, law_spec, pack_arm, pack_gains, pack_params,
                      reference_vector)
from .toolchain import BuildError, CompileError, cache_dir, cached_library, source_dir

__all__ = ["EngineUnavailable", "EngineRun", "engine_library", "model_library", "cache_dir", "pack_arm",
           "pack_params", "LawSpec", "law_spec", "pack_gains", "run", "reference", "reference_vector",
           "default_threads", "CPlant", "CController", "failure_message", "KINDS", "supports"]

_SOURCES = ("arm_model.h", "arm_model.c", "arm_control.h", "arm_control.c", "arm_engine.h", "arm_engine.c")
_C_SOURCES = ("arm_model.c", "arm_control.c", "arm_engine.c")
#: The model library (`model_library`): the C model alone, with its flat entry points.
_MODEL_SOURCES = ("arm_model.h", "arm_model.c", "arm_flat.c")
_MODEL_C_SOURCES = ("arm_model.c", "arm_flat.c")
_CFLAGS = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-fPIC", "-O3", "-D_DEFAULT_SOURCE", "-pthread")
#: status codes of the engine (ArmResult, and ENGINE_CONTROLLER_FAILED + ArmResult)
_CONTROLLER_FAILED = 16


class EngineUnavailable(RuntimeError):
    """The compiled engine cannot be built here (no C compiler, or compiling failed)."""



def _modes_per_link(n_modes: int | Sequence[int]) -> tuple[int, ...]:
    """``2`` -> ``(2, 2)`` (the two-link arm), ``(1, 2, 3)`` -> itself (one count per link)."""
    if isinstance(n_modes, (int, np.integer)) and not isinstance(n_modes, bool):
        counts: tuple[int, ...] = (int(n_modes),) * 2
    else:
        try:
            counts = tuple(int(n) for n in n_modes)
        except TypeError:
            raise ValueError(f"n_modes must be an int or one int per link, got {n_modes!r}") from None
    if len(counts) < 1 or any(n < 1 for n in counts):
        raise ValueError(f"n_modes must be >= 1 for every link, got {n_modes!r}")
    return counts



def _compile(n_modes: int | Sequence[int], sources: Sequence[str] = _SOURCES,
             c_sources: Sequence[str] = _C_SOURCES, kind: str = "engine") -> Path:
    counts = _modes_per_link(n_modes)
    src = source_dir()
    files = {name: (src / name).read_bytes() for name in sources}
    files.update(model_headers(ArmParameters(n_links=len(counts), n_modes=counts)))
    tag = f"{counts[0]}modes" if counts == (counts[0],) * 2 else "modes" + "-".join(map(str, counts))
    try:
        return cached_library(files, c_sources, _CFLAGS, f"{kind}-{tag}")
    except CompileError as exc:
        raise EngineUnavailable(f"flexctl.engine: compiling the {kind} failed: {exc.stderr}") from None


def _load(n_modes: int | Sequence[int], *args: Any) -> ctypes.CDLL:
    try:
        path = _compile(n_modes, *args)
    except BuildError as exc:           # no compiler, or no sources
        raise EngineUnavailable(f"flexctl.engine needs a C compiler: {exc} "
                                "(or pass backend='python' to simulate_batch)") from None
    return ctypes.CDLL(str(path))


def model_library(n_modes: int | Sequence[int] = 2) -> ctypes.CDLL:
    """The compiled C model alone (``fmu/arm_model.c`` and ``fmu/arm_flat.c``), for any number of links.

    Parameters
    ----------
    n_modes : int or sequence of int
        Modes per link: an int for the two-link arm, else one count per link
        (``(1, 2, 3)``: three links). One library serves both models
        (``ArmData.model`` is chosen at run time).

    Raises
    ------
    EngineUnavailable
        Without a C compiler, or if compiling fails.

    Examples
    --------
    >>> from flexctl.engine import model_library
    >>> lib = model_library((1, 2, 3))
    >>> lib.arm_flat_nl(), lib.arm_flat_nq()
    (3, 9)
    """
    return _model_library(_modes_per_link(n_modes))


@lru_cache(maxsize=16)
def _model_library(counts: tuple[int, ...]) -> ctypes.CDLL:
    lib = _load(counts, _MODEL_SOURCES, _MODEL_C_SOURCES, "model")
    vp, ip, dp = ctypes.c_void_p, ctypes.c_int, ctypes.c_double
    sigs = {"arm_flat_mass_matrix": ([vp] * 4, None), "arm_flat_bias_forces": ([vp] * 5, None),
            "arm_flat_rhs": ([vp] * 5, ip), "arm_flat_outputs": ([vp] * 4, None),
            "arm_flat_mass_matrix_tangent": ([vp] * 5, None), "arm_flat_bias_forces_tangent": ([vp] * 7, None),
            "arm_flat_rhs_tangent": ([vp] * 7, ip), "arm_flat_outputs_tangent": ([vp] * 5, None),
            "arm_flat_rhs_time": ([vp] * 4 + [ip], dp), "arm_flat_rhs_lanes": ([ip] + [vp] * 6, None)}
    for name, (args, res) in sigs.items():
        fn = getattr(lib, name)
        fn.argtypes, fn.restype = args, res
    return lib


@lru_cache(maxsize=8)
def engine_library(n_modes: int | Sequence[int] = 2) -> ctypes.CDLL:
    """The compiled engine for `n_modes` modes per link (built on first use, then cached).

    `n_modes` is an int for the two-link arm, else the modes of each link
    (``engine_library((2, 3))``); the library is keyed by these counts.

    Raises
    ------
    EngineUnavailable
        Without a C compiler, or if compiling fails; the message names the missing piece.

    Examples
    --------
    >>> from flexctl.engine import engine_library
    >>> lib = engine_library(2)
    >>> lib.engine_nq(), lib.engine_data_size()
    (6, 480)
    """
    lib = _load(_modes_per_link(n_modes))
    vp, ip, dp = ctypes.c_void_p, ctypes.c_int, ctypes.c_double
    lib.arm_engine_run.argtypes = [ip, ip, vp, dp, ip, vp] + [vp] * 17 + [ip]
    lib.arm_engine_run.restype = ip
    lib.arm_engine_run_sampled.argtypes = [ip, ip, vp, dp, ip, vp] + [vp] * 17 + [ip]
    lib.arm_engine_run_sampled.restype = ip
    lib.arm_engine_run_sensed.argtypes = [ip, ip, vp, dp, ip, vp] + [vp] * 20 + [ip]
    lib.arm_engine_run_sensed.restype = ip
    lib.engine_measure.argtypes = [vp] * 5
    lib.engine_measure.restype = None
    lib.engine_plant_rhs.argtypes = [vp] * 5
    lib.engine_plant_rhs.restype = ip
    lib.engine_plant_outputs.argtypes = [vp] * 3
    lib.engine_plant_outputs.restype = None
    lib.engine_plant_zoh.argtypes = [vp, vp, vp, vp, dp, ip]
    lib.engine_plant_zoh.restype = ip
    lib.engine_controller_eval.argtypes = [vp] * 11
    lib.engine_controller_eval.restype = ip
    lib.engine_reference.argtypes = [dp, vp, vp]
    lib.engine_reference.restype = None
    lib.engine_nl.argtypes = []
    lib.engine_nl.restype = ip
    lib.engine_n_gains.argtypes = [ip]
    lib.engine_n_states.argtypes = [ip]
    return lib



def _library(p: ArmParameters) -> ctypes.CDLL:
    """The engine library of parameter set `p` (its links and modes), checked against ``ARM_NL``."""
    lib = engine_library(p.modes_per_link)
    if lib.engine_nl() != p.n_links:
        raise EngineUnavailable(f"flexctl.engine: the compiled engine has {lib.engine_nl()} joints, the arm has "
                                f"{p.n_links} links (model {p.model!r})")
    return lib


def supports(params: ArmParameters) -> bool:
    """Whether the compiled engine and CPlant run this arm: any links and modes, either kinetic energy,
    the foreshortened field and the curvature energy.

    Examples
    --------
    >>> from flexctl import ArmParameters
    >>> from flexctl.engine import supports
    >>> supports(ArmParameters()), supports(ArmParameters(n_links=3, n_modes=(1, 2, 3)))
    (True, True)
    >>> supports(ArmParameters(model="exact", foreshortening=True, curvature=True))
    True
    """
    return isinstance(params, ArmParameters) and 1 <= params.n_links



# ------------------------------------------------------------------------- run
@dataclass
class EngineRun:
    """Raw records of `run` (arrays (nb, nt, ...); NaN after a run's failure)."""

    q: np.ndarray
    dq: np.ndarray
    tau: np.ndarray         # (nb, nt, n_links)
    s: np.ndarray           # (nb, nt, n_links)
    z: np.ndarray           # (nb, nz): controller states at the end
    status: np.ndarray      # (nb,) int: 0 ok, else the failure code
    k_fail: np.ndarray      # (nb,) int: sample whose step failed, -1 if none
    x_fail: np.ndarray      # (nb, 2 n_q): the state at which the model failed


def _ptr(a: np.ndarray | None) -> int | None:
    return None if a is None else a.ctypes.data


def default_threads() -> int:
    """Threads of an engine batch: ``$FLEXCTL_THREADS``, else the CPUs this process may use.

    Inside a worker process of a process pool (the paper grid, sweeps, the
    comparison) the default is 1: the pool already shares out the cores.

    Examples
    --------
    >>> from flexctl.engine import default_threads
    >>> default_threads() >= 1
    True
    """
    env = os.environ.get("FLEXCTL_THREADS")
    if env:
        if not env.isdigit() or int(env) < 1:
            raise ValueError(f"FLEXCTL_THREADS must be an integer >= 1, got {env!r}")
        return int(env)
    import multiprocessing

    if multiprocessing.parent_process() is not None:
        return 1
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:          # not on Linux
        return os.cpu_count() or 1


def run(spec: LawSpec, t: np.ndarray, gains: np.ndarray, d: np.ndarray, x0: np.ndarray, z0: np.ndarray,
        plants: Sequence[ArmParameters], ref: np.ndarray, substeps: int = 1, record: bool = True,
        threads: int | None = None, r_samples: np.ndarray | None = None, sensors: Any = None,
        noise: np.ndarray | None = None) -> EngineRun:
    """Run ``nb`` closed loops on the engine (arrays already validated).

    Parameters
    ----------
    spec : LawSpec
        From `law_spec`.
    t : ndarray, shape (nt,)
        Uniform sample times [s].
    gains : ndarray, shape (nb, spec.n_gains)
    d : ndarray, shape (nb, n, nt)
        Disturbance torques [N m] (``n = spec.n_joints`` joints).
    x0 : ndarray, shape (nb, 2 n_q)
    z0 : ndarray, shape (nb, spec.n_states)
    plants : sequence of ArmParameters, length nb
        True plant of each run (all with the links and modes of the nominal model).
    ref : ndarray, shape (3 n,)
        ``theta0[0..n-1], thetaF[0..n-1], tf[0..n-1]`` of eq. 41 (`reference_vector`).
    substeps : int
        RK4 steps per sample.
    record : bool
        Record the trajectories (else only the end states and status).
    threads : int, optional
        Threads sharing the runs (`default_threads` if None); the results do
        not depend on it.
    r_samples : ndarray, shape (nt, 3 n), optional
        The reference ``[theta_d[0..n-1], dtheta_d[0..n-1], ddtheta_d[0..n-1]]``
        at each sample time, shared by the runs (``arm_engine_run_sampled``,
        e.g. an input-shaped reference of `flexctl.shaping`); `ref` is then
        ignored.
    sensors : flexctl.sensors.SensorModel, optional
        What the controller measures (``arm_engine_run_sensed``); None: the
        true state (ideal measurement).
    noise : ndarray, shape (nb, nt, 2 n_delta), optional
        The measurement noise of each run (`flexctl.sensors.sensor_noise`,
        already scaled): added to delta, then to ddelta. None: no noise.

    Returns
    -------
    EngineRun

    Raises
    ------
    ValueError
        For a plant whose links or modes differ from the nominal model's, or
        `ref`, `d`, `r_samples`, `noise` of the wrong shape.
    """
    nb, nt = d.shape[0], t.size
    n = spec.n_joints
    p0 = plants[0]
    for b, p in enumerate(plants):
        if p.n_links != n or p.modes_per_link != p0.modes_per_link:
            raise ValueError(f"plants[{b}] has {p.n_links} links and modes {p.modes_per_link}; the law's nominal "
                             f"model has {n} joints and plants[0] modes {p0.modes_per_link}")
    lib = _library(p0)
    nq = n + p0.n_delta
    c = np.ascontiguousarray
    data = c(np.stack([pack_arm(p) for p in plants]))
    pp = c(np.stack([pack_params(p) for p in plants]))
    t, gains, d, x0, z0, ref = (c(a, dtype=float) for a in (t, gains, d, x0, z0, ref))
    if ref.shape != (3 * n,):
        raise ValueError(f"ref must have shape ({3 * n},) (theta0, thetaF, tf per joint), got shape {ref.shape}")
    if d.shape != (nb, n, nt):
        raise ValueError(f"d must have shape ({nb}, {n}, {nt}), got shape {d.shape}")
    q = np.empty((nb, nt, nq)) if record else None
    dq = np.empty((nb, nt, nq)) if record else None
    tau = np.empty((nb, nt, n)) if record else None
    s = np.empty((nb, nt, n)) if record else None
    z = np.empty((nb, spec.n_states))
    status, k_fail = np.zeros(nb, dtype=np.intc), np.zeros(nb, dtype=np.intc)
    x_fail = np.empty((nb, 2 * nq))
    if r_samples is not None:
        r_samples = c(r_samples, dtype=float)
        if r_samples.shape != (nt, 3 * n) or not np.all(np.isfinite(r_samples)):
            raise ValueError(f"r_samples must be finite with shape ({nt}, {3 * n}), got shape {r_samples.shape}")
    n_threads = min(nb, threads or default_threads())
    outs = (_ptr(q), _ptr(dq), _ptr(tau), _ptr(s), _ptr(z), _ptr(status), _ptr(k_fail), _ptr(x_fail), n_threads)
    head = (nb, nt, _ptr(t), float(t[1] - t[0]), substeps, ctypes.addressof(spec.law),
            _ptr(data), _ptr(pp), _ptr(spec.model_data), _ptr(spec.model_p), _ptr(gains))
    if sensors is None and noise is None:       # the ideal measurement: the entry points of before
        entry, reference_arg = ((lib.arm_engine_run, ref) if r_samples is None
                                else (lib.arm_engine_run_sampled, r_samples))
        entry(*head, _ptr(reference_arg), _ptr(x0), _ptr(z0), _ptr(d), *outs)
    else:
        sens = None
        if sensors is not None:
            sens = EngineSensors(float(sensors.quantum), int(bool(sensors.delay)))
        if noise is not None:
            noise = c(noise, dtype=float)
            nd = nq - n
            if noise.shape != (nb, nt, 2 * nd) or not np.all(np.isfinite(noise)):
                raise ValueError(f"noise must be finite with shape ({nb}, {nt}, {2 * nd}), got shape {noise.shape}")
        lib.arm_engine_run_sensed(*head, _ptr(ref), _ptr(r_samples),
                                  None if sens is None else ctypes.addressof(sens), _ptr(noise),
                                  _ptr(x0), _ptr(z0), _ptr(d), *outs)
    return EngineRun(q, dq, tau, s, z, status.astype(int), k_fail.astype(int), x_fail)



def reference(t: float, theta0: Any = 0.0, thetaF: Any = 0.5, tf: Any = 3.0,
              arm: FlexibleArm | ArmParameters | None = None) -> np.ndarray:
    """Eq. 41 evaluated by the C twin: ``[theta_d[0..n-1], dtheta_d[0..n-1], ddtheta_d[0..n-1]]`` at `t`.

    ``n`` is the number of links of `arm` (the paper arm if None), whose
    engine library evaluates it.

    Examples
    --------
    >>> from flexctl.engine import reference
    >>> [round(float(v), 4) for v in reference(1.5)[::2]]
    [0.25, 0.3333, 0.0]
    """
    p = arm_params(arm)
    ref = reference_vector(theta0, thetaF, tf, p.n_links)
    r = np.zeros(3 * p.n_links)
    _library(p).engine_reference(float(t), ref.ctypes.data, r.ctypes.data)
    return r


def failure_message(code: int, x: np.ndarray, arm: FlexibleArm | ArmParameters | None) -> str:
    """The message of a failed run, worded as `FlexibleArm` words a `ModelValidityError`.

    Examples
    --------
    >>> import numpy as np
    >>> from flexctl.engine import failure_message
    >>> failure_message(1, np.zeros(12), None).split(":")[:2]
    ['FlexibleArm', " tip deflection beyond the model's range"]
    """
    a = arm_of(arm_params(arm))
    controller = code >= _CONTROLLER_FAILED
    msg = a.failure_message(code - _CONTROLLER_FAILED if controller else code, np.asarray(x, dtype=float)[:a.n_q])
    return ("controller's nominal model: " + msg) if controller else msg


# ----------------------------------------------------------- C-backed blocks
class CPlant:
    """The plant's right-hand side, outputs and ZOH step through the C model.

    Any number of links and either model (`model_library`); the ZOH step runs
    on the closed-loop engine (`engine_library`). Raises
    `flexctl.ModelValidityError` (the message of `FlexibleArm`) where the C
    model reports a state outside its range.

    Examples
    --------
    >>> import numpy as np
    >>> from flexctl import FlexibleArm
    >>> from flexctl.engine import CPlant
    >>> arm = FlexibleArm(); c = CPlant(arm)
    >>> x = np.zeros(12); x[1] = 0.3; u = np.array([0.1, 0.0, 0.0, 0.0])
    >>> ref = np.concatenate((x[6:], arm.forward_dynamics(x[:6], x[6:], u[:2])))
    >>> bool(np.allclose(c.rhs(x, u), ref, rtol=1e-12, atol=1e-12))
    True
    >>> from flexctl import ArmParameters
    >>> three = CPlant(ArmParameters(n_links=3, n_modes=(1, 2, 3)))    # the exact model
    >>> three.nx, three.rhs(np.zeros(18), np.r_[0.1, 0, 0, 0, 0, 0]).shape
    (18, (18,))
    """

    def __init__(self, arm: FlexibleArm | ArmParameters | None = None) -> None:
        self.params = arm_params(arm)
        self.lib = model_library(self.params.modes_per_link)
        self.nx = 2 * (self.params.n_links + self.params.n_delta)
        self.ny = self.lib.arm_flat_ny()
        self._data, self._p = pack_arm(self.params), pack_params(self.params)
        self._x, self._u = np.zeros(self.nx), np.zeros(2 * self.params.n_links)
        self._ptrs = (self._data.ctypes.data, self._p.ctypes.data, self._x.ctypes.data, self._u.ctypes.data)
        self._dx, self._y = np.zeros(self.nx), np.zeros(self.ny)
        self._dx_ptr, self._y_ptr = self._dx.ctypes.data, self._y.ctypes.data

    def _fail(self, code: int, x: np.ndarray) -> None:
        msg = failure_message(code, x, self.params)
        if code == 3:
            raise ValueError(f"FlexibleArm: non-finite state or input: x = {x}")
        raise ModelValidityError(msg)

    def rhs(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``dx/dt`` for state `x` and inputs ``u = [tau, d]``."""
        self._x[:], self._u[:] = x, u
        code = self.lib.arm_flat_rhs(*self._ptrs, self._dx_ptr)
        if code:
            self._fail(code, self._x)
        return self._dx.copy()

    def outputs(self, x: np.ndarray) -> np.ndarray:
        """The plant outputs (`flexctl.plant.plant_signals` order)."""
        self._x[:] = x
        self.lib.arm_flat_outputs(self._ptrs[0], self._ptrs[1], self._ptrs[2], self._y_ptr)
        return self._y.copy()

    def zoh_step(self, x: np.ndarray, u: np.ndarray, Ts: float, substeps: int) -> np.ndarray:
        """The state after one ZOH period (`flexctl.loops.zoh_plant`'s RK4), in C."""
        self._x[:], self._u[:] = x, u
        code = engine_library(self.params.modes_per_link).engine_plant_zoh(*self._ptrs, Ts, substeps)
        if code:                    # the C step leaves the state unchanged on failure
            self._fail(code, self._x)
        return self._x.copy()


class CController:
    """A control law evaluated by its C twin (for the C-backed controller blocks).

    Examples
    --------
    >>> import numpy as np
    >>> from flexctl.controllers.smc import SMCLaw
    >>> from flexctl.engine import CController
    >>> c = CController(SMCLaw(kc=2.0, phi=0.1))
    >>> tau, s, rate = c.evaluate(np.zeros(0), np.zeros(6), np.zeros(6), np.r_[0.1, 0, 0, 0, 0, 0],
    ...                           c.law.defaults)
    >>> s.tolist()
    [-0.5, 0.0]
    """

    def __init__(self, law: Any) -> None:
        self.law = law
        self.spec = law_spec(law)
        self.lib = _library(law.model.params)
        self._gains_for: Any = None
        self._g = np.zeros(self.spec.n_gains)
        self._z = np.zeros(max(self.spec.n_states, 1))
        nq, n = law.model.n_q, self.spec.n_joints
        self._q, self._dq, self._r = np.zeros(nq), np.zeros(nq), np.zeros(3 * n)
        self._tau, self._s, self._rate = np.zeros(n), np.zeros(n), np.zeros(max(self.spec.n_states, 1))
        self._args = (ctypes.addressof(self.spec.law), self.spec.model_data.ctypes.data,
                      self.spec.model_p.ctypes.data, self._g.ctypes.data, self._z.ctypes.data,
                      self._q.ctypes.data, self._dq.ctypes.data, self._r.ctypes.data, self._tau.ctypes.data,
                      self._s.ctypes.data, self._rate.ctypes.data)
        self._nz = self.spec.n_states

    def evaluate(self, z: np.ndarray, q: np.ndarray, dq: np.ndarray, r: np.ndarray, gains: dict[str, Any]
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Torque (n,), sliding variables (n,) and state rate (nz,) at one point (n joints).

        `r` is ``[theta_d, dtheta_d, ddtheta_d]`` (3 n,).
        """
        if gains is not self._gains_for:
            self._g[:] = pack_gains(self.spec, gains)
            self._gains_for = gains
        self.spec.law.prediction = self.law.prediction
        if self._nz:
            self._z[:] = z
        self._q[:], self._dq[:], self._r[:] = q, dq, r
        code = self.lib.engine_controller_eval(*self._args)
        if code:
            raise ModelValidityError(failure_message(_CONTROLLER_FAILED + code,
                                                     np.r_[q, dq], self.law.model.params))
        return self._tau.copy(), self._s.copy(), self._rate[:self._nz].copy()
