"""Reference trajectory (eq. 41) and disturbance signal (eq. 42) of the paper.

The reference is a python-control block with no inputs and no states whose
outputs are ``theta_d[0..n-1]``, ``dtheta_d[0..n-1]`` and ``ddtheta_d[0..n-1]`` (n joints),
computed from the analytic derivatives of eq. 41 and held at theta_F after
t_f. The disturbance is *not* a block: it is an input array for
`control.input_output_response` (the closed loop's ``d[0..n-1]`` inputs), drawn
once from a seeded generator, never inside a right-hand side.

Why t_f = 3 s (the default)
    The acceleration of eq. 41 is a single sine period of frequency 1/t_f.
    With t_f = 2 s it sits at 0.5 Hz, on top of link 1's first clamped mode
    (0.44 Hz for the default arm), and the deflection grows resonantly until
    the first-order model loses validity. t_f = 3 s (0.33 Hz) is the fastest
    round value that stays clear of that mode.

Disturbance scale
    ``scaling="torque"`` applies ``d = w sin(2 pi t)`` as a joint torque
    (sigma in N m). Held per Tw = 1 ms this breaks every controller here
    once sigma reaches ~0.03 N m, because joint 2's instantaneous (reduced)
    inertia is only ~2e-4 kg m^2. ``scaling="acceleration"`` makes sigma an
    acceleration [rad/s^2]: ``d = M_r(q0) w sin(2 pi t)`` with ``M_r`` the
    reduced joint inertia (Schur complement) of the nominal arm at rest at the
    initial configuration. This is the level at which the sliding variable
    feels the disturbance (``s' = v + M_r^-1 d``), and under it the paper's
    sigma axis (6 ... 180) spans "harmless" to "breaks"; see
    docs/controllers.md.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np
import control as ct

from ..model.arm import FlexibleArm
from ..model.params import ArmParameters

__all__ = ["trajectory", "profile", "reference", "disturbance", "disturbance_gain", "per_joint", "joint_count", "SCALINGS"]

SCALINGS = ("torque", "acceleration")


def per_joint(name: str, value: float | Sequence[float], positive: bool = False,
              nonnegative: bool = False, n: int = 2) -> np.ndarray:
    """Validate a per-joint value: a scalar (used for every joint) or shape (n,), finite.

    Parameters
    ----------
    name : str
        The value's name, for the error message.
    value : float or array_like, shape (n,)
        A scalar is broadcast to all `n` joints.
    positive, nonnegative : bool
        Require every entry > 0, or >= 0.
    n : int
        Number of joints (2, the paper's arm, by default).

    Raises
    ------
    ValueError
        Naming `name` and the value, for a wrong shape, NaN/inf, or a value
        that is not > 0 (`positive`) or not >= 0 (`nonnegative`).

    Examples
    --------
    >>> from flexctl.reference import per_joint
    >>> per_joint("tf", 3.0, positive=True).tolist()
    [3.0, 3.0]
    >>> per_joint("lam", [5.0, 6.0, 7.0], n=3).tolist()
    [5.0, 6.0, 7.0]
    """
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise ValueError(f"{name} must be a scalar or have shape ({n},), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr}")
    if positive and not np.all(arr > 0):
        raise ValueError(f"{name} must be > 0, got {arr}")
    if nonnegative and not np.all(arr >= 0):
        raise ValueError(f"{name} must be >= 0, got {arr}")
    return arr


def joint_count(n_links: int | None = None) -> int:
    """The number of joints of per-joint values: `n_links`, or the paper's 2 if None.

    Per-joint values never set the number of joints by their length: a
    length-3 value for a two-joint move is an error, not a three-joint move.

    Raises
    ------
    ValueError
        If `n_links` is not a positive int.

    Examples
    --------
    >>> from flexctl.reference import joint_count
    >>> joint_count(), joint_count(3)
    (2, 3)
    """
    if n_links is None:
        return 2
    if isinstance(n_links, bool) or not isinstance(n_links, (int, np.integer)) or n_links < 1:
        raise ValueError(f"n_links must be a positive int, got {n_links!r}")
    return int(n_links)


def trajectory(t: float | np.ndarray, theta0: float | Sequence[float] = 0.0,
               thetaF: float | Sequence[float] = 0.5, tf: float | Sequence[float] = 3.0,
               n_links: int | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Desired position, velocity and acceleration of eq. 41.

    ``theta_d = theta0 + (thetaF - theta0)/(2 pi) (2 pi t/tf - sin(2 pi t/tf))``
    for 0 <= t <= tf; theta0 before, thetaF (at rest) after.

    Parameters
    ----------
    t : float or array_like
        Time [s].
    theta0, thetaF : float or array_like, shape (n,)
        Initial and final joint angles [rad]; a scalar is used for every joint.
    tf : float or array_like, shape (n,)
        Duration of the move per joint [s], > 0.
    n_links : int, optional
        Number of joints n (default 2, the paper's arm).

    Returns
    -------
    theta_d, dtheta_d, ddtheta_d : ndarray, shape (n,) + shape(t)
        [rad], [rad/s], [rad/s^2].

    Raises
    ------
    ValueError
        If ``tf`` is not positive or a value has the wrong shape.

    Examples
    --------
    >>> from flexctl.reference import trajectory
    >>> pos, vel, acc = trajectory(1.5, 0.0, 0.5, 3.0)
    >>> [round(float(v), 4) for v in (pos[0], vel[0], acc[0])]
    [0.25, 0.3333, 0.0]
    >>> trajectory(1.5, 0.0, [0.5, 0.2, -0.1], n_links=3)[0].round(4).tolist()
    [0.25, 0.1, -0.05]
    """
    n = joint_count(n_links)
    th0, thF = per_joint("theta0", theta0, n=n), per_joint("thetaF", thetaF, n=n)
    return profile(t, th0, thF, per_joint("tf", tf, positive=True, n=n))


def profile(t: float | np.ndarray, th0: np.ndarray, thF: np.ndarray, tf: np.ndarray
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eq. 41 and its derivatives for validated per-joint (n,) arrays: the one Python eq. 41.

    `trajectory` (which validates its arguments), the `reference` block,
    the input shapers (`flexctl.shaping`) and the batch loops call it;
    ``ctrl_reference`` in ``fmu/arm_control.c`` is its C twin (held equal by
    tests/test_engine.py).

    Parameters
    ----------
    t : float or ndarray
        Time [s].
    th0, thF, tf : ndarray, shape (n,)
        Start and final angles [rad] and durations [s] (> 0) per joint,
        already validated (`per_joint`).

    Returns
    -------
    theta_d, dtheta_d, ddtheta_d : ndarray, shape (n,) + shape(t)

    Examples
    --------
    >>> import numpy as np
    >>> from flexctl.signals.reference import profile
    >>> [v.round(4).tolist() for v in profile(1.5, np.zeros(2), np.full(2, 0.5), np.array([3.0, 1.0]))]
    [[0.25, 0.5], [0.3333, 0.0], [0.0, 0.0]]
    """
    t = np.asarray(t, dtype=float)
    shape = (th0.size,) + (1,) * t.ndim
    th0, thF, tf = th0.reshape(shape), thF.reshape(shape), tf.reshape(shape)
    tau = np.clip(t, 0.0, tf)             # time inside the move, per joint
    phase = 2 * np.pi * tau / tf
    moving = (t > 0) & (t < tf)
    amp = thF - th0
    pos = th0 + amp / (2 * np.pi) * (phase - np.sin(phase))
    vel = np.where(moving, amp / tf * (1 - np.cos(phase)), 0.0)
    acc = np.where(moving, amp * 2 * np.pi / tf**2 * np.sin(phase), 0.0)
    return pos, vel, acc


def reference(theta0: float | Sequence[float] = 0.0, thetaF: float | Sequence[float] = 0.5,
              tf: float | Sequence[float] = 3.0, name: str = "ref",
              dt: float | None = None, n_links: int | None = None) -> ct.NonlinearIOSystem:
    """Eq. 41 as a static python-control block.

    Parameters
    ----------
    theta0, thetaF : float or array_like, shape (n,)
        Initial and final joint angles [rad]; stored as params
        ``f"{name}_theta0"`` and ``f"{name}_thetaF"`` (arrays of shape (n,)).
    tf : float or array_like, shape (n,)
        Move duration per joint [s], param ``f"{name}_tf"``.
    name : str
        Block name and param prefix.
    dt : float or None
        Timebase. None (default) lets the block join continuous and
        discrete interconnects alike.
    n_links : int, optional
        Number of joints n (default 2, the paper's arm).

    Returns
    -------
    control.NonlinearIOSystem
        Outputs ``theta_d[0..n-1], dtheta_d[0..n-1], ddtheta_d[0..n-1]``; no inputs.

    Examples
    --------
    >>> import numpy as np, control as ct
    >>> from flexctl.reference import reference
    >>> ref = reference(tf=3.0)
    >>> r = ct.input_output_response(ref, np.linspace(0, 4, 5))
    >>> np.round(r.outputs["theta_d[0]"], 3)
    array([0.   , 0.098, 0.402, 0.5  , 0.5  ])
    >>> reference(n_links=3).output_labels[-1]
    'ddtheta_d[2]'
    """
    n = joint_count(n_links)
    defaults = {f"{name}_theta0": per_joint("theta0", theta0, n=n),
                f"{name}_thetaF": per_joint("thetaF", thetaF, n=n),
                f"{name}_tf": per_joint("tf", tf, positive=True, n=n)}
    keys = tuple(defaults)
    last: dict[str, Any] = {"params": None, "vals": None, "t": None}

    def outfcn(t, x, u, params):
        if params is not last["params"]:    # python-control passes one dict per simulation
            vals = tuple(params.get(k, defaults[k]) for k in keys)
            if last["vals"] is None or any(a is not b for a, b in zip(vals, last["vals"])):
                last.update(vals=vals, args=(per_joint("theta0", vals[0], n=n), per_joint("thetaF", vals[1], n=n),
                                             per_joint("tf", vals[2], positive=True, n=n)), t=None)
            last["params"] = params
        if t != last["t"]:          # outputs depend on (t, params) only: memoize the last t
            last["t"], last["y"] = t, np.concatenate(profile(float(t), *last["args"]))
        return last["y"]

    outputs = [f"{b}[{i}]" for b in ("theta_d", "dtheta_d", "ddtheta_d") for i in range(n)]
    return ct.nlsys(None, outfcn, name=name, inputs=0, outputs=outputs,
                    params=defaults, dt=dt)


def disturbance_gain(scaling: str = "torque", nominal: ArmParameters | None = None,
                     theta0: float | Sequence[float] = 0.0) -> np.ndarray:
    """Matrix ``G`` mapping the eq. 42 signal to joint torques, ``d = G w sin(2 pi t)``.

    Parameters
    ----------
    scaling : {"torque", "acceleration"}
        ``"torque"``: G = I, sigma in N m. ``"acceleration"``: G = M_r(q0),
        the reduced joint inertia (Schur complement over the joint block) of
        the `nominal` arm at rest at joint angles `theta0`, so sigma is in
        rad/s^2.
    nominal : ArmParameters, optional
        Arm used for ``M_r`` and for the number of joints n (n x n result);
        the default arm if None.
    theta0 : float or array_like, shape (n,)
        Configuration at which ``M_r`` is evaluated [rad].

    Examples
    --------
    >>> from flexctl.reference import disturbance_gain
    >>> disturbance_gain("torque").tolist()
    [[1.0, 0.0], [0.0, 1.0]]
    >>> G = disturbance_gain("acceleration")
    >>> bool(G[1, 1] < 1e-3 < G[0, 0])
    True
    """
    if scaling not in SCALINGS:
        raise ValueError(f"scaling must be one of {SCALINGS}, got {scaling!r}")
    if scaling == "torque":
        return np.eye(2 if nominal is None else nominal.n_links)
    arm = FlexibleArm(nominal)
    n = arm.n_links
    q = np.zeros(arm.n_q)
    q[:n] = per_joint("theta0", theta0, n=n)
    return arm.reduced_inertia(q)


def disturbance(T: np.ndarray, sigma: float, seed: int | None = 0, Tw: float = 1e-3,
                scaling: str = "acceleration", gain: np.ndarray | None = None,
                nominal: ArmParameters | None = None) -> np.ndarray:
    """Eq. 42, ``d(t) = G w(t) sin(2 pi t)``, as an (n, len(T)) input array.

    ``w`` is Gaussian (mean 0, std `sigma`), independent per joint, drawn
    once from ``numpy.random.default_rng(seed)`` and held for `Tw` seconds
    (sample k covers ``[k Tw, (k+1) Tw)``). Held white noise has the
    strength (two-sided PSD at low frequency) ``sigma**2 * Tw``: halving Tw
    at fixed sigma halves the disturbance the loop feels. Tw = 1 ms equals
    the control period, the natural choice for a 1 kHz sampled-data study.

    Parameters
    ----------
    T : array_like, shape (nt,)
        Increasing time points [s], starting at or after 0.
    sigma : float
        Standard deviation of w, >= 0 (N m or rad/s^2, see `scaling`).
    seed : int or None
        Seed of the generator (None: fresh entropy, not reproducible).
    Tw : float
        Hold time of w [s], > 0.
    scaling : {"acceleration", "torque"}
        See `disturbance_gain`. ``"acceleration"`` (the default: sigma in
        rad/s^2, the paper's axis, what the command line and `flexctl.paper`
        use) gives 10 times less torque than ``"torque"`` (sigma in N m) on
        joint 0 and 3400 times less on joint 1. Ignored when `gain` is given.
    gain : ndarray, shape (n, n), optional
        Explicit map from ``w sin(2 pi t)`` to joint torques.
    nominal : ArmParameters, optional
        Arm for the ``"acceleration"`` scaling and the number of joints n
        (the default two-link arm if None).

    Returns
    -------
    ndarray, shape (n, nt)
        Joint disturbance torques [N m]; ``w`` is drawn as an (n, n_hold)
        array, so for n = 2 the draws are those of the two-link arm.

    Raises
    ------
    ValueError
        For ``sigma < 0`` or NaN, ``Tw <= 0``, a bad `T`, or a bad `gain`.

    Examples
    --------
    >>> import numpy as np
    >>> from flexctl.reference import disturbance
    >>> T = np.arange(0, 1, 1e-3)
    >>> d1 = disturbance(T, 6.0, seed=1, scaling="acceleration")
    >>> d2 = disturbance(T, 6.0, seed=1, scaling="acceleration")
    >>> bool(np.array_equal(d1, d2)), d1.shape
    (True, (2, 1000))
    >>> bool(np.all(disturbance(T, 0.0, scaling="torque") == 0))
    True
    """
    T = np.asarray(T, dtype=float)
    if T.ndim != 1 or T.size == 0 or not np.all(np.isfinite(T)):
        raise ValueError(f"T must be a finite 1-D array, got shape {T.shape}")
    if T[0] < 0 or np.any(np.diff(T) <= 0):
        raise ValueError("T must be increasing and start at t >= 0")
    if not (np.isfinite(sigma) and sigma >= 0):
        raise ValueError(f"sigma must be >= 0 and finite, got {sigma!r}")
    if not (np.isfinite(Tw) and Tw > 0):
        raise ValueError(f"Tw must be > 0, got {Tw!r}")
    G = (disturbance_gain(scaling, nominal) if gain is None
         else np.asarray(gain, dtype=float))
    n = 2 if nominal is None else nominal.n_links
    if G.shape != (n, n) or not np.all(np.isfinite(G)):
        raise ValueError(f"gain must be a finite ({n}, {n}) array, got shape {G.shape}")
    # Index of the hold interval of each time point; a tiny offset keeps
    # t = k Tw (floating point) in interval k.
    k = np.floor(T / Tw + 1e-9).astype(int)
    w = np.random.default_rng(seed).normal(0.0, 1.0, size=(n, k[-1] + 1)) * sigma
    return G @ (w[:, k] * np.sin(2 * np.pi * T))
