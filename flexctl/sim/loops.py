"""Closed loops: interconnects wired by name, a zero-order-hold plant, a fast path.

Three ways to run the same closed loop:

`closed_loop` + `simulate`
    ``ct.interconnect([reference, controller, plant])`` wired by signal
    name, simulated with `control.input_output_response`. A sampled-data
    controller (``dt = Ts``) gets the plant discretized by `zoh_plant`, so the
    whole loop is discrete and python-control steps it at Ts.
`zoh_plant`
    The discrete-time twin of a continuous plant block: over each period
    ``[t_k, t_k + Ts)`` the input is held (zero-order hold) and the plant ODE
    is integrated by ``substeps`` fixed classical Runge-Kutta (RK4) steps.
    With Ts = 1 ms and one substep, ``h omega`` is 0.1 for the stiffest mode
    of the default arm (16 Hz clamped, 29 Hz free): the RK4 local error,
    O((h omega)^5 / 120), is below 1e-7 of the state per step.
`simulate_batch`
    The fast path: the same equations (the controller's law, the arm's
    equations, the same RK4 and hold, the same Euler update of the
    controller states) for many runs at once on the compiled engine
    (`flexctl.engine`, the C twins of the laws and of the arm), with
    per-run disturbances, true plants, gains and initial states.
    ``backend="numpy"`` runs the batched Python laws on `FlexibleArm`
    instead (the documented fallback without a C compiler).
    `tests/test_engine.py` holds the engine to the interconnect and to the
    fallback within 1e-12 rad.

A run that leaves the model's validity range (`flexctl.ModelValidityError`)
or goes non-finite is returned flagged ``diverged``, never raised.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Sequence
import copy

import numpy as np
import control as ct

from ..model.arm import FlexibleArm, ModelValidityError
from ..blocks.controller import ControlLaw, Signals, check_dt
from ..model.params import ArmParameters
from ..blocks.plant import arm_plant, plant_signals
from ..signals.reference import reference as reference_block
from ..signals.reference import trajectory
from ..signals.sensors import SensorModel, delay_block, measured_names, sensor_block, sensor_noise, MEASURED_SUFFIX

__all__ = ["zoh_plant", "closed_loop", "simulate", "LoopResult", "simulate_batch", "BatchResult",
           "loop_outputs", "n_joints", "joint_trajectory"]


def zoh_plant(plant: ct.NonlinearIOSystem | None = None, Ts: float = 1e-3, substeps: int = 1,
              strictly_proper: bool | None = None) -> ct.NonlinearIOSystem:
    """Discretize a continuous plant block under a zero-order hold.

    Parameters
    ----------
    plant : control.NonlinearIOSystem, optional
        Continuous block (default `flexctl.arm_plant()`); its names and params
        are kept.
    Ts : float
        Sample time [s], > 0.
    substeps : int
        Fixed RK4 steps per sample, >= 1.
    strictly_proper : bool, optional
        Whether the outputs depend on the state only, which lets repeated
        output evaluations within a step be served from a cache keyed by the
        state. None: True for a plant with the `flexctl.arm_plant` signal
        interface (documented strictly proper), else False.

    Returns
    -------
    control.NonlinearIOSystem
        Discrete block, ``dt = Ts``.

    Examples
    --------
    >>> import numpy as np, control as ct
    >>> from flexctl.loops import zoh_plant
    >>> dp = zoh_plant(Ts=1e-3)
    >>> dp.dt, dp.input_labels[:2]
    (0.001, ['tau[0]', 'tau[1]'])
    >>> T = np.arange(0, 0.5, 1e-3)
    >>> U = np.zeros((4, T.size)); U[0] = 0.1
    >>> r = ct.input_output_response(dp, T, U)
    >>> bool(r.outputs["theta[0]"][-1] > 0)
    True
    """
    plant = arm_plant() if plant is None else plant
    if not isinstance(plant, ct.NonlinearIOSystem) or not plant.isctime(strict=True):
        raise ValueError(f"plant must be a continuous-time NonlinearIOSystem, got {plant!r}")
    Ts = check_dt(Ts)
    if Ts == 0:
        raise ValueError(f"Ts must be > 0, got {Ts!r}")
    if isinstance(substeps, bool) or not isinstance(substeps, int) or substeps < 1:
        raise ValueError(f"substeps must be an int >= 1, got {substeps!r}")
    f, h = plant.updfcn, Ts / substeps
    c_plant = getattr(plant, "c_plant", None)

    def updfcn(t, x, u, params):
        x = np.asarray(x, dtype=float)
        for i in range(substeps):
            ti = t + i * h
            k1 = f(ti, x, u, params)
            k2 = f(ti + h / 2, x + h / 2 * k1, u, params)
            k3 = f(ti + h / 2, x + h / 2 * k2, u, params)
            k4 = f(ti + h, x + h * k3, u, params)
            x = x + h / 6 * (k1 + 2 * (k2 + k3) + k4)
        return x

    if c_plant is not None:         # arm_plant(backend="c"): the same RK4 hold step, in C
        def updfcn(t, x, u, params):  # noqa: F811
            return c_plant(params).zoh_step(x, u, Ts, substeps)

    if strictly_proper is None:
        strictly_proper = _has_arm_interface(plant)
    g, cache = plant.outfcn, {}

    def outfcn(t, x, u, params):
        # Pure: memoizes the last few (t, x, [u,] params) evaluations, which
        # python-control repeats several times per step.
        ukey = b"" if strictly_proper else np.asarray(u, dtype=float).tobytes()
        key = (t, np.asarray(x, dtype=float).tobytes(), ukey, id(params))
        hit = cache.get(key)
        if hit is None or hit[0] is not params:
            if len(cache) >= 6:
                cache.pop(next(iter(cache)))
            hit = cache[key] = (params, g(t, x, u, params))
        return hit[1]

    block = ct.nlsys(updfcn, outfcn, name=plant.name, inputs=plant.input_labels,
                     outputs=plant.output_labels, states=plant.state_labels,
                     params=dict(plant.params), dt=Ts)
    block.c_plant = c_plant
    return block


def _has_arm_interface(plant: ct.NonlinearIOSystem) -> bool:
    n = n_joints(plant)
    nd = plant.nstates // 2 - n
    if n < 1 or nd < n or nd > 4 * n or plant.nstates % 2:
        return False
    # The signal names depend on the total number of modes only, not on their split among links.
    counts = tuple(nd // n + (1 if i < nd % n else 0) for i in range(n))
    sig = plant_signals(counts, n)
    return (plant.output_labels == sig.names("outputs") and plant.input_labels == sig.names("inputs")
            and plant.state_labels == sig.names("states"))


def n_joints(system: ct.InputOutputSystem) -> int:
    """Number of joints of a plant block or loop: its ``theta[i]`` states, else its ``d[i]`` inputs.

    Examples
    --------
    >>> from flexctl import ArmParameters, arm_plant
    >>> from flexctl.loops import n_joints
    >>> n_joints(arm_plant()), n_joints(arm_plant(ArmParameters.uniform(3, model="exact")))
    (2, 3)
    """
    states = [s for s in getattr(system, "state_labels", []) if s.startswith("theta[")]
    if states:
        return len(states)
    return len([u for u in system.input_labels if u.startswith("d[")])


def _disturbance_inputs(n: int) -> list[str]:
    return [f"d[{i}]" for i in range(n)]


def loop_outputs(controller: ct.NonlinearIOSystem, plant: ct.NonlinearIOSystem,
                 reference: ct.NonlinearIOSystem) -> list[str]:
    """Outputs of `closed_loop`: every plant, reference and controller output.

    Examples
    --------
    >>> import flexctl
    >>> from flexctl.controllers import smc
    >>> from flexctl.loops import loop_outputs
    >>> from flexctl.reference import reference
    >>> names = loop_outputs(smc(), flexctl.arm_plant(), reference())
    >>> names[0], names[-1], len(names)
    ('theta[0]', 's[1]', 28)
    """
    names = list(plant.output_labels) + list(reference.output_labels)
    return names + [n for n in controller.output_labels if n not in names]


def closed_loop(controller: ct.NonlinearIOSystem, plant: ct.NonlinearIOSystem | None = None,
                reference: ct.NonlinearIOSystem | None = None, substeps: int = 1,
                name: str = "loop", sensors: SensorModel | None = None,
                noise_seed: int = 0) -> ct.InterconnectedSystem:
    """Reference, controller and plant, wired by signal name with `ct.interconnect`.

    Parameters
    ----------
    controller : control.NonlinearIOSystem
        A flexctl controller block (continuous or sampled-data).
    plant : control.NonlinearIOSystem, optional
        Default: `flexctl.arm_plant` of the controller's nominal arm (no
        mismatch; the default arm for a block without a flexctl law). A continuous plant under a discrete
        controller is wrapped by `zoh_plant` at the controller's Ts.
    reference : control.NonlinearIOSystem, optional
        Default `flexctl.reference.reference()` (0 -> 0.5 rad in 3 s).
    substeps : int
        RK4 substeps of the ZOH plant.
    name : str
        Name of the interconnect.
    sensors : flexctl.sensors.SensorModel, optional
        Measurement between the plant and a sampled-data controller: a
        `flexctl.sensors.sensor_block` named ``"sensors"`` reads the plant's
        outputs and feeds the controller ``theta_m[i], dtheta_m[i], delta_m[j],
        ddelta_m[j]``; with ``sensors.delay`` a `flexctl.sensors.delay_block`
        named ``"delay"`` turns the controller's command ``tau_c[i]`` into the
        applied ``tau[i]``. None (default): the controller reads the plant.
    noise_seed : int
        Seed of the measurement noise (as one run of `simulate_batch`).

    Returns
    -------
    control.InterconnectedSystem
        Inputs ``d[0..n-1]`` (one per joint of the plant); outputs from `loop_outputs` (plant outputs,
        ``theta_d``, ``dtheta_d``, ``ddtheta_d``, ``tau``, ``s``; with
        sensors also the measured signals, and ``tau_c`` with a delay).

    Examples
    --------
    >>> from flexctl.controllers import smc
    >>> from flexctl.loops import closed_loop
    >>> from flexctl.sensors import SensorModel
    >>> loop = closed_loop(smc(dt=1e-3))
    >>> loop.input_labels, loop.dt
    (['d[0]', 'd[1]'], 0.001)
    >>> sensed = closed_loop(smc(dt=1e-3), sensors=SensorModel(delay=True))
    >>> [s.name for s in sensed.syslist], "tau_c[0]" in sensed.output_labels
    (['ref', 'smc', 'arm', 'sensors', 'delay'], True)
    """
    if plant is None:
        law = getattr(controller, "law", None)
        plant = arm_plant(law.model.params if law is not None else None)
    reference = reference_block() if reference is None else reference
    if sensors is not None and not (isinstance(sensors, SensorModel) and controller.isdtime(strict=True)):
        raise ValueError("sensors must be a SensorModel, with a sampled-data controller (dt > 0); got "
                         f"{type(sensors).__name__} and dt = {controller.dt!r}")
    if controller.isdtime(strict=True) and plant.isctime(strict=True):
        plant = zoh_plant(plant, controller.dt, substeps)
    inputs = _disturbance_inputs(n_joints(plant))
    if sensors is None:
        return ct.interconnect([reference, controller, plant], inputs=inputs,
                               outputs=loop_outputs(controller, plant, reference), name=name)
    if len(inputs) != 2:
        raise ValueError(f"sensors: the sensor model is for two-joint arms, the plant has {len(inputs)} joints")
    n_modes = controller.law.model.n_delta // 2
    blocks = [sensor_block(sensors, controller.dt, n_modes, noise_seed)]
    wired = copy.copy(controller)           # the same block, reading the measured signals
    plant_side = measured_names(n_modes)
    rename = dict(zip(plant_side, measured_names(n_modes, MEASURED_SUFFIX)))
    wired.update_names(inputs=[rename.get(n, n) for n in controller.input_labels])
    if sensors.delay:
        wired.update_names(outputs=[{"tau[0]": "tau_c[0]", "tau[1]": "tau_c[1]"}.get(n, n)
                                    for n in controller.output_labels])
        blocks.append(delay_block(controller.dt))
    outputs = loop_outputs(wired, plant, reference)
    outputs += [n for b in blocks for n in b.output_labels if n not in outputs]
    return ct.interconnect([reference, wired, plant, *blocks], inputs=inputs, outputs=outputs,
                           name=name)


class _ResultAPI:
    """Save, load, plot, metrics and display of a result (implemented in `flexctl.results`).

    python-control's `control.TimeResponseData` conventions: ``time``,
    ``outputs``, ``states``, ``inputs`` (indexed (signal, time) for one run,
    (signal, run, time) for a batch, by name or index), the labels,
    ``result(squeeze=...)``, ``to_pandas()`` and ``plot()`` returning a
    `control.ControlPlot` (see `flexctl.results.time_response`).
    """

    _squeeze: bool | None = None

    def time_response(self) -> ct.TimeResponseData:
        """The result as a `control.TimeResponseData` (`flexctl.results.time_response`)."""
        from .results import time_response

        cache = self.__dict__.setdefault("_time_response", {})
        if self._squeeze not in cache:
            cache[self._squeeze] = time_response(self, self._squeeze)
        return cache[self._squeeze]

    def __call__(self, squeeze: bool | None = None) -> Any:
        """A copy whose ``outputs``, ``states`` and ``inputs`` use python-control's `squeeze`."""

        other = copy.copy(self)
        other.__dict__.pop("_time_response", None)
        other._squeeze = squeeze
        return other

    @property
    def time(self) -> np.ndarray:
        """Time points [s] (python-control's ``time``)."""
        return self.time_response().time

    @property
    def outputs(self) -> np.ndarray:
        """Output signals, (signal, time) or, for a batch, (signal, run, time); index by name."""
        return self.time_response().outputs

    @property
    def states(self) -> np.ndarray:
        """States, indexed like `outputs` (a batch: the plant's ``[q, q']``)."""
        return self.time_response().states

    @property
    def inputs(self) -> np.ndarray | None:
        """Inputs ``d[0..1]``, indexed like `outputs` (None for a batch: it does not keep them)."""
        return self.time_response().inputs

    @property
    def output_labels(self) -> list[str]:
        """Names of the `outputs`."""
        return list(self.time_response().output_labels)

    @property
    def state_labels(self) -> list[str]:
        """Names of the `states`."""
        return list(self.time_response().state_labels)

    @property
    def input_labels(self) -> list[str]:
        """Names of the `inputs`."""
        return list(self.time_response().input_labels)

    def to_pandas(self) -> Any:
        """A `pandas.DataFrame`, one column per signal (needs pandas, not a flexctl dependency)."""
        from .results import result_to_pandas

        return result_to_pandas(self)

    def metrics(self, theta0: Any = None, thetaF: Any = None, tf: float | None = None) -> Any:
        """Metrics (`flexctl.results.result_metrics`): a `flexctl.metrics.Metrics`, one per run for a batch."""
        from .results import result_metrics

        return result_metrics(self, theta0, thetaF, tf)

    def plot(self, **kwargs: Any) -> Any:
        """Position error, tip deflection and torque (`flexctl.results.plot_result`).

        Returns a `control.ControlPlot`: ``.figure``, ``.axes`` (3 x 1), ``.lines``.
        """
        from .results import control_plot, plot_result

        fig = plot_result(self, **kwargs)
        return control_plot(fig, fig.axes[:3])

    def save(self, path: Any, metadata: dict[str, Any] | None = None) -> Any:
        """Write the result to one ``.npz`` file (`flexctl.results.save_result`); returns the path."""
        from .results import save_result

        return save_result(self, path, metadata)

    @classmethod
    def load(cls, path: Any) -> Any:
        """Read a result written by `save` (`flexctl.results.load_result`)."""
        from .results import load_result

        res = load_result(path)
        if not isinstance(res, cls):
            raise ValueError(f"{str(path)!r} holds a {type(res).__name__}, not a {cls.__name__}")
        return res

    def __repr__(self) -> str:
        from .results import result_repr

        return result_repr(self)

    def _repr_html_(self) -> str:
        from .results import result_html

        return result_html(self)


