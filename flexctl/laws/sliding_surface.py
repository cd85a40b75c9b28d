"""Sliding variable ``s = e' + lambda e`` (eq. 5-6), optionally with elastic terms.

With ``e = theta - theta_d`` (eq. 5) the paper's surface is ``s = e' +
lambda e`` (eq. 6). The joint surface leaves the flexible modes with their
structural damping only. The *elastic* surface

    s = e' + lambda e - kappa w / l

(``w`` the tip deflections, ``l`` the link lengths, ``kappa >= 0``
dimensionless per joint) keeps the relative degree one in tau (``w'`` is a
velocity) and, on ``s = 0``, commands ``theta'' = ... + kappa w'/l``: a joint
acceleration proportional to the tip deflection rate. A beam on an
accelerating hub obeys ``m w'' + c w' + k w = -m r theta''``, so this adds
modal damping. The tracking error then follows the deflection,
``e' + lambda e = kappa w/l``, and vanishes with it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["SurfaceState", "sliding_surface", "switch"]


@dataclass(frozen=True)
class SurfaceState:
    """Errors, sliding variable and reference acceleration (arrays (nb, n) for n joints).

    ``a_r`` is the joint acceleration that keeps ``s' = 0``:
    ``a_r = theta_d'' - lambda e' + kappa w'/l``, so ``s' = theta'' - a_r``.
    """

    e: np.ndarray
    de: np.ndarray
    s: np.ndarray
    a_r: np.ndarray
    #: True for the all-zero signals (q = q' = 0, zero reference) that python-control
    #: probes every step; laws may use precomputed values for that case.
    rest: bool = False


def sliding_surface(theta: np.ndarray, dtheta: np.ndarray, theta_d: np.ndarray,
                    dtheta_d: np.ndarray, ddtheta_d: np.ndarray, lam: np.ndarray,
                    kappa: np.ndarray | None = None, w: np.ndarray | None = None,
                    dw: np.ndarray | None = None, lengths: np.ndarray | None = None
                    ) -> SurfaceState:
    """Evaluate the sliding surface for a batch of states.

    Parameters
    ----------
    theta, dtheta, theta_d, dtheta_d, ddtheta_d : ndarray, shape (nb, n)
        Joint state and reference (n joints).
    lam : ndarray, shape (n,)
        Surface slopes lambda [1/s].
    kappa : ndarray, shape (n,), optional
        Elastic weights (None: joint surface).
    w, dw : ndarray, shape (nb, n), optional
        Tip deflections [m] and their rates [m/s] (elastic surface only).
    lengths : ndarray, shape (n,), optional
        Link lengths [m] (elastic surface only).

    Examples
    --------
    >>> import numpy as np
    >>> from flexctl.controllers.sliding_surface import sliding_surface
    >>> z = np.zeros((1, 2))
    >>> st = sliding_surface(np.array([[0.1, 0.0]]), z, z, z, z, np.array([5.0, 5.0]))
    >>> st.s.tolist(), st.a_r.tolist()
    ([[0.5, 0.0]], [[0.0, 0.0]])
    """
    e = theta - theta_d
    de = dtheta - dtheta_d
    s = de + lam * e
    a_r = ddtheta_d - lam * de
    if kappa is not None:
        s = s - kappa * w / lengths
        a_r = a_r + kappa * dw / lengths
    return SurfaceState(e, de, s, a_r)


def switch(s: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """``sign(s)`` where ``phi == 0``, else the boundary layer ``sat(s / phi)``, per joint (last axis).

    Examples
    --------
    >>> import numpy as np
    >>> from flexctl.controllers.sliding_surface import switch
    >>> switch(np.array([[0.3, -0.05]]), np.array([0.0, 0.1])).tolist()
    [[1.0, -0.5]]
    """
    if phi.ndim == 1:                 # the usual per-joint cases, without array reductions
        flags = [p <= 0 for p in phi.tolist()]
        if all(flags):
            return np.sign(s)
        if not any(flags):
            return np.clip(s / phi, -1.0, 1.0)
    hard = phi <= 0
    soft = np.clip(s / np.where(hard, 1.0, phi), -1.0, 1.0)
    return np.where(hard, np.sign(s), soft)
