"""Sensor and actuator models in the loop: encoder quantisation, noisy deflections, a late torque.

The plant integrates its true state; the controller reads a *measured* state
and keeps its nominal model. `SensorModel` says how the measurement differs
from the truth, for every loop flexctl runs:

- ``encoder_counts`` (default 2**16 per revolution): the joint angles are
  read through an encoder, ``theta_m = Delta * round(theta / Delta)`` with
  ``Delta = 2 pi / counts`` (9.59e-5 rad for 2**16), rounded half to even
  (``numpy.round``, C ``rint``). None reads theta exactly.
- ``delta_noise``: white Gaussian noise of this standard deviation on each
  measured modal coordinate ``delta[j]`` (units of delta, i.e. of the mode
  shapes' normalisation; see `SensorModel.tip_noise` and
  `SensorModel.from_tip_noise` for the tip deflection it means, in metres).
- ``ddelta_noise``: the same on each measured modal rate ``ddelta[j]``.
- ``delay``: a one-sample computation delay. The torque computed from the
  measurement at t_k is applied over ``[t_{k+1}, t_{k+2})``; zero torque is
  applied over the first sample ``[t_0, t_1)``.

The joint rates ``dtheta`` are read exactly: neither quantised nor noisy.
This models a separate rate measurement (tachometer, or a velocity estimate
far finer than an encoder difference, whose resolution ``Delta / Ts`` would
be 0.096 rad/s at 1 kHz); a user who wants rate noise adds it by hand.

Noise is drawn in Python, ``numpy.random.default_rng(seed)``, one array per
run, and the same arrays are read by the C engine, the numpy fallback and the
`sensor_block`: the three agree to rounding. ``sensors=None`` everywhere
means ideal measurement (today's loops, bit for bit).

Blocks: `sensor_block` (discrete-time, between the plant's outputs and the
controller's inputs; outputs ``theta_m[i], dtheta_m[i], delta_m[j],
ddelta_m[j]``) and `delay_block` (the one-sample torque delay, ``tau_c[i] ->
tau[i]``). `flexctl.loops.closed_loop` wires both when given ``sensors=``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np
import control as ct

__all__ = ["SensorModel", "sensor_noise", "sensor_block", "delay_block", "measured_names", "MEASURED_SUFFIX"]


def _number(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name} must be a real number >= 0, got {value!r}")
    v = float(value)
    if not math.isfinite(v) or v < 0:
        raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
    return v


@dataclass(frozen=True)
class SensorModel:
    """How the controller's measurement differs from the true state (see the module docstring).

    Parameters
    ----------
    encoder_counts : int or None
        Encoder counts per revolution of each joint (>= 1); None = exact angles.
    delta_noise : float
        Standard deviation of the white noise on each measured ``delta[j]`` (>= 0).
    ddelta_noise : float
        Standard deviation of the white noise on each measured ``ddelta[j]`` (>= 0).
    delay : bool
        One-sample computation delay of the torque.

    Raises
    ------
    ValueError
        For an invalid field; the message names it and its value.

    Examples
    --------
    >>> from flexctl.sensors import SensorModel
    >>> s = SensorModel()
    >>> s.encoder_counts, f"{s.quantum:.3e}", s.has_noise
    (65536, '9.587e-05', False)
    >>> SensorModel(delta_noise=-1.0)
    Traceback (most recent call last):
    ...
    ValueError: delta_noise must be a finite number >= 0, got -1.0
    """

    encoder_counts: int | None = 2 ** 16
    delta_noise: float = 0.0
    ddelta_noise: float = 0.0
    delay: bool = False

    def __post_init__(self) -> None:
        c = self.encoder_counts
        if c is not None and (isinstance(c, bool) or not isinstance(c, (int, np.integer)) or c < 1):
            raise ValueError(f"encoder_counts must be None or an int >= 1, got {c!r}")
        if c is not None:
            object.__setattr__(self, "encoder_counts", int(c))
        object.__setattr__(self, "delta_noise", _number("delta_noise", self.delta_noise))
        object.__setattr__(self, "ddelta_noise", _number("ddelta_noise", self.ddelta_noise))
        if not isinstance(self.delay, (bool, np.bool_)):
            raise ValueError(f"delay must be True or False, got {self.delay!r}")
        object.__setattr__(self, "delay", bool(self.delay))

    @property
    def quantum(self) -> float:
        """Encoder resolution ``Delta = 2 pi / encoder_counts`` [rad]; 0.0 for exact angles."""
        return 0.0 if self.encoder_counts is None else 2 * math.pi / self.encoder_counts

    @property
    def has_noise(self) -> bool:
        """Whether any noise is drawn (``delta_noise`` or ``ddelta_noise`` > 0)."""
        return self.delta_noise > 0 or self.ddelta_noise > 0

    def measure(self, q: np.ndarray, dq: np.ndarray, noise: np.ndarray | None = None
                ) -> tuple[np.ndarray, np.ndarray]:
        """The measured ``(q_m, dq_m)`` of true states `q`, `dq` (nb, n_q), the specification.

        Parameters
        ----------
        q, dq : ndarray, shape (nb, n_q)
            True ``[theta, delta]`` and its rate.
        noise : ndarray, shape (nb, 2 n_delta), optional
            This sample's row of `sensor_noise` (already scaled): added to
            delta, then to ddelta. None: no noise.

        Examples
        --------
        >>> import numpy as np
        >>> from flexctl.sensors import SensorModel
        >>> s = SensorModel(encoder_counts=4)              # Delta = pi / 2
        >>> qm, dqm = s.measure(np.array([[1.0, -0.7, 0.1, 0.2]]), np.ones((1, 4)))
        >>> (qm / (np.pi / 2)).round(6).tolist(), dqm.tolist()
        ([[1.0, -0.0, 0.063662, 0.127324]], [[1.0, 1.0, 1.0, 1.0]])
        """
        qm, dqm = q, dq
        if self.encoder_counts is not None:
            d = self.quantum
            qm = q.copy()
            qm[:, :2] = d * np.round(q[:, :2] / d)
        if noise is not None:
            nd = q.shape[1] - 2
            qm = qm.copy() if qm is q else qm
            qm[:, 2:] = q[:, 2:] + noise[:, :nd]
            dqm = dq.copy()
            dqm[:, 2:] = dq[:, 2:] + noise[:, nd:]
        return qm, dqm

    def noise(self, nt: int, n_delta: int, seed: int = 0) -> np.ndarray | None:
        """The noise of one run: (nt, 2 n_delta), delta's then ddelta's; None without noise.

        Drawn as ``default_rng(seed).standard_normal((nt, 2, n_delta))`` and
        scaled by ``delta_noise`` and ``ddelta_noise``: the same seed gives
        the same underlying draws whatever the stds, and the first rows of a
        longer draw equal a shorter one.

        Examples
        --------
        >>> from flexctl.sensors import SensorModel
        >>> n = SensorModel(delta_noise=1e-4).noise(1000, 4, seed=1)
        >>> n.shape, bool(abs(n[:, :4].std() - 1e-4) < 1e-5), bool((n[:, 4:] == 0).all())
        ((1000, 8), True, True)
        """
        if not self.has_noise:
            return None
        _check_seed(seed)
        z = np.random.default_rng(seed).standard_normal((int(nt), 2, int(n_delta)))
        z[:, 0] *= self.delta_noise
        z[:, 1] *= self.ddelta_noise
        return z.reshape(int(nt), 2 * int(n_delta))

    def tip_noise(self, arm: Any = None) -> np.ndarray:
        """Standard deviation [m] of the tip deflection of each link that ``delta_noise`` means.

        The measured tip deflection of link i is ``w_i = sum_j phi_ij(l_i) delta_ij``,
        so independent noise of std s on each ``delta_ij`` gives ``s ||phi_i(l_i)||``.

        Examples
        --------
        >>> from flexctl.sensors import SensorModel
        >>> [round(float(v), 6) for v in SensorModel(delta_noise=1e-3).tip_noise()]
        [0.000284, 0.000886]
        """
        return self.delta_noise * _tip_norms(arm)

    @classmethod
    def from_tip_noise(cls, tip_std: float, arm: Any = None, **fields: Any) -> "SensorModel":
        """A model whose tip-deflection noise is `tip_std` [m] on the link where it is largest.

        ``delta_noise = tip_std / max_i ||phi_i(l_i)||``; the other link's tip
        noise is smaller (`tip_noise` gives both). `fields` are the other fields.

        Examples
        --------
        >>> from flexctl.sensors import SensorModel
        >>> s = SensorModel.from_tip_noise(1e-3, delay=True)
        >>> [round(float(v), 6) for v in s.tip_noise()], s.delay
        ([0.000321, 0.001], True)
        """
        tip_std = _number("tip_std", tip_std)
        return cls(delta_noise=tip_std / float(_tip_norms(arm).max()), **fields)


def _tip_norms(arm: Any) -> np.ndarray:
    from ..model.arm import arm_of, arm_params

    return np.linalg.norm(arm_of(arm_params(arm))._tip_phi, axis=1)


def _check_seed(seed: Any) -> int:
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"noise_seed must be an int >= 0 (or one per run), got {seed!r}")
    return int(seed)


def sensor_noise(sensors: SensorModel | None, nb: int, nt: int, n_delta: int,
                 noise_seed: int | Sequence[int] = 0) -> np.ndarray | None:
    """The noise arrays of a batch, (nb, nt, 2 n_delta), or None without noise.

    One int `noise_seed` gives every run the same noise (common random numbers
    across plants); a sequence gives run b the noise of ``noise_seed[b]``.

    Examples
    --------
    >>> from flexctl.sensors import SensorModel, sensor_noise
    >>> s = SensorModel(ddelta_noise=0.01)
    >>> n = sensor_noise(s, 3, 100, 4, noise_seed=[0, 1, 0])
    >>> n.shape, bool((n[0] == n[2]).all()), bool((n[0] == n[1]).all())
    ((3, 100, 8), True, False)
    """
    if sensors is not None and not isinstance(sensors, SensorModel):
        raise ValueError(f"sensors must be a SensorModel or None, got {type(sensors).__name__}")
    if isinstance(noise_seed, (int, np.integer)) and not isinstance(noise_seed, bool):
        seeds = [_check_seed(noise_seed)] * nb
    else:
        try:
            seeds = [_check_seed(s) for s in noise_seed]
        except TypeError:
            raise ValueError(f"noise_seed must be an int >= 0 or a sequence of {nb}, got {noise_seed!r}") from None
        if len(seeds) != nb:
            raise ValueError(f"noise_seed must be one int or a sequence of {nb} (one per run), got {len(seeds)}")
    if sensors is None or not sensors.has_noise:
        return None
    rows = {s: sensors.noise(nt, n_delta, s) for s in dict.fromkeys(seeds)}
    return np.stack([rows[s] for s in seeds])


def measured_names(n_modes: int = 2, suffix: str = "") -> list[str]:
    """The measured signals, in the controller's input order: theta, dtheta, delta, ddelta.

    Examples
    --------
    >>> from flexctl.sensors import measured_names
    >>> measured_names(1, "_m")
    ['theta_m[0]', 'theta_m[1]', 'dtheta_m[0]', 'dtheta_m[1]', 'delta_m[0]', 'delta_m[1]', 'ddelta_m[0]', 'ddelta_m[1]']
    """
    nd = 2 * n_modes
    return ([f"theta{suffix}[{i}]" for i in range(2)] + [f"dtheta{suffix}[{i}]" for i in range(2)]
            + [f"delta{suffix}[{i}]" for i in range(nd)] + [f"ddelta{suffix}[{i}]" for i in range(nd)])


#: The measured signals' names are the plant's with this suffix.
MEASURED_SUFFIX = "_m"


class _NoiseRows:
    """Row k of a run's noise, drawn on demand (a longer draw's first rows equal a shorter one's)."""

    def __init__(self, sensors: SensorModel, n_delta: int, seed: int) -> None:
        self.sensors, self.n_delta, self.seed = sensors, n_delta, seed
        self.rows = np.zeros((0, 2 * n_delta))

    def __call__(self, k: int) -> np.ndarray:
        if k >= self.rows.shape[0]:
            self.rows = self.sensors.noise(max(2 * self.rows.shape[0], k + 1, 1024), self.n_delta, self.seed)
        return self.rows[k]