@dataclass(repr=False)
class LoopResult(_ResultAPI):
    """Outcome of one closed-loop run.

    Attributes
    ----------
    status : str
        ``"ok"`` or ``"diverged"``.
    response : control.TimeResponseData or None
        The response (None when diverged inside python-control).
    message : str
        Why the run diverged.
    """

    status: str
    response: Any = None
    message: str = ""

    @property
    def diverged(self) -> bool:
        """Whether the run was flagged diverged."""
        return self.status == "diverged"

    def signal(self, name: str) -> np.ndarray:
        """One output signal by name."""
        return np.asarray(self.response.outputs[name])

def simulate(loop: ct.InterconnectedSystem, T: np.ndarray, d: np.ndarray | None = None,
             X0: Any = 0.0, params: dict[str, Any] | None = None,
             **kwargs: Any) -> LoopResult:
    """Run `control.input_output_response`, flagging divergence instead of raising.

    Parameters
    ----------
    loop : control.InterconnectedSystem
        From `closed_loop` (inputs ``d[0..n-1]``).
    T : array_like
        Time points; for a discrete loop, spaced by its dt.
    d : array_like, shape (n, len(T)), optional
        Disturbance torques, one row per input ``d[i]`` of the loop (e.g.
        `flexctl.reference.disturbance`); zero if None.
    X0, params, **kwargs
        Passed to `control.input_output_response` (e.g. ``solve_ivp_kwargs``).

    Returns
    -------
    LoopResult
        ``status == "diverged"`` if the plant left its validity range, a
        state went non-finite, or the continuous solver failed.

    Examples
    --------
    >>> import numpy as np
    >>> from flexctl.controllers import smc
    >>> from flexctl.loops import closed_loop, simulate
    >>> res = simulate(closed_loop(smc(dt=1e-3)), np.arange(0, 0.2, 1e-3))
    >>> res.status
    'ok'
    """
    T = np.asarray(T, dtype=float)
    n = loop.ninputs
    U = np.zeros((n, T.size)) if d is None else np.asarray(d, dtype=float)
    if U.shape != (n, T.size):
        raise ValueError(f"d must have shape ({n}, {T.size}), got {U.shape}")
    if not np.all(np.isfinite(U)):
        raise ValueError("d must be finite (it has NaN or inf entries)")
    try:
        with np.errstate(over="raise", invalid="raise"):
            resp = ct.input_output_response(loop, T, U, X0=X0, params=params, **kwargs)
    except (ModelValidityError, FloatingPointError, np.linalg.LinAlgError) as exc:
        return LoopResult("diverged", None, f"{type(exc).__name__}: {exc}")
    except ValueError as exc:
        if "non-finite" in str(exc):
            return LoopResult("diverged", None, f"{type(exc).__name__}: {exc}")
        raise
    if not np.all(np.isfinite(resp.states)):
        return LoopResult("diverged", resp, "non-finite state")
    if loop.isctime(strict=True) and not resp.success:
        return LoopResult("diverged", resp, f"solver failed: {resp.message}")
    return LoopResult("ok", resp)


