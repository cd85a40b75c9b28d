"""Performance metrics of a closed-loop run, and the divergence flag.

Definitions (per joint ``i = 0, 1``, indexed like the signals ``theta[i]``,
``tau[i]``; the worst joint is reported where one number is needed):

rise time [s]
    10 % to 90 % of the move ``theta0 -> thetaF`` (first crossings). For
    the eq. 41 reference with t_f = 3 s the reference itself takes 1.446 s
    (`reference_rise_time`), so a controller that tracks well shows about
    that number whatever its quality; `rise lag` is the informative one.
rise lag [s]
    How far the 90 % crossing of ``theta[i]`` trails that of the reference
    ``theta_d[i]`` (negative if it leads); NaN if either never reaches 90 %.
overshoot [%]
    ``max(theta - thetaF) / (thetaF - theta0) * 100``, 0 if never exceeded.
settling time [s]
    Last time ``|theta - thetaF| > 2 %`` of the move.
precision [rad]
    The paper's "precision" is never defined. Here it is the steady-state
    accuracy ``max |e|`` over ``t >= t_f + 1 s`` (after the move and its
    transient), so the paper's ``1e-7 ... 0.6`` scale reads as a final
    positioning error.
RMS position / velocity error
    Over the whole run [rad], [rad/s].
peak tip deflection [m]
    ``max |w_i(l_i)|``.
vibration settling time [s]
    Last time ``|w_i|`` exceeds 10 % of its peak; ``inf`` if it still does
    in the last 10 % of the run (not settled within the run).
peak torque [N m]
    ``max |tau_i|``.
chattering index [N m]
    Per joint: the total variation of that joint's torque over the run,
    ``sum_k |tau[i](t_{k+1}) - tau[i](t_k)|`` (one number per joint, never
    summed over the joints).

A run is ``"diverged"`` if the simulation was flagged so (model validity
left, non-finite state) or its trajectory is not finite; its metrics are NaN.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from ..signals.reference import trajectory

__all__ = ["Trajectory", "Metrics", "compute_metrics", "rise_time", "rise_lag", "overshoot", "settling_time",
           "precision", "total_variation", "vibration_settling_time", "reference_rise_time"]


@dataclass(frozen=True)
class Trajectory:
    """Signals of one run, arrays of shape (nt, n), one column per joint or link (``t``: (nt,)).

    ``status`` is ``"ok"`` or ``"diverged"``.
    """

    t: np.ndarray
    theta: np.ndarray
    dtheta: np.ndarray
    theta_d: np.ndarray
    dtheta_d: np.ndarray
    tip_deflection: np.ndarray
    tau: np.ndarray
    status: str = "ok"
    #: Per-joint torque limit [N m] of the controller (None or inf: no limit).
    tau_max: Any = None

    @classmethod
    def from_response(cls, result: Any, T: np.ndarray | None = None) -> "Trajectory":
        """From a `flexctl.loops.LoopResult` (interconnect path); ``result.metrics()`` does this for you."""
        if result.diverged and result.response is None:
            t = np.asarray(T if T is not None else [0.0], dtype=float)
            nan = np.full((t.size, 2), np.nan)
            return cls(t, nan, nan, nan, nan, nan, nan, "diverged")
        r = result.response
        n = sum(1 for name in r.output_labels if name.startswith("theta["))
        pick = lambda b: np.column_stack([np.asarray(r.outputs[f"{b}[{i}]"]) for i in range(n)])  # noqa: E731
        return cls(np.asarray(r.time), pick("theta"), pick("dtheta"), pick("theta_d"), pick("dtheta_d"),
                   pick("tip_deflection"), pick("tau"), result.status)

    @classmethod
    def from_batch(cls, batch: Any, i: int) -> "Trajectory":
        """Run `i` of a `flexctl.loops.BatchResult` (fast path)."""
        return cls(batch.t, batch.theta[i], batch.dtheta[i], batch.theta_d, batch.dtheta_d,
                   batch.tip_deflection[i], batch.tau[i], batch.status[i], getattr(batch, "tau_max", None))


@dataclass(frozen=True)
class Metrics:
    """Metrics of one run (see the module docstring); per-joint values are (n,) tuples, one per joint."""

    status: str
    rise_time: tuple
    overshoot: tuple
    settling_time: tuple
    precision: float
    rms_position_error: float
    rms_velocity_error: float
    peak_tip_deflection: tuple
    vibration_settling_time: tuple
    peak_torque: tuple
    chattering_index: tuple
    rise_lag: tuple = (math.nan, math.nan)
    #: Fraction of the samples at the torque limit, per joint (0 without a limit).
    saturation_fraction: tuple = (0.0, 0.0)

    @property
    def diverged(self) -> bool:
        """Whether the run diverged."""
        return self.status == "diverged"

    def as_dict(self) -> dict[str, Any]:
        """Flat dict, per-joint values named like the signals: ``name[0]``, ``name[1]``.

        Examples
        --------
        >>> from flexctl.metrics import Metrics
        >>> z = (0.0, 1.0)
        >>> d = Metrics("ok", z, z, z, 0.0, 0.0, 0.0, z, z, z, z).as_dict()
        >>> d["status"], d["peak_torque[1]"], d["chattering_index[0]"]
        ('ok', 1.0, 0.0)
        """
        return _flat_dict(self)


def _flat_dict(metrics: Any) -> dict[str, Any]:
    """A metrics dataclass as a flat dict, per-joint tuples named like the signals: ``name[0]``, ``name[1]``."""
    out: dict[str, Any] = {}
    for k, v in asdict(metrics).items():
        if isinstance(v, tuple):
            out.update({f"{k}[{i}]": x for i, x in enumerate(v)})
        else:
            out[k] = v
    return out


def _check(name: str, x: np.ndarray, nt: int, n: int = 2) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    if x.shape != (nt, n):
        raise ValueError(f"{name} must have shape ({nt}, {n}), got {x.shape}")
    return x


def rise_time(t: np.ndarray, y: np.ndarray, y0: float, yF: float) -> float:
    """10-90 % rise time of `y` (nt,) from `y0` to `yF` [s]; NaN if never reached.

    Examples
    --------
    >>> import numpy as np
    >>> from flexctl.metrics import rise_time
    >>> t = np.linspace(0, 1, 101)
    >>> round(rise_time(t, t, 0.0, 1.0), 6)
    0.8
    """
    if yF == y0:
        raise ValueError("rise_time: y0 and yF must differ")
    r = (np.asarray(y) - y0) / (yF - y0)
    i10, i90 = np.argmax(r >= 0.1), np.argmax(r >= 0.9)
    if r[i10] < 0.1 or r[i90] < 0.9:
        return math.nan
    return float(t[i90] - t[i10])


def rise_lag(t: np.ndarray, y: np.ndarray, y_ref: np.ndarray, y0: float, yF: float) -> float:
    """Delay of the 90 % crossing of `y` behind that of the reference `y_ref` [s]; NaN if either never gets there.

    Examples
    --------
    >>> import numpy as np
    >>> from flexctl.metrics import rise_lag
    >>> t = np.linspace(0, 2, 201)
    >>> ref = np.clip(t, 0, 1)
    >>> round(rise_lag(t, np.clip(t - 0.1, 0, 1), ref, 0.0, 1.0), 6)
    0.1
    """
    if yF == y0:
        raise ValueError("rise_lag: y0 and yF must differ")
    r, rr = ((np.asarray(v) - y0) / (yF - y0) for v in (y, y_ref))
    i, j = np.argmax(r >= 0.9), np.argmax(rr >= 0.9)
    if r[i] < 0.9 or rr[j] < 0.9:
        return math.nan
    return float(t[i] - t[j])


def overshoot(y: np.ndarray, y0: float, yF: float) -> float:
    """Overshoot beyond `yF` in percent of the move (>= 0).

    Examples
    --------
    >>> import numpy as np
    >>> from flexctl.metrics import overshoot
    >>> round(overshoot(np.array([0.0, 0.6, 0.5]), 0.0, 0.5), 9)
    20.0
    """
    return float(max(0.0, np.max((np.asarray(y) - yF) / (yF - y0))) * 100)


def settling_time(t: np.ndarray, y: np.ndarray, yF: float, band: float) -> float:
    """Last time ``|y - yF| > band`` [s] (0 if always inside).

    Examples
    --------
    >>> import numpy as np
    >>> from flexctl.metrics import settling_time
    >>> settling_time(np.arange(4.0), np.array([0.0, 0.9, 1.05, 1.0]), 1.0, 0.02)
    2.0
    """
    out = np.flatnonzero(np.abs(np.asarray(y) - yF) > band)
    return float(t[out[-1]]) if out.size else 0.0


def precision(t: np.ndarray, e: np.ndarray, t_from: float) -> float:
    """``max |e|`` over ``t >= t_from`` (all columns) [rad].

    Examples
    --------
    >>> import numpy as np
    >>> from flexctl.metrics import precision
    >>> precision(np.arange(3.0), np.array([[1.0, 0.0], [0.1, -0.2], [0.0, 0.01]]), 1.0)
    0.2
    """
    m = np.asarray(t) >= t_from
    if not m.any():
        raise ValueError(f"precision: no samples at t >= {t_from}")
    return float(np.max(np.abs(np.asarray(e)[m])))


def total_variation(x: np.ndarray) -> np.ndarray:
    """Total variation ``sum |x_{k+1} - x_k|`` along axis 0.

    Examples
    --------
    >>> import numpy as np
    >>> from flexctl.metrics import total_variation
    >>> total_variation(np.array([0.0, 1.0, -1.0, -1.0])).item()
    3.0
    """
    return np.sum(np.abs(np.diff(np.asarray(x, dtype=float), axis=0)), axis=0)


def vibration_settling_time(t: np.ndarray, w: np.ndarray, fraction: float = 0.1) -> float:
    """Last time ``|w|`` exceeds `fraction` of its peak; inf if still so in the last 10 % of the run.

    Examples
    --------
    >>> import numpy as np
    >>> from flexctl.metrics import vibration_settling_time
    >>> t = np.linspace(0, 10, 10001)
    >>> round(vibration_settling_time(t, np.exp(-t)), 2)     # exp(-t) = 0.1 at t = ln 10
    2.3
    """
    a = np.abs(np.asarray(w))
    peak = a.max()
    if peak == 0:
        return 0.0
    above = np.flatnonzero(a > fraction * peak)
    last = float(t[above[-1]])
    return math.inf if last >= t[0] + 0.9 * (t[-1] - t[0]) else last


def reference_rise_time(tf: float) -> float:
    """10-90 % rise time of the eq. 41 reference itself [s].

    Examples
    --------
    >>> from flexctl.metrics import reference_rise_time
    >>> round(reference_rise_time(3.0), 3)
    1.446
    """
    t = np.linspace(0, tf, 20001)
    return rise_time(t, trajectory(t, 0.0, 1.0, tf)[0][0], 0.0, 1.0)


def saturation_fraction(tau: np.ndarray, tau_max: float) -> float:
    """Fraction of the samples of one joint's torque at the limit ``|tau| >= tau_max`` (0 for no limit).

    Examples
    --------
    >>> import numpy as np
    >>> from flexctl.metrics import saturation_fraction
    >>> saturation_fraction(np.array([0.1, 2.0, -2.0, 1.0]), 2.0)
    0.5
    """
    if not np.isfinite(tau_max):
        return 0.0
    return float(np.mean(np.abs(tau) >= tau_max * (1 - 1e-12)))


def compute_metrics(traj: Trajectory, theta0: Any = 0.0, thetaF: Any = 0.5, tf: float = 3.0) -> Metrics:
    """All metrics of one run.

    Parameters
    ----------
    traj : Trajectory
        The run.
    theta0, thetaF : float or array_like, shape (n,)
        The move [rad] (n joints: the columns of the trajectory's arrays).
    tf : float
        Move duration [s]; precision is taken over ``t >= tf + 1``.

    Returns
    -------
    Metrics
        NaN-filled with ``status="diverged"`` for a diverged or non-finite run.

    Raises
    ------
    ValueError
        For wrong shapes, ``tf <= 0`` or ``theta0 == thetaF``.

    Examples
    --------
    >>> import numpy as np
    >>> from flexctl.metrics import Trajectory, compute_metrics
    >>> from flexctl.reference import trajectory
    >>> t = np.arange(0, 5, 1e-3)
    >>> pos, vel, _ = trajectory(t)
    >>> z = np.zeros((t.size, 2))
    >>> m = compute_metrics(Trajectory(t, pos.T, vel.T, pos.T, vel.T, z, z))
    >>> m.status, m.precision, round(m.rise_time[0], 2)
    ('ok', 0.0, 1.45)
    """
    nt = np.asarray(traj.t).size
    if not (np.isfinite(tf) and tf > 0):
        raise ValueError(f"tf must be > 0, got {tf!r}")
    shape = np.shape(traj.theta)
    n = shape[1] if len(shape) == 2 and shape[1] >= 1 else 2
    th0 = _per_joint("theta0", theta0, n)
    thF = _per_joint("thetaF", thetaF, n)
    if np.any(th0 == thF):
        raise ValueError(f"theta0 and thetaF must differ per joint, got {th0} and {thF}")
    arrays = {k: _check(k, getattr(traj, k), nt, n)
              for k in ("theta", "dtheta", "theta_d", "dtheta_d", "tip_deflection", "tau")}
    finite = all(np.all(np.isfinite(a)) for a in arrays.values())
    if traj.status == "diverged" or not finite:
        nan_n = (math.nan,) * n
        return Metrics("diverged", nan_n, nan_n, nan_n, math.nan, math.nan, math.nan, nan_n, nan_n, nan_n, nan_n,
                       nan_n, nan_n)
    t = np.asarray(traj.t, dtype=float)
    th, w, tau = arrays["theta"], arrays["tip_deflection"], arrays["tau"]
    e, de = th - arrays["theta_d"], arrays["dtheta"] - arrays["dtheta_d"]
    per = lambda f: tuple(float(f(i)) for i in range(n))  # noqa: E731
    limit = _per_joint("tau_max", np.inf if traj.tau_max is None else traj.tau_max, n)
    return Metrics(
        status="ok",
        rise_time=per(lambda i: rise_time(t, th[:, i], th0[i], thF[i])),
        overshoot=per(lambda i: overshoot(th[:, i], th0[i], thF[i])),
        settling_time=per(lambda i: settling_time(t, th[:, i], thF[i], 0.02 * abs(thF[i] - th0[i]))),
        precision=precision(t, e, tf + 1.0),
        rms_position_error=float(np.sqrt(np.mean(e**2))),
        rms_velocity_error=float(np.sqrt(np.mean(de**2))),
        peak_tip_deflection=per(lambda i: np.max(np.abs(w[:, i]))),
        vibration_settling_time=per(lambda i: vibration_settling_time(t, w[:, i])),
        peak_torque=per(lambda i: np.max(np.abs(tau[:, i]))),
        saturation_fraction=per(lambda i: saturation_fraction(tau[:, i], limit[i])),
        chattering_index=tuple(float(v) for v in total_variation(tau)),
        rise_lag=per(lambda i: rise_lag(t, th[:, i], arrays["theta_d"][:, i], th0[i], thF[i])),
    )


def _per_joint(name: str, value: Any, n: int) -> np.ndarray:
    """A scalar for every joint, or an (n,) array."""
    arr = np.asarray(value, dtype=float)
    try:
        return np.broadcast_to(arr, (n,))
    except ValueError:
        raise ValueError(f"{name} must be a scalar or have shape ({n},), got shape {arr.shape}") from None


# ---------------------------------------------------------------- tip metrics
# What the arm's user sees: the end of each link. ``w`` are the tip deflections
# ``w_i(l_i)`` [m], arrays (nt, n) with one column per link (``tip_deflection[i]``);
# ``t_end`` is the end of the commanded move (t_f for eq. 41, t_f plus the
# shaper's length for an input-shaped reference).

__all__ += ["TipMetrics", "residual_tip_vibration", "tip_settling_time", "rms_tip_deflection",
            "rigid_tip_path", "tip_path", "tip_path_error", "tip_metrics"]


def _tip_array(w: Any, nt: int | None = None) -> np.ndarray:
    w = np.asarray(w, dtype=float)
    if w.ndim != 2 or w.shape[1] < 1 or (nt is not None and w.shape[0] != nt):
        raise ValueError(f"w must have shape ({nt if nt is not None else 'nt'}, n_links), got {w.shape}")
    return w


def residual_tip_vibration(t: np.ndarray, w: np.ndarray, t_end: float,
                           window: tuple[float, float] = (1.0, 5.0)) -> tuple[float, float]:
    """Residual tip vibration per link: ``max |w_i|`` over ``[t_end + window[0], t_end + window[1]]`` [m].

    Raises
    ------
    ValueError
        If the run does not reach ``t_end + window[1]`` (the window would be cut short).

    Examples
    --------
    >>> import numpy as np
    >>> from flexctl.metrics import residual_tip_vibration
    >>> t = np.arange(0, 10, 1e-3)
    >>> w = np.column_stack([0.01 * np.exp(-t), np.zeros_like(t)])
    >>> [round(v, 6) for v in residual_tip_vibration(t, w, 3.0)]      # 0.01 exp(-4)
    [0.000183, 0.0]
    """
    t = np.asarray(t, dtype=float)
    w = _tip_array(w, t.size)
    lo, hi = t_end + window[0], t_end + window[1]
    if not (window[0] < window[1]):
        raise ValueError(f"window must be (start, stop) with start < stop, got {window!r}")
    if t[-1] < hi - 1e-9:
        raise ValueError(f"t ends at {t[-1]:g} s, before the end of the residual window t_end + {window[1]:g} = {hi:g} s")
    m = (t >= lo - 1e-9) & (t <= hi + 1e-9)
    return tuple(float(v) for v in np.max(np.abs(w[m]), axis=0))


def tip_settling_time(t: np.ndarray, w: np.ndarray, t_end: float, band: float = 1e-3) -> tuple[float, float]:
    """Per link, the time after `t_end` from which ``|w_i| <= band`` until the end of the run [s].

    0 if the tip is inside the band from `t_end` on; ``inf`` if it is still
    outside at the last sample (not settled within the run).

    Examples
    --------
    >>> import numpy as np
    >>> from flexctl.metrics import tip_settling_time
    >>> t = np.arange(0, 10, 1e-3)
    >>> w = np.column_stack([0.01 * np.exp(-(t - 3.0)), np.full_like(t, 0.002)])
    >>> s = tip_settling_time(t, w, 3.0)            # 0.01 exp(-x) = 1e-3 at x = ln 10
    >>> round(s[0], 2), s[1]
    (2.3, inf)
    """
    t = np.asarray(t, dtype=float)
    w = _tip_array(w, t.size)
    if not (np.isfinite(band) and band > 0):
        raise ValueError(f"band must be > 0 [m], got {band!r}")
    after = t >= t_end - 1e-9
    if not after.any():
        raise ValueError(f"t has no samples at or after t_end = {t_end:g} s")
    out = []
    for i in range(w.shape[1]):
        outside = np.flatnonzero(after & (np.abs(w[:, i]) > band))
        if outside.size == 0:
            out.append(0.0)
        elif outside[-1] == t.size - 1:
            out.append(math.inf)
        else:
            out.append(float(t[outside[-1] + 1] - t_end))
    return tuple(out)


def rms_tip_deflection(w: np.ndarray) -> tuple[float, float]:
    """RMS of each link's tip deflection over the run [m].

    Examples
    --------
    >>> import numpy as np
    >>> from flexctl.metrics import rms_tip_deflection
    >>> t = np.linspace(0, 1, 100001)
    >>> w = np.column_stack([0.01 * np.sin(2 * np.pi * t), np.zeros_like(t)])
    >>> [round(v, 6) for v in rms_tip_deflection(w)]       # 0.01 / sqrt(2)
    [0.007071, 0.0]
    """
    w = _tip_array(w)
    return tuple(float(v) for v in np.sqrt(np.mean(w * w, axis=0)))


def resolve_arm(arm: Any) -> Any:
    from ..model.arm import FlexibleArm
    from ..model.params import ArmParameters
    from ..model.arm import arm_of

    if arm is None or isinstance(arm, ArmParameters):
        return arm_of(arm if arm is not None else ArmParameters())
    if not isinstance(arm, FlexibleArm):
        raise ValueError(f"arm must be FlexibleArm, ArmParameters or None, got {type(arm).__name__}")
    return arm


def tip_path(arm: Any, theta: np.ndarray, delta: np.ndarray) -> np.ndarray:
    """End-effector positions (nt, 2) [m] of `arm`: `flexctl.FlexibleArm.tip_position` on the batch.

    `theta` (nt, n_links) and `delta` (nt, n_delta); the kinematics of the
    arm's model.

    Examples
    --------
    >>> import numpy as np
    >>> from flexctl.metrics import tip_path
    >>> tip_path(None, np.array([[0.0, np.pi / 2]]), np.zeros((1, 4))).round(12).tolist()
    [[0.5, 0.5]]
    >>> from flexctl import ArmParameters
    >>> tip_path(ArmParameters.uniform(3, model="exact"), np.array([[0.0, np.pi / 2, np.pi / 2]]),
    ...          np.zeros((1, 6))).round(12).tolist()
    [[0.0, 0.5]]
    """
    arm = resolve_arm(arm)
    theta, delta = np.asarray(theta, dtype=float), np.asarray(delta, dtype=float)
    n = arm.n_links
    if theta.ndim != 2 or theta.shape[1] != n or delta.shape != (theta.shape[0], arm.n_delta):
        raise ValueError(f"theta must have shape (nt, {n}) and delta (nt, {arm.n_delta}), "
                         f"got {theta.shape} and {delta.shape}")
    if theta.shape[0] == 0:
        return np.zeros((0, 2))
    return arm.tip_position(np.concatenate((theta, delta), axis=1))


def rigid_tip_path(arm: Any, theta_d: np.ndarray) -> np.ndarray:
    """The reference's rigid tip path: the forward kinematics of ``theta_d`` with delta = 0 (nt, 2) [m].

    Examples
    --------
    >>> import numpy as np
    >>> from flexctl.metrics import rigid_tip_path
    >>> rigid_tip_path(None, np.array([[0.0, 0.0]])).tolist()
    [[1.0, 0.0]]
    """
    a = resolve_arm(arm)
    theta_d = np.asarray(theta_d, dtype=float)
    return tip_path(a, theta_d, np.zeros((theta_d.shape[0] if theta_d.ndim == 2 else 0, a.n_delta)))


def tip_path_error(arm: Any, theta: np.ndarray, delta: np.ndarray, theta_d: np.ndarray) -> tuple[float, float]:
    """Max and RMS over the run of the distance between the tip and the rigid path of the reference [m].

    Examples
    --------
    >>> import numpy as np
    >>> from flexctl.metrics import tip_path_error
    >>> th = np.zeros((3, 2)); d = np.zeros((3, 4)); d[:, 2] = 0.01   # a static deflection of link 1
    >>> e_max, e_rms = tip_path_error(None, th, d, th)
    >>> bool(e_max == e_rms > 0)
    True
    """
    theta_d = np.asarray(theta_d, dtype=float)
    err = tip_path(arm, theta, delta) - rigid_tip_path(arm, theta_d)
    dist = np.hypot(err[:, 0], err[:, 1])
    return float(dist.max()), float(np.sqrt(np.mean(dist * dist)))


@dataclass(frozen=True)
class TipMetrics:
    """Tip-level metrics of one run; per-link values are (n_links,) tuples (link 0, link 1, ...), in m and s.

    ``residual_vibration``: max |w_i| over [t_end + 1, t_end + 5] s;
    ``tip_settling_time``: time after t_end from which |w_i| <= 1 mm (inf: not
    within the run); ``rms_tip_deflection``; ``path_error_max`` and
    ``path_error_rms``: distance of the end effector from the rigid path of
    the reference.
    """

    status: str
    residual_vibration: tuple
    tip_settling_time: tuple
    rms_tip_deflection: tuple
    path_error_max: float
    path_error_rms: float

    def as_dict(self) -> dict[str, Any]:
        """Flat dict, per-link values named ``name[0]``, ``name[1]``.

        Examples
        --------
        >>> from flexctl.metrics import TipMetrics
        >>> TipMetrics("ok", (1e-3, 0.0), (0.0, 0.0), (0.0, 0.0), 0.0, 0.0).as_dict()["residual_vibration[0]"]
        0.001
        """
        return _flat_dict(self)


def tip_metrics(t: np.ndarray, theta: np.ndarray, delta: np.ndarray, theta_d: np.ndarray, arm: Any = None,
                t_end: float = 3.0, band: float = 1e-3, window: tuple[float, float] = (1.0, 5.0),
                status: str = "ok") -> TipMetrics:
    """All tip metrics of one run (the tip deflections are computed from `delta` with `arm`).

    Parameters
    ----------
    t : ndarray, shape (nt,)
    theta, theta_d : ndarray, shape (nt, n_links)
        Joint angles and the reference [rad].
    delta : ndarray, shape (nt, n_delta)
        Modal coordinates.
    arm : FlexibleArm or ArmParameters, optional
        The true arm of the run (mode shapes and lengths).
    t_end : float
        End of the commanded move [s].
    band : float
        Settling band [m].
    window : (float, float)
        Residual window after `t_end` [s].
    status : str
        ``"diverged"`` gives NaN metrics.

    Examples
    --------
    >>> import numpy as np
    >>> from flexctl.metrics import tip_metrics
    >>> t = np.arange(0, 9, 1e-3); th = np.zeros((t.size, 2)); d = np.zeros((t.size, 4))
    >>> tip_metrics(t, th, d, th).residual_vibration
    (0.0, 0.0)
    """
    a = resolve_arm(arm)
    nan_n = (math.nan,) * a.n_links
    if status == "diverged" or not (np.all(np.isfinite(theta)) and np.all(np.isfinite(delta))):
        return TipMetrics("diverged", nan_n, nan_n, nan_n, math.nan, math.nan)
    delta = np.asarray(delta, dtype=float)
    w = a.tip_deflections(np.concatenate((np.asarray(theta, dtype=float), delta), axis=1))
    e_max, e_rms = tip_path_error(a, theta, delta, theta_d)
    return TipMetrics("ok", residual_tip_vibration(t, w, t_end, window), tip_settling_time(t, w, t_end, band),
                      rms_tip_deflection(w), e_max, e_rms)
