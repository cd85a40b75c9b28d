"""The inextensible beam's exact curvature: the quartic part of the bending energy.

An inextensible link whose centre line has the slope angle ``psi`` with
``sin psi = w'`` has the curvature ``kappa = psi' = w'' / sqrt(1 - w'^2)``, so
its bending energy is::

    1/2 EI int kappa^2 dx = 1/2 EI int w''^2 dx + 1/2 EI int w''^2 w'^2 dx + O(w^6).

The first term is the modal stiffness ``K`` of every model. With
``ArmParameters(curvature=True)`` (exact model only) the plant also keeps the
second::

    V4 = 1/2 sum_i EI_i int_0^{l_i} w_i''^2 w_i'^2 dx,

summed by a Gauss rule of `flexctl.modes.gauss_points` points per link
(the integrand is a product of four mode-shape factors). With ``a1 = d1 delta_i``
and ``a2 = d2 delta_i`` the slope and the curvature at the points (``d1``, ``d2``
the shapes' first and second derivatives there) and ``c = EI_i * weights``::

    V4 = 1/2 sum_g c_g a1_g^2 a2_g^2,
    dV4/d delta_i = d1^T (c a1 a2^2) + d2^T (c a1^2 a2).

Beside the foreshortened kinetic energy (`flexctl.kinetics`) this is what
brings the model within 0.2 % of a geometrically exact beam on a 15 % move
(docs/model_reference.md). The force hardens the links (``V4 >= 0``); it
vanishes to third order at rest, so frequencies and linearizations about
an undeflected arm are unchanged.

This module is pure numpy. Its C twin is in ``fmu/arm_model.c``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .modes import LinkModes, gauss_points
from .params import ArmParameters

__all__ = ["CurvatureEnergy"]


@dataclass(frozen=True)
class CurvatureLink:
    """One link's quadrature of the curvature energy."""

    sl: slice            # its modal coordinates in q
    d1: np.ndarray       # (g, n_i) phi_i' at the points
    d2: np.ndarray       # (g, n_i) phi_i'' at the points
    c: np.ndarray        # (g,) EI_i * weights


class CurvatureEnergy:
    """``V4 = 1/2 sum_i EI_i int w_i''^2 w_i'^2``, its force and the force's derivative.

    Parameters
    ----------
    params : ArmParameters
        The arm (its ``EI`` and mode counts).
    modes : sequence of LinkModes
        The assumed modes of each link (`flexctl.modes.arm_modes`).

    Examples
    --------
    >>> import numpy as np
    >>> from flexctl import ArmParameters
    >>> from flexctl.modes import arm_modes
    >>> from flexctl.bending import CurvatureEnergy
    >>> p = ArmParameters(model="exact")
    >>> v4 = CurvatureEnergy(p, arm_modes(p))
    >>> q = np.zeros(6); q[2] = 0.05
    >>> bool(v4.energy(q) > 0), v4.force(q)[:2].tolist()
    (True, [0.0, 0.0])
    """

    def __init__(self, params: ArmParameters, modes: tuple[LinkModes, ...]) -> None:
        counts = [lm.n for lm in modes]
        n = params.n_links
        self.n_q = n + sum(counts)
        points = gauss_points(max(counts))
        starts = np.cumsum([n] + counts)
        links = []
        for i, (lp, lm) in enumerate(zip(params.links, modes)):
            x, w = lm.gauss(points)
            links.append(CurvatureLink(slice(int(starts[i]), int(starts[i + 1])),
                                       lm.derivative(x, 1).T, lm.derivative(x, 2).T, lp.EI * w))
        #: Per-link tables, link 0 first.
        self.links = tuple(links)

    @staticmethod
    def _batch(q: np.ndarray) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        return q[None] if q.ndim == 1 else q

    def energy(self, q: np.ndarray) -> float | np.ndarray:
        """``V4(q)`` [J]: a float for one state, (nb,) for a batch (nb, n_q)."""
        qb = self._batch(q)
        V = np.zeros(qb.shape[0])
        for k in self.links:
            d = qb[:, k.sl]
            V += 0.5 * ((d @ k.d1.T) ** 2 * (d @ k.d2.T) ** 2) @ k.c
        return float(V[0]) if np.ndim(q) == 1 else V

    def force(self, q: np.ndarray) -> np.ndarray:
        """``dV4/dq`` (zero on the joint angles), shape (n_q,) or, for a batch, (nb, n_q)."""
        qb = self._batch(q)
        f = np.zeros_like(qb)
        for k in self.links:
            d = qb[:, k.sl]
            a1, a2 = d @ k.d1.T, d @ k.d2.T
            ca = k.c * a1 * a2
            f[:, k.sl] = (ca * a2) @ k.d1 + (ca * a1) @ k.d2
        return f[0] if np.ndim(q) == 1 else f

    def force_tangent(self, q: np.ndarray, tq: np.ndarray) -> np.ndarray:
        """The derivative of `force` at `q` along `tq` (the Hessian of V4 times `tq`), shape of `q`."""
        qb, tb = self._batch(q), self._batch(tq)
        f = np.zeros_like(qb)
        for k in self.links:
            d, td = qb[:, k.sl], tb[:, k.sl]
            a1, a2 = d @ k.d1.T, d @ k.d2.T
            t1, t2 = td @ k.d1.T, td @ k.d2.T
            f[:, k.sl] = ((k.c * (a2 * a2 * t1 + 2.0 * a1 * a2 * t2)) @ k.d1
                          + (k.c * (2.0 * a1 * a2 * t1 + a1 * a1 * t2)) @ k.d2)
        return f[0] if np.ndim(q) == 1 else f

    def stiffness(self, q: np.ndarray) -> np.ndarray:
        """The Hessian of V4 at one state `q`, shape (n_q, n_q) (zero at rest)."""
        q = np.asarray(q, dtype=float)
        H = np.zeros((self.n_q, self.n_q))
        for k in self.links:
            d = q[k.sl]
            a1, a2 = k.d1 @ d, k.d2 @ d
            H[k.sl, k.sl] = ((k.d1.T * (k.c * a2 * a2)) @ k.d1 + (k.d2.T * (k.c * a1 * a1)) @ k.d2
                             + 2.0 * (k.d1.T * (k.c * a1 * a2)) @ k.d2 + 2.0 * (k.d2.T * (k.c * a1 * a2)) @ k.d1)
        return H