@dataclass(repr=False)
class BatchResult(_ResultAPI):
    """Trajectories of a batch of runs from `simulate_batch`.

    The attributes ``theta``, ``dtheta``, ``delta``, ``ddelta`` (modal
    coordinates), ``tip_deflection``, ``tau``, ``s`` have shape
    (nb, nt, ...), run first and signal last; the reference ``theta_d``,
    ``dtheta_d`` is the same for every run and has shape (nt, 2), which
    broadcasts against them (``b.theta - b.theta_d``). ``diverged`` is a
    boolean mask (nb,); a diverged run's samples after the divergence are NaN.

    The python-control view (`time`, `outputs`, `states`, ...) holds the same
    numbers indexed (signal, run, time), as `control.TimeResponseData` holds
    several traces, the reference with a run axis like every signal:
    ``b.outputs["theta[1]"]`` is ``b.theta[:, :, 1]``.
    """

    t: np.ndarray
    theta: np.ndarray
    dtheta: np.ndarray
    delta: np.ndarray
    ddelta: np.ndarray
    tip_deflection: np.ndarray
    tau: np.ndarray
    s: np.ndarray
    theta_d: np.ndarray
    dtheta_d: np.ndarray
    diverged: np.ndarray
    controller_states: np.ndarray = field(repr=False, default=None)
    #: Why each run stopped ("" for a run that did not diverge), worded as `ModelValidityError`.
    message: list = field(repr=False, default=None)
    #: Time [s] of the sample whose step left the model's range (NaN for a run that did not).
    t_diverged: np.ndarray = field(repr=False, default=None)
    #: The controller's per-joint torque limit [N m] (inf: none).
    tau_max: np.ndarray = field(repr=False, default=None)

    @property
    def status(self) -> list[str]:
        """``"ok"`` / ``"diverged"`` per run."""
        return ["diverged" if d else "ok" for d in self.diverged]