def sensor_block(sensors: SensorModel, dt: float, n_modes: int = 2, noise_seed: int = 0,
                 name: str = "sensors") -> ct.NonlinearIOSystem:
    """The sensor model as a discrete-time python-control block (no states, pure output).

    Parameters
    ----------
    sensors : SensorModel
        The model (its ``delay`` is the separate `delay_block`).
    dt : float
        Sample time [s], > 0; sample k is read at ``t = k dt``.
    n_modes : int
        Assumed modes per link of the plant.
    noise_seed : int
        Seed of this run's noise (`SensorModel.noise`).
    name : str
        Block name.

    Returns
    -------
    control.NonlinearIOSystem
        Inputs ``theta[i], dtheta[i], delta[j], ddelta[j]`` (the plant's
        outputs), outputs the same with the suffix ``_m`` (measured).

    Examples
    --------
    >>> import numpy as np
    >>> from flexctl.sensors import SensorModel, sensor_block
    >>> blk = sensor_block(SensorModel(encoder_counts=8), 1e-3, n_modes=1)
    >>> blk.output_labels[:3], blk.dt
    (['theta_m[0]', 'theta_m[1]', 'dtheta_m[0]'], 0.001)
    >>> y = blk.output(0.0, [], np.r_[0.5, 0.3, 0.1, 0.2, 1e-3, 2e-3, 0.0, 0.0])
    >>> (y[:2] / (np.pi / 4)).tolist(), y[2:].tolist() == [0.1, 0.2, 1e-3, 2e-3, 0.0, 0.0]
    ([1.0, 0.0], True)
    """
    if not isinstance(sensors, SensorModel):
        raise ValueError(f"sensors must be a SensorModel, got {type(sensors).__name__}")
    if isinstance(dt, bool) or not isinstance(dt, (int, float)) or not math.isfinite(dt) or dt <= 0:
        raise ValueError(f"dt must be a sample time > 0, got {dt!r}")
    if isinstance(n_modes, bool) or not isinstance(n_modes, int) or n_modes < 1:
        raise ValueError(f"n_modes must be an int >= 1, got {n_modes!r}")
    seed = _check_seed(noise_seed)
    nd = 2 * n_modes
    rows = _NoiseRows(sensors, nd, seed) if sensors.has_noise else None
    iq, idq = np.r_[0:2, 4:4 + nd], np.r_[2:4, 4 + nd:4 + 2 * nd]

    def outfcn(t, x, u, params):
        u = np.asarray(u, dtype=float)
        noise = None if rows is None else rows(int(round(t / dt)))[None]
        qm, dqm = sensors.measure(u[None, iq], u[None, idq], noise)
        return np.concatenate((qm[0, :2], dqm[0, :2], qm[0, 2:], dqm[0, 2:]))

    return ct.nlsys(None, outfcn, name=name, inputs=measured_names(n_modes),
                    outputs=measured_names(n_modes, MEASURED_SUFFIX), dt=float(dt))


