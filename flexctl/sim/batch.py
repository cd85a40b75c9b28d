"""The fast path: many sampled-data closed-loop runs at once (`simulate_batch`).

The same equations as ``closed_loop`` + ``simulate`` (the controller's law,
the arm's equations, the same RK4 and hold, the same Euler update of the
controller states) for many runs at once on the compiled engine
(`flexctl.engine`, the C twins of the laws and of the arm), with per-run
disturbances, true plants, gains and initial states. ``backend="python"``
runs the batched Python laws on `FlexibleArm` instead, stepped by the one
Python RK4 (`flexctl.sim.zoh.rk4`): the documented fallback without a C
compiler. `tests/test_engine.py` holds the engine to the interconnect and
to the fallback within 1e-12 rad. Re-exported by `flexctl.loops`.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np
import control as ct

from .._deprecate import renamed_value
from ..model.arm import FlexibleArm
from ..blocks.controller import ControlLaw, Signals
from ..model.params import ArmParameters
from ..signals.reference import trajectory
from ..signals.sensors import SensorModel, sensor_noise
from .records import BatchResult
from .zoh import rk4

__all__ = ["simulate_batch", "joint_trajectory", "BACKENDS"]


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
    """`n` RK4 steps (`flexctl.sim.zoh.rk4`) of a batch of arm states; also, per run, the first failure
    (`FlexibleArm.failure` code) and its state.

    Every stage is checked as `FlexibleArm` checks each evaluation of the
    right-hand side, and so is the end state, as ``fmu/arm_engine.c`` does.
    """
    code = np.zeros(q.shape[0], dtype=int)
    where = np.full(q.shape, np.nan)
    nq = q.shape[1]

    def check(x: np.ndarray) -> None:
        qs = x[:, :nq]
        f = arm.failure(qs)
        new = (code == 0) & (f != 0)
        if new.any():
            code[new] = f[new]
            where[new] = qs[new]

    def rhs(t: float, x: np.ndarray) -> np.ndarray:
        return np.concatenate((x[:, nq:], arm.accel(x[:, :nq], x[:, nq:], u)), axis=1)

    x = rk4(rhs, 0.0, np.concatenate((q, dq), axis=1), h, n, check)
    q, dq = x[:, :nq], x[:, nq:]
    check(x)
    bad = (code == 0) & ~np.isfinite(dq).all(axis=1)
    code[bad], where[bad] = 3, q[bad]
    return q, dq, code, where


#: The backends of `simulate_batch` (``"numpy"``, the old name of ``"python"``, is deprecated).
BACKENDS = ("c", "python")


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
    backend : {"c", "python"}
        ``"c"``: the compiled engine (`flexctl.engine`, needs a C compiler
        on first use). ``"python"``: the documented fallback, the controller's
        batched Python law on `FlexibleArm` (about 100x slower), the same
        name as the blocks' ``backend="python"``. ``"numpy"``, its old name,
        is accepted with a `DeprecationWarning` for one release.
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
    backend = renamed_value("simulate_batch", "backend", backend, "numpy", "python")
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
        x0s = np.zeros((nb, 2 * nq))
        x0s[:, :nj] = pos0
    else:
        x0s = np.asarray(x0, dtype=float)
        if x0s.shape not in ((2 * nq,), (nb, 2 * nq)) or not np.all(np.isfinite(x0s)):
            raise ValueError(f"x0 must be finite with shape ({2 * nq},) or ({nb}, {2 * nq}), "
                             f"got shape {x0s.shape}")
        x0s = np.broadcast_to(x0s, (nb, 2 * nq)).copy()
    if sensors is not None and nj != 2:
        raise ValueError(f"sensors: the sensor model is for two-joint arms, the controller has {nj} joints")
    noise = sensor_noise(sensors, nb, nt, nq - nj, noise_seed)
    if backend == "c":
        check_engine_supports([law.model.params] + [p.params for p in plants])
        return _batch_engine(law, [g for _, g in gains], T, D, plants, x0s, (theta0, thetaF, tf), ref, substeps,
                             threads, sampled=reference is not None, sensors=sensors, noise=noise)
    return _batch_python(law, [g for _, g in gains], T, D, plants, x0s, ref, substeps, sensors, noise)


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


def check_engine_supports(arms: list[ArmParameters]) -> None:
    """Refuse arms the compiled engine cannot run (rather than run another model).

    The engine says which it runs through `flexctl.engine.supports`: any
    links and modes, both kinetic energies, the foreshortened field and
    the curvature energy.
    """
    from ..native import engine

    for p in arms:
        if not engine.supports(p):
            raise ValueError(f"backend 'c': the compiled engine of this build does not run a {p.n_links}-link "
                             f"arm with model {p.model!r}; use backend='python' (the batched Python model)")


def _true_arm(arm: Any, nominal: FlexibleArm) -> FlexibleArm:
    """The true plant of a run: `arm`, or the controller's `nominal` arm when None (no mismatch)."""
    from ..model.arm import arm_of

    if arm is None:
        return nominal
    if isinstance(arm, FlexibleArm):
        return arm
    if isinstance(arm, ArmParameters):
        return arm_of(arm)
    raise ValueError(f"arm must be FlexibleArm, ArmParameters or None, got {type(arm).__name__}")


