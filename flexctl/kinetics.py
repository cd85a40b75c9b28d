"""Exact kinetic energy of a planar chain of assumed-modes links.

Link i has its own frame, turned by ``alpha_i`` and placed at ``r_i``. A point
at ``x`` along it is at::

    p_i(x) = r_i + R(alpha_i) [x, w_i(x)],    w_i(x) = sum_j phi_ij(x) delta_ij,
    alpha_0 = theta_0,  alpha_{i+1} = alpha_i + w_i'(l_i) + theta_{i+1},
    r_0 = 0,            r_{i+1} = r_i + R(alpha_i) [l_i, w_i(l_i)].

Each frame is turned by its predecessor's exact tip slope (not its
linearisation) and placed at its deflected tip. The kinetic energy of this
field, ``T = 1/2 int rho |p'|^2 dx`` plus the hubs and the payload, is kept
exactly, so ``B(q)`` is a Gram matrix, positive definite for every ``q``.

The angles are linear in ``q`` (``alpha = A q``), so the integrals over each
link reduce to six constants of its modes: ``m``, ``S = int rho x``,
``Jo = int rho x^2``, ``V = int rho phi``, ``W = int rho x phi`` and
``M_phi = int rho phi phi^T``. With complex numbers for planar vectors
(``R(a) v = e^{ia} v``), the Jacobian of the origin of link i+1 is::

    Jr_{i+1} = Jr_i + i e^{i alpha_i} ((l_i + i w_ie) A_i + phi_e P_i),

and the bias forces are d'Alembert's ``h = sum int rho J_p^T a_p0`` with the
velocity-product acceleration ``a_p0`` of every point (no Christoffel
symbols needed). docs/model.md derives both.

This module is pure numpy and knows nothing of python-control.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .modes import LinkModes
from .params import ArmParameters

__all__ = ["ExactKinetics"]


@dataclass(frozen=True)
class _Link:
    """Constants of one link's assumed-modes field."""

    sl: slice            # its modal coordinates in q
    length: float
    m: float             # link mass
    S: float             # int rho x dx
    V: np.ndarray        # int rho phi dx, (n_i,)
    Mphi: np.ndarray     # int rho phi phi^T dx, (n_i, n_i)
    phi_e: np.ndarray    # tip values
    hub_mass: float      # mass at the link's origin (the joint's hub), 0 for link 0
    A: np.ndarray        # row of alpha = A q, (N,)
    AA: np.ndarray       # outer(A, A)
    Phi_e: np.ndarray    # phi_e placed in an (N,) row at sl
    V_row: np.ndarray    # V placed in an (N,) row at sl