def delay_block(dt: float, name: str = "delay") -> ct.NonlinearIOSystem:
    """The one-sample computation delay: ``tau[k] = tau_c[k - 1]``, ``tau[0] = 0``.

    States ``tau_held[0..1]`` (start at 0: zero torque over the first sample),
    inputs ``tau_c[0..1]`` (the controller's command), outputs ``tau[0..1]``
    (applied to the plant).

    Examples
    --------
    >>> import numpy as np, control as ct
    >>> from flexctl.sensors import delay_block
    >>> T = np.arange(4) * 1e-3
    >>> r = ct.input_output_response(delay_block(1e-3), T, np.array([[1.0, 2, 3, 4], [0, 0, 0, 0]]))
    >>> r.outputs[0].tolist()
    [0.0, 1.0, 2.0, 3.0]
    """
    if isinstance(dt, bool) or not isinstance(dt, (int, float)) or not math.isfinite(dt) or dt <= 0:
        raise ValueError(f"dt must be a sample time > 0, got {dt!r}")
    return ct.nlsys(lambda t, x, u, params: np.asarray(u, dtype=float).copy(),
                    lambda t, x, u, params: np.asarray(x, dtype=float).copy(), name=name,
                    inputs=["tau_c[0]", "tau_c[1]"], outputs=["tau[0]", "tau[1]"],
                    states=["tau_held[0]", "tau_held[1]"], dt=float(dt))