def _tips(plants: list[FlexibleArm], q: np.ndarray) -> np.ndarray:
    """Tip deflections (nb, nt, n) of each run's true plant."""
    if all(p is plants[0] for p in plants):
        return plants[0].tip_deflections(q)
    return np.stack([p.tip_deflections(qb) for p, qb in zip(plants, q)])


def _batch_engine(law: ControlLaw, gains: list[dict], T: np.ndarray, D: np.ndarray, plants: list[FlexibleArm],
                  x0s: np.ndarray, move: tuple, ref: tuple, substeps: int, threads: int | None,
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
    out = engine.run(spec, T, G, D, x0s, z0, [p.params for p in plants], r_move, substeps, threads=threads,
                     r_samples=r_samples, sensors=sensors, noise=noise)
    diverged = out.status != 0
    t_div = np.where(diverged, T[np.clip(out.k_fail, 0, T.size - 1)], np.nan)
    msgs = [engine.failure_message(int(c), xf, p) if c else "" for c, xf, p in zip(out.status, out.x_fail, plants)]
    return BatchResult(T, out.q[..., :nj], out.dq[..., :nj], out.q[..., nj:], out.dq[..., nj:], _tips(plants, out.q),
                       out.tau, out.s, ref[0].T, ref[1].T, diverged, out.z, msgs, t_div, law.tau_max.copy())


def _batch_python(law: ControlLaw, gains: list[dict], T: np.ndarray, D: np.ndarray, plants: list[FlexibleArm],
                  x0s: np.ndarray, ref: tuple, substeps: int, sensors: SensorModel | None = None,
                  noise: np.ndarray | None = None) -> BatchResult:
    """The documented fallback: the batched Python law; one numpy batch per (plant, gains) group."""
    groups: dict[tuple, list[int]] = {}
    for b, (p, g) in enumerate(zip(plants, gains)):
        groups.setdefault((id(p), id(g)), []).append(b)
    parts = {}
    for idx in groups.values():
        parts[tuple(idx)] = _python_group(law, gains[idx[0]], T, D[idx], plants[idx[0]], x0s[idx], ref, substeps,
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


def _python_group(law: ControlLaw, g: dict, T: np.ndarray, D: np.ndarray, arm: FlexibleArm, x0s: np.ndarray,
                  ref: tuple, substeps: int, sensors: SensorModel | None = None,
                  noise: np.ndarray | None = None) -> dict[str, Any]:
    from ..native.engine import failure_message

    plant = arm
    pos, vel, acc = ref
    nb, nt, nq, nd, nj = D.shape[0], T.size, plant.n_q, plant.n_delta, plant.n_links
    Ts = float(T[1] - T[0])
    q, dq = x0s[:, :nq].copy(), x0s[:, nq:].copy()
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
