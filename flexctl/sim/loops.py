"""Closed loops: interconnects wired by name, a zero-order-hold plant, a fast path.

Three ways to run the same closed loop:

`closed_loop` + `simulate`
    ``ct.interconnect([reference, controller, plant])`` wired by signal
    name, simulated with `control.input_output_response`. A sampled-data
    controller (``dt = Ts``) gets the plant discretized by `zoh_plant`, so the
    whole loop is discrete and python-control steps it at Ts.
`zoh_plant` (`flexctl.sim.zoh`)
    The discrete-time twin of a continuous plant block: over each period
    ``[t_k, t_k + Ts)`` the input is held (zero-order hold) and the plant ODE
    is integrated by ``substeps`` fixed classical Runge-Kutta (RK4) steps
    (`flexctl.sim.zoh.rk4`, the one Python RK4).
    With Ts = 1 ms and one substep, ``h omega`` is 0.1 for the stiffest mode
    of the default arm (16 Hz clamped, 29 Hz free): the RK4 local error,
    O((h omega)^5 / 120), is below 1e-7 of the state per step.
`simulate_batch` (`flexctl.sim.batch`)
    The fast path: the same equations (the controller's law, the arm's
    equations, the same RK4 and hold, the same Euler update of the
    controller states) for many runs at once on the compiled engine
    (`flexctl.engine`, the C twins of the laws and of the arm), with
    per-run disturbances, true plants, gains and initial states.
    ``backend="python"`` runs the batched Python laws on `FlexibleArm`
    instead (the documented fallback without a C compiler).
    `tests/test_engine.py` holds the engine to the interconnect and to the
    fallback within 1e-12 rad.

A run that leaves the model's validity range (`flexctl.ModelValidityError`)
or goes non-finite is returned flagged ``diverged``, never raised. The result
types, `LoopResult` and `BatchResult`, live in `flexctl.sim.records`; every
public name above stays importable from here.
"""

from __future__ import annotations

from typing import Any
import copy

import numpy as np
import control as ct

from .._deprecate import renamed_keywords
from ..model.arm import ModelValidityError
from ..blocks.plant import arm_plant
from ..signals.reference import reference as reference_block
from ..signals.sensors import SensorModel, delay_block, measured_names, sensor_block, MEASURED_SUFFIX
from .records import BatchResult, LoopResult
from .zoh import zoh_plant, has_arm_interface  # noqa: F401  (re-exported; the private name for tests)
from .batch import simulate_batch, joint_trajectory, check_engine_supports  # noqa: F401  (re-exported)

__all__ = ["zoh_plant", "closed_loop", "simulate", "LoopResult", "simulate_batch", "BatchResult",
           "loop_outputs", "n_joints", "joint_trajectory"]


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




@renamed_keywords(X0="x0")
def simulate(loop: ct.InterconnectedSystem, T: np.ndarray, d: np.ndarray | None = None,
             x0: Any = 0.0, params: dict[str, Any] | None = None,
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
    x0 : array_like or float
        Initial state of the loop, passed to `control.input_output_response`
        as its ``X0``. ``X0=`` is accepted as a deprecated alias (one release).
    params, **kwargs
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
            resp = ct.input_output_response(loop, T, U, X0=x0, params=params, **kwargs)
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

