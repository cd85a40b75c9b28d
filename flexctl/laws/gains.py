"""Gain helpers for the sliding-mode controllers, with their units.

All controllers here act at acceleration level: ``s' = v + rho`` with ``s``
in rad/s, ``v`` and ``rho`` (the matched perturbation seen by ``s``) in
rad/s^2, and ``L >= sup |rho'|`` in rad/s^3.
"""

from __future__ import annotations

import math

import numpy as np

from ..signals.reference import joint_count, per_joint

__all__ = ["levant_gains", "moreno_osorio_k2", "sta_bound_gains", "smc_gain", "check_gain"]


def check_gain(name: str, value: float | np.ndarray, positive: bool = False, n: int = 2) -> np.ndarray:
    """Validate a per-joint gain: scalar (every joint) or shape (n,), finite, >= 0 (or > 0).

    Raises
    ------
    ValueError
        Naming `name` and the value.

    Examples
    --------
    >>> from flexctl.controllers.gains import check_gain
    >>> check_gain("lam", 5.0).tolist()
    [5.0, 5.0]
    >>> check_gain("k1", -1.0)
    Traceback (most recent call last):
    ...
    ValueError: k1 must be >= 0, got [-1. -1.]
    >>> check_gain("lam", [5.0, 8.0, 8.0], n=3).tolist()
    [5.0, 8.0, 8.0]
    """
    return per_joint(name, value, positive=positive, nonnegative=True, n=n)


def levant_gains(L: float | np.ndarray, n: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """Levant's rule for the simplified STA: ``k1 = 1.5 sqrt(L)``, ``k2 = 1.1 L``.

    Parameters
    ----------
    L : float or array_like, shape (n,)
        Bound on ``|rho'|`` [rad/s^3], > 0.
    n : int
        Number of joints (the paper's 2 by default).

    Returns
    -------
    k1 : ndarray, shape (n,)
        [(rad/s^2)/(rad/s)^(1/2)], multiplies ``|s|^(1/2) sign(s)``.
    k2 : ndarray, shape (n,)
        [rad/s^3], integrator gain.

    Examples
    --------
    >>> from flexctl.controllers.gains import levant_gains
    >>> [g.tolist() for g in levant_gains(100.0)]
    [[15.0, 15.0], [110.00000000000001, 110.00000000000001]]
    """
    L = check_gain("L", L, positive=True, n=joint_count(n))
    return 1.5 * np.sqrt(L), 1.1 * L


def moreno_osorio_k2(L: float | np.ndarray, k1: float | np.ndarray, n: int = 2) -> np.ndarray:
    """Moreno-Osorio sufficient bound ``k2 > 3 L + 2 L^2 / k1^2`` (no s-channel term), per joint.

    `n` is the number of joints (the paper's 2 by default).

    Examples
    --------
    >>> from flexctl.controllers.gains import moreno_osorio_k2
    >>> moreno_osorio_k2(1.0, 1.0).tolist()
    [5.0, 5.0]
    """
    n = joint_count(n)
    L = check_gain("L", L, positive=True, n=n)
    k1 = check_gain("k1", k1, positive=True, n=n)
    return 3 * L + 2 * L**2 / k1**2


def sta_bound_gains(Phi: float, Gamma_m: float, Gamma_M: float,
                    margin: float = 1.2) -> tuple[float, float]:
    """Gains ``(W, lambda)`` of the saturated STA from eqs. 12-13 (Levant 1993).

    For ``s'' = phi(t, x) + gamma(t, x) u'`` with ``|phi| <= Phi`` and
    ``0 < Gamma_m <= gamma <= Gamma_M``: ``W = margin * Phi / Gamma_m``
    (eq. 12 needs ``W > Phi / Gamma_m``) and ``lambda`` from eq. 13, read as
    ``lambda^2 >= 4 Phi Gamma_M (W + Phi) / (Gamma_m^3 (W - Phi))`` (the paper
    prints "="). With the normalized control ``u = v / v_max`` of
    `super_twisting`, ``gamma = v_max`` [rad/s^2] and ``Phi`` is in rad/s^3.

    Raises
    ------
    ValueError
        If a bound is not positive, ``Gamma_m > Gamma_M``, ``margin <= 1``,
        or ``W <= Phi`` (eq. 13 then has no solution).

    Examples
    --------
    >>> from flexctl.controllers.gains import sta_bound_gains
    >>> W, lam = sta_bound_gains(Phi=1.0, Gamma_m=2.0, Gamma_M=2.0, margin=3.0)
    >>> W, round(lam, 4)
    (1.5, 2.2361)
    """
    for name, v in (("Phi", Phi), ("Gamma_m", Gamma_m), ("Gamma_M", Gamma_M)):
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"{name} must be > 0, got {v!r}")
    if Gamma_m > Gamma_M:
        raise ValueError(f"Gamma_m must be <= Gamma_M, got Gamma_m={Gamma_m!r} > Gamma_M={Gamma_M!r}")
    if not margin > 1:
        raise ValueError(f"margin must be > 1, got {margin!r}")
    W = margin * Phi / Gamma_m
    if W <= Phi:
        raise ValueError(f"W = {W!r} must exceed Phi = {Phi!r} for eq. 13; raise margin")
    lam = math.sqrt(4 * Phi * Gamma_M * (W + Phi) / (Gamma_m**3 * (W - Phi)))
    return W, lam


def smc_gain(bound: float | np.ndarray, margin: float = 1.5, n: int = 2) -> np.ndarray:
    """Switching gain ``k_c = margin * bound`` for ``k_c > |rho|`` (eq. 24, corrected), per joint.

    `n` is the number of joints (the paper's 2 by default).

    Examples
    --------
    >>> from flexctl.controllers.gains import smc_gain
    >>> smc_gain(2.0).tolist()
    [3.0, 3.0]
    """
    if not margin >= 1:
        raise ValueError(f"margin must be >= 1, got {margin!r}")
    return margin * check_gain("bound", bound, n=joint_count(n))