def _law_gains(controller: ct.NonlinearIOSystem, params: dict[str, Any] | None) -> tuple:
    law = getattr(controller, "law", None)
    if not isinstance(law, ControlLaw):
        raise ValueError("controller must be a flexctl controller block (it has no batched law)")
    params = params or {}
    if not isinstance(params, dict):
        raise ValueError(f"params must be a dict, got {type(params).__name__}")
    known = {f"{controller.name}_{g}" for g in law.defaults}
    unknown = sorted(set(params) - known)
    if unknown:
        k = unknown[0]
        hint = (f"; did you mean {controller.name}_{k}?" if k in law.defaults else
                "; the true plant is set by arm=, not by params" if not k.startswith(f"{controller.name}_") else "")
        raise ValueError(f"params key {k!r} is not a param of controller {controller.name!r} "
                         f"(its params: {', '.join(sorted(known))}){hint}")
    raw = {g: params.get(f"{controller.name}_{g}", v) for g, v in law.defaults.items()}
    try:
        return law, law.validate(raw)
    except ValueError as exc:
        raise ValueError(f"controller {controller.name!r} params: {exc}") from None


def _rk4(arm: FlexibleArm, q: np.ndarray, dq: np.ndarray, u: np.ndarray, h: float, n: int
         ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """`n` RK4 steps; also, per run, the first failure (`FlexibleArm.failure` code) and its state.

    Every stage is checked as `FlexibleArm` checks each evaluation of the
    right-hand side, and so is the end state, as ``fmu/arm_engine.c`` does.
    """
    code = np.zeros(q.shape[0], dtype=int)
    where = np.full(q.shape, np.nan)

    def check(qs: np.ndarray) -> None:
        f = arm.failure(qs)
        new = (code == 0) & (f != 0)
        if new.any():
            code[new] = f[new]
            where[new] = qs[new]

    for _ in range(n):
        check(q)
        a1 = arm.accel(q, dq, u)
        q2, v2 = q + h / 2 * dq, dq + h / 2 * a1
        check(q2)
        a2 = arm.accel(q2, v2, u)
        q3, v3 = q + h / 2 * v2, dq + h / 2 * a2
        check(q3)
        a3 = arm.accel(q3, v3, u)
        q4, v4 = q + h * v3, dq + h * a3
        check(q4)
        a4 = arm.accel(q4, v4, u)
        q = q + h / 6 * (dq + 2 * (v2 + v3) + v4)
        dq = dq + h / 6 * (a1 + 2 * (a2 + a3) + a4)
    check(q)
    bad = (code == 0) & ~np.isfinite(dq).all(axis=1)
    code[bad], where[bad] = 3, q[bad]
    return q, dq, code, where


BACKENDS = ("c", "numpy")


def _per_run(name: str, value: Any, nb: int, single: type | tuple) -> list:
    """`value` for each of nb runs: one value for all, or a sequence of nb values."""
    if value is None or isinstance(value, single):
        return [value] * nb
    values = list(value)
    if len(values) != nb:
        raise ValueError(f"{name} must be one value or a sequence of {nb} (one per run), got {len(values)}")
    return values


def simulate_batch(controller: ct.NonlinearIOSystem, T: np.ndarray, d: np.ndarray,
                   arm: Any = None, theta0: Any = 0.0, thetaF: Any = 0.5, tf: Any = 3.0,
                   params: Any = None, substeps: int = 1, x0: np.ndarray | None = None,
                   backend: str = "c", threads: int | None = None, reference: Any = None,
                   sensors: SensorModel | None = None, noise_seed: int | Sequence[int] = 0) -> BatchResult:
    """Fast path: many sampled-data closed-loop runs at once, on the compiled engine.

    Runs the equations of ``closed_loop(controller, arm_plant(arm),
    reference(theta0, thetaF, tf))`` with the controller sampled at
    ``Ts = T[1] - T[0]`` (whatever the block's own dt), plant under ZOH with
    `substeps` RK4 steps, and controller states updated by explicit Euler.

    Parameters
    ----------
    controller : control.NonlinearIOSystem
        A flexctl controller block (its law, options and params are used).
    T : array_like, shape (nt,)
        Uniform time grid starting at 0.
    d : array_like, shape (nb, n, nt) or (n, nt)
        Disturbance torques per run [N m], one row per joint (n: the
        controller's model's joints).
    arm : FlexibleArm or ArmParameters or sequence of nb of them, optional
        The true plant, one for all runs or one per run (model mismatch);
        the controller keeps its own nominal model. Default: the
        controller's nominal arm (no mismatch).
    theta0, thetaF, tf : float or array_like, shape (n,)
        Reference (eq. 41, per joint); the plant starts at rest at theta0.
    params : dict or sequence of nb dicts, optional
        Controller param overrides (``"<name>_<gain>"``), as for the
        interconnect; one dict per run gives per-run gains.
    substeps : int
        RK4 substeps per sample.
    x0 : array_like, shape (2 n_q,) or (nb, 2 n_q), optional
        Initial plant state ``[q, q']``; default at rest at `theta0`.
    backend : {"c", "numpy"}
        ``"c"``: the compiled engine (`flexctl.engine`, needs a C compiler
        on first use). ``"numpy"``: the documented fallback, the controller's
        batched Python law on `FlexibleArm` (about 100x slower).
    threads : int, optional
        Engine threads sharing the runs (default: `flexctl.engine.default_threads`);
        each run is computed by one thread, so results do not depend on it.
    reference : tuple of 3 arrays, shape (n, nt) each, optional
        A sampled reference ``(theta_d, dtheta_d, ddtheta_d)`` in place of eq. 41
        (e.g. `flexctl.shaping.shaped_trajectory`); the plant starts at rest at
        its first sample. `theta0`, `thetaF`, `tf` are then not used.
    sensors : flexctl.sensors.SensorModel, optional
        What the controller measures: encoder quantisation, noise on the
        modal coordinates and rates, a one-sample torque delay. The plant
        integrates the true state and the records (``theta``, ...) are true;
        ``tau`` is the torque applied to the plant. None: ideal measurement.
    noise_seed : int or sequence of nb ints
        Seed of the measurement noise (`flexctl.sensors.sensor_noise`): one
        int gives every run the same noise (common random numbers across
        plants), a sequence one seed per run. Unused without noise.

    Returns
    -------
    BatchResult
        ``message`` and ``t_diverged`` say why and when each diverged run stopped.

    Raises
    ------
    ValueError
        For a bad grid, shape, params or backend (the message names it).
    flexctl.engine.EngineUnavailable
        With ``backend="c"`` and no C compiler.

    Examples
    --------
    >>> import numpy as np
    >>> from flexctl.controllers import smc
    >>> from flexctl.loops import simulate_batch
    >>> T = np.arange(0, 0.1, 1e-3)
    >>> r = simulate_batch(smc(), T, np.zeros((3, 2, T.size)))
    >>> r.theta.shape, r.diverged.tolist()
    ((3, 100, 2), [False, False, False])
    """
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    T = np.asarray(T, dtype=float)
    if T.ndim != 1 or T.size < 2 or T[0] != 0:
        raise ValueError("T must be a 1-D grid starting at 0 with at least 2 points")
    Ts = float(T[1] - T[0])
    if not Ts > 0 or not np.allclose(np.diff(T), Ts):
        raise ValueError(f"T must be uniformly spaced with Ts > 0, got first step {Ts!r}")
    law0 = _law_gains(controller, None)[0]
    nj = law0.model.n_links
    D = np.asarray(d, dtype=float)
    D = D[None] if D.ndim == 2 else D
    if D.ndim != 3 or D.shape[1:] != (nj, T.size):
        raise ValueError(f"d must have shape (nb, {nj}, {T.size}) or ({nj}, {T.size}), got {np.shape(d)}")
    if not np.all(np.isfinite(D)):
        raise ValueError("d must be finite (it has NaN or inf entries)")
    if isinstance(substeps, bool) or not isinstance(substeps, int) or substeps < 1:
        raise ValueError(f"substeps must be an int >= 1, got {substeps!r}")
    if controller.isdtime(strict=True) and not np.isclose(controller.dt, Ts):
        raise ValueError(f"T spacing {Ts!r} must equal the controller's dt {controller.dt!r}")
    nb, nt = D.shape[0], T.size
    plants = [_true_arm(a, law0.model) for a in _per_run("arm", arm, nb, (FlexibleArm, ArmParameters))]
    gains = [_law_gains(controller, p) for p in _per_run("params", params, nb, dict)]
    law = gains[0][0]
    for p in plants:
        if p.n_q != law.model.n_q or p.n_links != nj:
            raise ValueError(f"controller model has {nj} links and {law.model.n_q} coordinates, "
                             f"plant has {p.n_links} links and {p.n_q}")
    nq = law.model.n_q
    if reference is None:
        ref = joint_trajectory(T, theta0, thetaF, tf, nj)
    else:
        ref = tuple(np.asarray(r, dtype=float) for r in reference)
        if len(ref) != 3 or any(r.shape != (nj, nt) or not np.all(np.isfinite(r)) for r in ref):
            raise ValueError(f"reference must be 3 finite arrays (theta_d, dtheta_d, ddtheta_d) of shape ({nj}, {nt})")
    pos0 = ref[0][:, 0]
    if x0 is None:
        X0 = np.zeros((nb, 2 * nq))
        X0[:, :nj] = pos0
    else:
        X0 = np.asarray(x0, dtype=float)
        if X0.shape not in ((2 * nq,), (nb, 2 * nq)) or not np.all(np.isfinite(X0)):
            raise ValueError(f"x0 must be finite with shape ({2 * nq},) or ({nb}, {2 * nq}), "
                             f"got shape {X0.shape}")
        X0 = np.broadcast_to(X0, (nb, 2 * nq)).copy()
    if sensors is not None and nj != 2:
        raise ValueError(f"sensors: the sensor model is for two-joint arms, the controller has {nj} joints")
    noise = sensor_noise(sensors, nb, nt, nq - nj, noise_seed)
    if backend == "c":
        _check_engine_supports([law.model.params] + [p.params for p in plants])
        return _batch_engine(law, [g for _, g in gains], T, D, plants, X0, (theta0, thetaF, tf), ref, substeps,
                             threads, sampled=reference is not None, sensors=sensors, noise=noise)
    return _batch_numpy(law, [g for _, g in gains], T, D, plants, X0, ref, substeps, sensors, noise)


def joint_trajectory(T: np.ndarray, theta0: Any, thetaF: Any, tf: Any, n: int = 2) -> tuple:
    """Eq. 41 for `n` joints: ``(theta_d, dtheta_d, ddtheta_d)``, each (n, nt).

    Two joints: `flexctl.reference.trajectory` itself. Otherwise each of
    `theta0`, `thetaF`, `tf` is a scalar (every joint) or has shape (n,), and
    joint i follows ``trajectory(T, theta0[i], thetaF[i], tf[i])``.

    Examples
    --------
    >>> import numpy as np
    >>> from flexctl.loops import joint_trajectory
    >>> pos, vel, acc = joint_trajectory(np.array([0.0, 1.5, 3.0]), 0.0, [0.5, 0.2, -0.1], 3.0, n=3)
    >>> pos.round(3).tolist()
    [[0.0, 0.25, 0.5], [0.0, 0.1, 0.2], [0.0, -0.05, -0.1]]
    """
    if n == 2:
        return trajectory(T, theta0, thetaF, tf)
    values = [_per_joint(name, v, n) for name, v in (("theta0", theta0), ("thetaF", thetaF), ("tf", tf))]
    rows = [trajectory(T, a, b, c) for a, b, c in zip(*values)]
    return tuple(np.array([r[k][0] for r in rows]) for k in range(3))


def _per_joint(name: str, value: Any, n: int) -> np.ndarray:
    """A scalar for every joint or a finite (n,) array."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number or a sequence of {n}, got {value!r}") from None
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be a finite scalar or have shape ({n},), got {value!r}")
    return arr


def _check_engine_supports(arms: list[ArmParameters]) -> None:
    """Refuse arms the compiled engine cannot run (rather than run another model).

    The engine says which it runs through `flexctl.engine.supports`: any
    links and modes, both kinetic energies, the foreshortened field and
    the curvature energy.
    """
    from ..native import engine

    for p in arms:
        if not engine.supports(p):
            raise ValueError(f"backend 'c': the compiled engine of this build does not run a {p.n_links}-link "
                             f"arm with model {p.model!r}; use backend='numpy' (the batched Python model)")


def _true_arm(arm: Any, nominal: FlexibleArm) -> FlexibleArm:
    """The true plant of a run: `arm`, or the controller's `nominal` arm when None (no mismatch)."""
    from ..blocks.plant import _cached_arm

    if arm is None:
        return nominal
    if isinstance(arm, FlexibleArm):
        return arm
    if isinstance(arm, ArmParameters):
        return _cached_arm(arm)
    raise ValueError(f"arm must be FlexibleArm, ArmParameters or None, got {type(arm).__name__}")


def _tips(plants: list[FlexibleArm], q: np.ndarray) -> np.ndarray:
    """Tip deflections (nb, nt, n) of each run's true plant."""
    if all(p is plants[0] for p in plants):
        return q @ plants[0]._tip_phi.T
    return np.stack([qb @ p._tip_phi.T for p, qb in zip(plants, q)])


def _batch_engine(law: ControlLaw, gains: list[dict], T: np.ndarray, D: np.ndarray, plants: list[FlexibleArm],
                  X0: np.ndarray, move: tuple, ref: tuple, substeps: int, threads: int | None,
                  sampled: bool = False, sensors: SensorModel | None = None,
                  noise: np.ndarray | None = None) -> BatchResult:
    from ..native import engine

    spec = engine.law_spec(law)
    G = np.stack([engine.pack_gains(spec, g) for g in gains])
    z0 = np.tile(law.initial_state(), (D.shape[0], 1))
    nj = plants[0].n_links
    if sampled:         # the reference read at each sample (arm_engine_run_sampled)
        r_move, r_samples = np.zeros(3 * nj), np.concatenate(ref, axis=0).T
    else:               # eq. 41 evaluated in C (ctrl_reference)
        r_move, r_samples = engine.reference_vector(*move, n_joints=nj), None
    out = engine.run(spec, T, G, D, X0, z0, [p.params for p in plants], r_move, substeps, threads=threads,
                     r_samples=r_samples, sensors=sensors, noise=noise)
    diverged = out.status != 0
    t_div = np.where(diverged, T[np.clip(out.k_fail, 0, T.size - 1)], np.nan)
    msgs = [engine.failure_message(int(c), xf, p) if c else "" for c, xf, p in zip(out.status, out.x_fail, plants)]
    return BatchResult(T, out.q[..., :nj], out.dq[..., :nj], out.q[..., nj:], out.dq[..., nj:], _tips(plants, out.q),
                       out.tau, out.s, ref[0].T, ref[1].T, diverged, out.z, msgs, t_div, law.tau_max.copy())


def _batch_numpy(law: ControlLaw, gains: list[dict], T: np.ndarray, D: np.ndarray, plants: list[FlexibleArm],
                 X0: np.ndarray, ref: tuple, substeps: int, sensors: SensorModel | None = None,
                 noise: np.ndarray | None = None) -> BatchResult:
    """The documented fallback: the batched Python law; one numpy batch per (plant, gains) group."""
    groups: dict[tuple, list[int]] = {}
    for b, (p, g) in enumerate(zip(plants, gains)):
        groups.setdefault((id(p), id(g)), []).append(b)
    parts = {}
    for idx in groups.values():
        parts[tuple(idx)] = _numpy_group(law, gains[idx[0]], T, D[idx], plants[idx[0]], X0[idx], ref, substeps,
                                         sensors, None if noise is None else noise[idx])
    nb = D.shape[0]
    first = next(iter(parts.values()))
    res = {k: np.empty((nb,) + v.shape[1:]) for k, v in first.items() if k != "msg"}
    msgs = [""] * nb
    for idx, part in parts.items():
        for k, v in part.items():
            if k == "msg":
                for i, m in zip(idx, v):
                    msgs[i] = m
            else:
                res[k][list(idx)] = v
    diverged = ~np.isnan(res["t_div"])
    return BatchResult(T, res["theta"], res["dtheta"], res["delta"], res["ddelta"], res["tip"], res["tau"],
                       res["s"], ref[0].T, ref[1].T, diverged, res["z"], msgs, res["t_div"], law.tau_max.copy())


def _numpy_group(law: ControlLaw, g: dict, T: np.ndarray, D: np.ndarray, arm: FlexibleArm, X0: np.ndarray,
                 ref: tuple, substeps: int, sensors: SensorModel | None = None,
                 noise: np.ndarray | None = None) -> dict[str, Any]:
    from ..native.engine import failure_message

    plant = arm
    pos, vel, acc = ref
    nb, nt, nq, nd, nj = D.shape[0], T.size, plant.n_q, plant.n_delta, plant.n_links
    Ts = float(T[1] - T[0])
    q, dq = X0[:, :nq].copy(), X0[:, nq:].copy()
    z = np.tile(law.initial_state(), (nb, 1))
    out = {k: np.full((nb, nt, n), np.nan) for k, n in
           (("theta", nj), ("dtheta", nj), ("delta", nd), ("ddelta", nd), ("tip", nj), ("tau", nj), ("s", nj))}
    alive = np.ones(nb, dtype=bool)
    delay = sensors is not None and sensors.delay
    held = np.zeros((nb, nj))           # the torque of the previous sample (one-sample delay)
    t_div, msgs = np.full(nb, np.nan), [""] * nb
    h = Ts / substeps
    with np.errstate(all="ignore"):
        for k in range(nt):
            idx = np.flatnonzero(alive)
            if idx.size == 0:
                break
            qa, dqa, za = q[idx], dq[idx], z[idx]
            qm, dqm = qa, dqa
            if sensors is not None:     # the controller reads the measurement (noise exists only with sensors)
                qm, dqm = sensors.measure(qa, dqa, None if noise is None else noise[idx, k])
            sig = Signals(qm, dqm, *[np.broadcast_to(x[:, k], (idx.size, nj)) for x in (pos, vel, acc)])
            tau, s, rate = law.evaluate(za, sig, g)
            computed_ok = np.isfinite(tau).all(axis=1)
            if delay:                   # apply the previous sample's torque, keep this one
                tau, held[idx] = held[idx], tau
                tau = np.where(computed_ok[:, None], tau, np.nan)
            for key, val in (("theta", qa[:, :nj]), ("dtheta", dqa[:, :nj]), ("delta", qa[:, nj:]),
                             ("ddelta", dqa[:, nj:]), ("tip", plant.tip_deflections(qa)), ("tau", tau),
                             ("s", s)):
                out[key][idx, k] = val
            qn, dqn, code, where = _rk4(plant, qa, dqa, tau + D[idx, :, k], h, substeps)
            code[(code == 0) & ~computed_ok] = 19      # controller: non-finite torque
            q[idx], dq[idx], z[idx] = qn, dqn, za + Ts * rate
            bad = code != 0
            for i, c, w in zip(idx[bad], code[bad], where[bad]):
                t_div[i] = T[k]
                msgs[i] = failure_message(int(c), w if c != 19 else qa[idx == i][0], arm)
            alive[idx[bad]] = False
    out.update(z=z, t_div=t_div, msg=msgs)
    return out