class ExactKinetics:
    """B(q), h(q, q') and the kinematics of the exact assumed-modes chain.

    Parameters
    ----------
    params : ArmParameters
        The arm (any number of links).
    modes : sequence of LinkModes
        The assumed modes of each link (`flexctl.modes.arm_modes`).

    Examples
    --------
    >>> import numpy as np
    >>> from flexctl import ArmParameters
    >>> from flexctl.modes import arm_modes
    >>> from flexctl.kinetics import ExactKinetics
    >>> p = ArmParameters(n_links=3)
    >>> k = ExactKinetics(p, arm_modes(p))
    >>> q = np.zeros(k.n_q); q[3:] = 0.05
    >>> bool(np.all(np.linalg.eigvalsh(k.mass(q)) > 0))
    True
    """

    def __init__(self, params: ArmParameters, modes: tuple[LinkModes, ...]) -> None:
        n = params.n_links
        counts = [lm.n for lm in modes]
        N = n + sum(counts)
        self.n_links, self.n_q = n, N
        A = np.zeros((n, N))
        starts = np.cumsum([n] + counts)
        slices = [slice(int(starts[i]), int(starts[i + 1])) for i in range(n)]
        for i in range(n):
            A[i, :i + 1] = 1.0
            for j in range(i):
                A[i, slices[j]] = modes[j].dphi_e
        self.A, self.slices = A, slices
        links = []
        B0 = np.zeros((N, N))
        for i, (lp, lm) in enumerate(zip(params.links, modes)):
            x, wq = lm._quadrature()
            phi = lm.shape(x)
            Mphi = lm.rho * (phi * wq) @ phi.T
            sl = slices[i]
            Phi_e, V_row, W_row = np.zeros(N), np.zeros(N), np.zeros(N)
            Phi_e[sl], V_row[sl], W_row[sl] = lm.phi_e, lm.v, lm.w
            P = np.zeros((lm.n, N))
            P[:, sl] = np.eye(lm.n)
            Jo = lm.rho * lm.length**3 / 3.0
            # The constant part of B: rotor, link rotation, modal kinetic energy and the x-w' coupling.
            B0 += (lp.hub_inertia + Jo) * np.outer(A[i], A[i]) + P.T @ Mphi @ P
            B0 += np.outer(A[i], W_row) + np.outer(W_row, A[i])
            links.append(_Link(sl, lm.length, lm.rho * lm.length, 0.5 * lm.rho * lm.length**2,
                               lm.v, Mphi, lm.phi_e, lp.hub_mass if i > 0 else 0.0,
                               A[i], np.outer(A[i], A[i]), Phi_e, V_row))
        a_p = A[n - 1].copy()
        a_p[slices[n - 1]] += modes[n - 1].dphi_e            # the payload turns with the last tip
        B0 += params.Jp * np.outer(a_p, a_p)
        self.B0, self.links, self.mp = B0, tuple(links), params.mp

    def _frames(self, q: np.ndarray) -> tuple[np.ndarray, list[np.ndarray], list[complex]]:
        """Frame rotations ``e^{i alpha_i}``, the origin Jacobians ``Jr_0..Jr_n`` and tip vectors."""
        z = np.exp(1j * (self.A @ q))
        Jr = [np.zeros(self.n_q, dtype=complex)]
        tips = []
        for i, L in enumerate(self.links):
            e = L.length + 1j * (L.phi_e @ q[L.sl])
            tips.append(e)
            Jr.append(Jr[-1] + 1j * z[i] * (e * L.A + L.Phi_e))
        return z, Jr, tips

    def mass(self, q: np.ndarray) -> np.ndarray:
        """Inertia matrix ``B(q)``, shape ``(n_q, n_q)``."""
        z, Jr, tips = self._frames(q)
        B = self.B0.copy()
        for i, L in enumerate(self.links):
            d = q[L.sl]
            B += (d @ L.Mphi @ d) * L.AA
            if i > 0:
                J = Jr[i]
                B += (L.m + L.hub_mass) * np.real(np.outer(J.conj(), J))
                c = 1j * z[i] * ((L.S + 1j * (L.V @ d)) * L.A + L.V_row)
                X = np.real(np.outer(J.conj(), c))
                B += X + X.T
        J = Jr[-1]
        B += self.mp * np.real(np.outer(J.conj(), J))
        return B

    def bias(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """Velocity-product forces ``h(q, q')`` (Coriolis and centrifugal), shape ``(n_q,)``."""
        z, Jr, tips = self._frames(q)
        omega = self.A @ dq
        h = np.zeros(self.n_q)
        a0 = 0j                                    # velocity-product acceleration of r_i
        for i, L in enumerate(self.links):
            d, dd, w = q[L.sl], dq[L.sl], omega[i]
            b = z[i].conjugate() * a0              # in link i's frame
            Vd = L.V @ d
            if i > 0:
                F = (L.m + L.hub_mass) * b - w * w * (L.S + 1j * Vd) - 2.0 * w * (L.V @ dd)
                h += np.real(Jr[i].conj() * (z[i] * F))
            h += (-Vd * b.real + L.S * b.imag + 2.0 * w * (d @ L.Mphi @ dd)) * L.A
            h[L.sl] += L.V * b.imag - w * w * (L.Mphi @ d)
            a0 = a0 + z[i] * (-w * w * tips[i] - 2.0 * w * (L.phi_e @ dd))
        h += self.mp * np.real(Jr[-1].conj() * a0)
        return h

    def link_tips(self, q: np.ndarray) -> np.ndarray:
        """Planar positions of every link's tip [m], shape ``(n_links, 2)``."""
        z = np.exp(1j * (self.A @ q))
        r, out = 0j, []
        for i, L in enumerate(self.links):
            r = r + z[i] * (L.length + 1j * (L.phi_e @ q[L.sl]))
            out.append(r)
        out = np.array(out)
        return np.column_stack([out.real, out.imag])

    def tip_jacobian(self, q: np.ndarray) -> np.ndarray:
        """Jacobian of the end effector's position, shape ``(2, n_q)``."""
        J = self._frames(q)[1][-1]
        return np.vstack([J.real, J.imag])

    def tip_bias_acceleration(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """``J'(q, q') q'``: the end effector's acceleration at ``q'' = 0`` [m/s^2], shape (2,)."""
        z = np.exp(1j * (self.A @ q))
        omega = self.A @ dq
        a0 = 0j
        for i, L in enumerate(self.links):
            e = L.length + 1j * (L.phi_e @ q[L.sl])
            a0 = a0 + z[i] * (-omega[i]**2 * e - 2.0 * omega[i] * (L.phi_e @ dq[L.sl]))
        return np.array([a0.real, a0.imag])
