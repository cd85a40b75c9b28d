"""The zero-order hold: a continuous plant block sampled at Ts, and the one RK4 step behind it.

Over each period ``[t_k, t_k + Ts)`` the input is held (zero-order hold) and
the plant ODE is integrated by ``substeps`` fixed classical Runge-Kutta (RK4)
steps. `rk4` is that integrator, the one Python implementation: `zoh_plant`
steps a block's state with it, and the numpy fallback of
`flexctl.loops.simulate_batch` steps a batch of arm states with it (checking
the model's validity at every stage). Its C twin is ``arm_engine.c``.
"""

from __future__ import annotations

from typing import Any, Callable

import numpy as np
import control as ct

from ..blocks.controller import check_dt
from ..blocks.plant import PlantBlock, arm_plant, plant_signals

__all__ = ["zoh_plant", "rk4"]


def rk4(f: Callable[[float, np.ndarray], np.ndarray], t: float, x: np.ndarray, h: float, n: int,
        check: Callable[[np.ndarray], Any] | None = None) -> np.ndarray:
    """`n` classical Runge-Kutta steps of ``x' = f(t, x)`` from ``(t, x)`` with step `h`.

    Parameters
    ----------
    f : callable
        ``f(t, x) -> dx/dt``, the same shape as `x` (the held input is bound in `f`).
    t : float
        Start time [s].
    x : numpy.ndarray
        Start state: a state (n_x,) or a batch of states (nb, n_x).
    h : float
        Step [s].
    n : int
        Number of steps.
    check : callable, optional
        Called with each of the four stage states of every step, before `f`
        is evaluated there (e.g. a validity check that records failures).

    Returns
    -------
    numpy.ndarray
        The state after `n` steps.

    Examples
    --------
    >>> import numpy as np
    >>> from flexctl.sim.zoh import rk4
    >>> x = rk4(lambda t, x: -x, 0.0, np.array([1.0]), 0.1, 10)   # x' = -x over 1 s
    >>> bool(abs(x[0] - np.exp(-1.0)) < 1e-6)
    True
    """
    for i in range(n):
        ti = t + i * h
        if check is not None:
            check(x)
        k1 = f(ti, x)
        x2 = x + h / 2 * k1
        if check is not None:
            check(x2)
        k2 = f(ti + h / 2, x2)
        x3 = x + h / 2 * k2
        if check is not None:
            check(x3)
        k3 = f(ti + h / 2, x3)
        x4 = x + h * k3
        if check is not None:
            check(x4)
        k4 = f(ti + h, x4)
        x = x + h / 6 * (k1 + 2 * (k2 + k3) + k4)
    return x


def zoh_plant(plant: ct.NonlinearIOSystem | None = None, Ts: float = 1e-3, substeps: int = 1,
              strictly_proper: bool | None = None) -> PlantBlock:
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
    flexctl.plant.PlantBlock
        Discrete block, ``dt = Ts``; it keeps the plant's `arm`, `backend` and `c_plant`.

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
        return rk4(lambda ti, xi: f(ti, xi, u, params), t, np.asarray(x, dtype=float), h, substeps)

    if c_plant is not None:         # arm_plant(backend="c"): the same RK4 hold step, in C
        def updfcn(t, x, u, params):  # noqa: F811
            return c_plant(params).zoh_step(x, u, Ts, substeps)

    if strictly_proper is None:
        strictly_proper = has_arm_interface(plant)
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

    return PlantBlock(updfcn, outfcn, arm=getattr(plant, "arm", None), backend=getattr(plant, "backend", "python"),
                      c_plant=c_plant, name=plant.name, inputs=plant.input_labels, outputs=plant.output_labels,
                      states=plant.state_labels, params=dict(plant.params), dt=Ts)


def has_arm_interface(plant: ct.NonlinearIOSystem) -> bool:
    n = sum(s.startswith("theta[") for s in plant.state_labels)
    nd = plant.nstates // 2 - n
    if n < 1 or nd < n or nd > 4 * n or plant.nstates % 2:
        return False
    # The signal names depend on the total number of modes only, not on their split among links.
    counts = tuple(nd // n + (1 if i < nd % n else 0) for i in range(n))
    sig = plant_signals(counts, n)
    return (plant.output_labels == sig.names("outputs") and plant.input_labels == sig.names("inputs")
            and plant.state_labels == sig.names("states"))

