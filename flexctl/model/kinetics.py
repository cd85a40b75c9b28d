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

With ``params.foreshortening`` every point of link i also moves inward along
the link by the inextensible beam's shortening::

    p_i(x) = r_i + e^{i alpha_i} (x - s_i(x) + i w_i(x)),  s_i(x) = 1/2 delta_i^T H_i(x) delta_i,
    H_i(x) = int_0^x phi_i' phi_i'^T,    r_{i+1} = r_i + e^{i alpha_i} (l_i - s_i(l_i) + i w_i(l_i)).

Its kinetic energy is kept exactly too, by Gauss quadrature over each link
(`_Shortening`, `flexctl.modes.gauss_points` points): the integrand is quartic in delta, so B is summed as the
Gram matrix of the Jacobians of the quadrature points, and h as d'Alembert's
sum over them with the axial velocity-product acceleration
``-delta'^T H(x) delta'``. The elastic energy stays the bending energy; the
geometric stiffening comes out of this kinetic energy.

This module is pure numpy and knows nothing of python-control.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .modes import LinkModes, gauss_points
from .params import ArmParameters

__all__ = ["ExactKinetics", "ShorteningMoments"]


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


@dataclass(frozen=True)
class _Shortening:
    """Quadrature of one link for the foreshortened field: points, weights and ``H(x)`` there."""

    x: np.ndarray        # (g,) points on [0, l]
    rw: np.ndarray       # (g,) rho * weights
    phi: np.ndarray      # (g, n_i) shapes at the points
    H: np.ndarray        # (g, n_i, n_i) int_0^x phi' phi'^T
    He: np.ndarray       # (n_i, n_i) H(l)
    H_rows: np.ndarray   # (n_i, g n_i) H as one matrix: delta @ H_rows is every H(x_g) delta at once

    @classmethod
    def of(cls, lm: LinkModes, points: int) -> "_Shortening":
        x, w = lm.gauss(points)
        Hx = _slope_grams(lm, x, points)
        return cls(x, lm.rho * w, lm.shape(x).T, Hx, _slope_grams(lm, [lm.length], points)[0],
                   Hx.transpose(2, 0, 1).reshape(lm.n, -1))


@dataclass(frozen=True)
class ShorteningMoments:
    """The constants of the foreshortened field (`ExactKinetics.shortening_moments`).

    ``hub_masses`` (n,) and ``rotors`` (n_q, n_q), the constant part of B from
    the rotors and the payload inertia; then, per link i, the sums over the
    points of its quadrature rule of ``rho w`` times: 1, x, x^2 (``m0``,
    ``m1``, ``m2``, each (n,)); phi and x phi (``V``, ``W``, each (n_delta,),
    the links one after the other); and the tables ``He = H(l)``,
    ``M = phi phi^T``, ``H``, ``xH`` (n_i, n_i), ``phiH = phi (x) H``
    (n_i, n_i, n_i) and ``HH = H (x) H`` (n_i, n_i, n_i, n_i).
    """

    hub_masses: np.ndarray
    rotors: np.ndarray
    m0: np.ndarray
    m1: np.ndarray
    m2: np.ndarray
    V: np.ndarray
    W: np.ndarray
    He: tuple[np.ndarray, ...]
    M: tuple[np.ndarray, ...]
    H: tuple[np.ndarray, ...]
    xH: tuple[np.ndarray, ...]
    phiH: tuple[np.ndarray, ...]
    HH: tuple[np.ndarray, ...]


def _slope_grams(lm: LinkModes, x: np.ndarray, points: int) -> np.ndarray:
    """``H(x) = int_0^x phi' phi'^T`` at every `x` (len(x), n, n), each by a `points`-point Gauss rule on [0, x]."""
    nodes, weights = np.polynomial.legendre.leggauss(points)
    out = []
    for upper in np.asarray(x, dtype=float):
        d = lm.derivative(0.5 * upper * (nodes + 1.0), 1)
        out.append(0.5 * upper * (d * weights) @ d.T)
    return np.array(out)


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

    With foreshortening, a bent link's tip comes inward (x < l in its hub's frame):

    >>> p = ArmParameters(n_links=1, model="exact", foreshortening=True)
    >>> k = ExactKinetics(p, arm_modes(p))
    >>> k.params.foreshortening, bool(k.link_tips(np.r_[0.0, 0.05, 0.0])[0, 0] < p.l1)
    (True, True)
    """

    def __init__(self, params: ArmParameters, modes: tuple[LinkModes, ...]) -> None:
        n = params.n_links
        counts = [lm.n for lm in modes]
        N = n + sum(counts)
        self.n_links, self.n_q = n, N
        #: The arm; ``params.foreshortening`` tells whether the field is foreshortened.
        self.params = params
        self.foreshortening = params.foreshortening
        self._modes = tuple(modes)
        self._geometry_cache: tuple | None = None     # (q bytes, geometry) of the last foreshortened state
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
        B_rotors = np.zeros((N, N))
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
            B_rotors += lp.hub_inertia * np.outer(A[i], A[i])
            B0 += np.outer(A[i], W_row) + np.outer(W_row, A[i])
            links.append(_Link(sl, lm.length, lm.rho * lm.length, 0.5 * lm.rho * lm.length**2,
                               lm.v, Mphi, lm.phi_e, lp.hub_mass if i > 0 else 0.0,
                               A[i], np.outer(A[i], A[i]), Phi_e, V_row))
        a_p = A[n - 1].copy()
        a_p[slices[n - 1]] += modes[n - 1].dphi_e            # the payload turns with the last tip
        B0 += params.Jp * np.outer(a_p, a_p)
        B_rotors += params.Jp * np.outer(a_p, a_p)
        self.B0, self.links, self.mp = B0, tuple(links), params.mp
        self._stack_links()
        if self.foreshortening:
            #: Rotors and payload inertia (the constant part of B of the foreshortened model).
            self._B_rotors = B_rotors
            points = gauss_points(max(counts))
            self._short = tuple(_Shortening.of(lm, points) for lm in modes)
            #: Point masses at the origins r_0..r_n of the foreshortened chain: the hubs, the payload last.
            self._point_masses = np.array([0.0] + [k.hub_mass for k in self.links[1:]] + [self.mp])
            self._sqrt_point_masses = np.sqrt(self._point_masses)[:, None]
            self._sqrt_rw = tuple(np.sqrt(sh.rw)[:, None] for sh in self._short)

    def _stack_links(self) -> None:
        """The links' constants stacked (row i: link i), so that every method is a few array products
        for one state or a batch alike."""
        L, N = self.links, self.n_q
        self._lengths = np.array([k.length for k in L])
        self._S = np.array([k.S for k in L])
        self._Phi_E = np.array([k.Phi_e for k in L])                # (n, N)
        self._V = np.array([k.V_row for k in L])                    # (n, N)
        self._select = np.zeros((self.n_links, N))                  # 1 on link i's coordinates
        self._M = np.zeros((N, N))                                  # block-diagonal int rho phi phi^T
        for i, k in enumerate(L):
            self._select[i, k.sl] = 1.0
            self._M[k.sl, k.sl] = k.Mphi
        #: Mass moving with the origin of link i (its hub and link i, for i > 0) and the payload (last).
        self._masses = np.array([0.0] + [k.m + k.hub_mass for k in L[1:]] + [self.mp])
        self._AA = np.array([k.AA for k in L]).reshape(self.n_links, N * N)
        self._rows = np.vstack([self.A, self._Phi_E, self._V]).T    # q @ _rows: alpha, w_e, V.delta

    @staticmethod
    def _batch(q: np.ndarray) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        return q[None] if q.ndim == 1 else q

    def _projections(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``alpha = A q``, the tip deflections ``w_ie`` and ``V_i . delta_i``, each (nb, n)."""
        n = self.n_links
        p = q @ self._rows
        return p[:, :n], p[:, n:2 * n], p[:, 2 * n:]

    def _frames(self, alpha: np.ndarray, w_e: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """For a batch: rotations ``e^{i alpha_i}`` and tips ``l_i + i w_ie`` (nb, n), and the
        origin Jacobians ``Jr_0..Jr_n`` (nb, n + 1, N)."""
        z = np.exp(1j * alpha)
        tips = self._lengths + 1j * w_e
        Jr = np.zeros((alpha.shape[0], self.n_links + 1, self.n_q), dtype=complex)
        np.cumsum(1j * z[..., None] * (tips[..., None] * self.A + self._Phi_E), axis=1, out=Jr[:, 1:])
        return z, tips, Jr

    def mass(self, q: np.ndarray) -> np.ndarray:
        """Inertia matrix ``B(q)``, shape ``(n_q, n_q)``; for a batch q (nb, n_q), (nb, n_q, n_q)."""
        qb = self._batch(q)
        if self.foreshortening:
            B = self._short_mass(qb)
            return B[0] if np.ndim(q) == 1 else B
        alpha, w_e, Vd = self._projections(qb)
        z, tips, Jr = self._frames(alpha, w_e)
        Mq = qb @ self._M
        B = self.B0 + (((qb * Mq) @ self._select.T) @ self._AA).reshape(-1, self.n_q, self.n_q)
        JrH = Jr.conj().transpose(0, 2, 1)
        B += np.real(JrH @ (self._masses[:, None] * Jr))
        c = 1j * z[..., None] * ((self._S + 1j * Vd)[..., None] * self.A + self._V)
        X = np.real(JrH[:, :, :-1] @ c)         # Jr_0 = 0: link 0 adds nothing
        B += X + X.transpose(0, 2, 1)
        return B[0] if np.ndim(q) == 1 else B

    def bias(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """Velocity-product forces ``h(q, q')`` (Coriolis and centrifugal), shape (n_q,) or, for a batch, (nb, n_q)."""
        qb, dqb = self._batch(q), self._batch(dq)
        if self.foreshortening:
            h = self._short_bias(qb, dqb)
            return h[0] if np.ndim(q) == 1 else h
        alpha, w_e, Vd = self._projections(qb)
        omega, dw_e, dVd = self._projections(dqb)
        z, tips, Jr = self._frames(alpha, w_e)
        n = self.n_links
        w2 = omega * omega
        # Velocity-product acceleration of each origin r_0..r_n, and of r_i in link i's frame.
        a0 = np.zeros((qb.shape[0], n + 1), dtype=complex)
        np.cumsum(z * (-w2 * tips - 2.0 * omega * dw_e), axis=1, out=a0[:, 1:])
        b = z.conjugate() * a0[:, :n]
        # Force on the mass moving with each origin, then h = Re(sum_i conj(Jr_i) F_i).
        F = np.empty((qb.shape[0], n + 1), dtype=complex)
        F[:, :n] = z * (self._masses[:n] * b - w2 * (self._S + 1j * Vd) - 2.0 * omega * dVd)
        F[:, n] = self.mp * a0[:, n]
        h = np.real((F.conj()[:, None, :] @ Jr)[:, 0])
        Mq = qb @ self._M
        h += (-Vd * b.real + self._S * b.imag + 2.0 * omega * ((Mq * dqb) @ self._select.T)) @ self.A
        h += b.imag @ self._V - (w2 @ self._select) * Mq
        return h[0] if np.ndim(q) == 1 else h

    def link_tips(self, q: np.ndarray) -> np.ndarray:
        """Planar positions of every link's tip [m], shape ``(n_links, 2)``; for a batch, (nb, n_links, 2)."""
        qb = self._batch(q)
        if self.foreshortening:
            r = np.cumsum(self._short_frames(qb)[1], axis=1)
        else:
            alpha, w_e, _ = self._projections(qb)
            r = np.cumsum(np.exp(1j * alpha) * (self._lengths + 1j * w_e), axis=1)
        out = np.stack([r.real, r.imag], axis=-1)
        return out[0] if np.ndim(q) == 1 else out

    def tip_jacobian(self, q: np.ndarray) -> np.ndarray:
        """Jacobian of the end effector's position, shape ``(2, n_q)``; for a batch, (nb, 2, n_q)."""
        qb = self._batch(q)
        if self.foreshortening:
            J = self._short_frames(qb)[2][:, -1]
        else:
            J = self._frames(*self._projections(qb)[:2])[2][:, -1]
        out = np.stack([J.real, J.imag], axis=1)
        return out[0] if np.ndim(q) == 1 else out

    def tip_bias_acceleration(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """``J'(q, q') q'``: the end effector's acceleration at ``q'' = 0`` [m/s^2], shape (2,) (a batch: (nb, 2))."""
        qb, dqb = self._batch(q), self._batch(dq)
        if self.foreshortening:
            z, _, _, tips, Hde = self._short_frames(qb)
            a = self._short_rates(dqb, z, tips, Hde).sum(axis=1)
        else:
            alpha, w_e, _ = self._projections(qb)
            omega, dw_e, _ = self._projections(dqb)
            tips = self._lengths + 1j * w_e
            a = (np.exp(1j * alpha) * (-omega**2 * tips - 2.0 * omega * dw_e)).sum(axis=1)
        out = np.stack([a.real, a.imag], axis=-1)
        return out[0] if np.ndim(q) == 1 else out

    def centre_lines(self, q: np.ndarray, n_points: int = 30) -> tuple[np.ndarray, ...]:
        """Points (n_points, 2) [m] along every link's deflected centre line at one state `q`, link 0 first.

        The field of the model: ``r_i + e^{i alpha_i} (x - s_i(x) + i w_i(x))``
        at evenly spaced ``x`` (``s_i = 0`` without foreshortening), so the
        last point of link i is `link_tips` ``[i]``.

        Examples
        --------
        >>> import numpy as np
        >>> from flexctl import ArmParameters
        >>> from flexctl.modes import arm_modes
        >>> p = ArmParameters()
        >>> k = ExactKinetics(p, arm_modes(p))
        >>> q = np.r_[0.2, 0.4, 0.05, 0.0, -0.03, 0.0]
        >>> bool(np.allclose(k.centre_lines(q)[1][-1], k.link_tips(q)[1], rtol=0, atol=1e-14))
        True
        """
        q = np.asarray(q, dtype=float)
        z = np.exp(1j * (self.A @ q))
        points = gauss_points(max(lm.n for lm in self._modes))
        tips = self.link_tips(q)
        r, out = 0j, []
        for i, (k, lm) in enumerate(zip(self.links, self._modes)):
            x = np.linspace(0.0, lm.length, n_points)
            d = q[k.sl]
            u = x + 1j * (d @ lm.shape(x))
            if self.foreshortening:
                u -= 0.5 * np.einsum("j,gjk,k->g", d, _slope_grams(lm, x, points), d)
            pts = r + z[i] * u
            out.append(np.column_stack([pts.real, pts.imag]))
            r = tips[i, 0] + 1j * tips[i, 1]
        return tuple(out)

    # -- the foreshortened field -------------------------------------------------------
    def shortening_moments(self) -> ShorteningMoments:
        """The moments of each link's quadrature rule of the foreshortened field (its C twin's data).

        Raises
        ------
        ValueError
            If ``params.foreshortening`` is off (there is no such field).

        Examples
        --------
        >>> from flexctl import ArmParameters
        >>> from flexctl.modes import arm_modes
        >>> from flexctl.kinetics import ExactKinetics
        >>> p = ArmParameters(model="exact", foreshortening=True)
        >>> m = ExactKinetics(p, arm_modes(p)).shortening_moments()
        >>> round(float(m.m0[0]), 12) == round(p.rho1 * p.l1, 12), m.HH[1].shape
        (True, (2, 2, 2, 2))
        """
        if not self.foreshortening:
            raise ValueError(f"ExactKinetics: params.foreshortening is {self.foreshortening!r}: "
                             "no foreshortened field")
        m0, m1, m2, V, W = [], [], [], [], []
        He, M, H, xH, phiH, HH = [], [], [], [], [], []
        for sh in self._short:
            rw, x = sh.rw, sh.x
            m0.append(rw.sum())
            m1.append(rw @ x)
            m2.append(rw @ x**2)
            V.append(rw @ sh.phi)
            W.append((rw * x) @ sh.phi)
            He.append(sh.He)
            M.append(np.einsum("g,ga,gb->ab", rw, sh.phi, sh.phi))
            H.append(np.einsum("g,gab->ab", rw, sh.H))
            xH.append(np.einsum("g,gab->ab", rw * x, sh.H))
            phiH.append(np.einsum("g,ga,gbc->abc", rw, sh.phi, sh.H))
            HH.append(np.einsum("g,gab,gce->abce", rw, sh.H, sh.H))
        return ShorteningMoments(np.array([k.hub_mass for k in self.links]), self._B_rotors.copy(),
                                 np.array(m0), np.array(m1), np.array(m2), np.concatenate(V), np.concatenate(W),
                                 tuple(He), tuple(M), tuple(H), tuple(xH), tuple(phiH), tuple(HH))

    def _short_frames(self, qb: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, tuple]:
        """Foreshortened chain, for a batch: rotations ``e^{i alpha_i}`` (nb, n), the tip vectors
        ``e^{i alpha_i} t_i`` (nb, n), the origin Jacobians ``Jr_0..Jr_n`` (nb, n + 1, N), the tips
        ``t_i = l_i - s_ie + i w_ie`` in their links' frames (nb, n) and each link's ``H(l) delta``."""
        nb, n = qb.shape[0], self.n_links
        z = np.exp(1j * (qb @ self.A.T))
        tips = np.empty((nb, n), dtype=complex)
        Jr = np.zeros((nb, n + 1, self.n_q), dtype=complex)
        Hde = []
        for i, (k, sh) in enumerate(zip(self.links, self._short)):
            d = qb[:, k.sl]
            Hd = d @ sh.He
            tip = k.length - 0.5 * np.einsum("bj,bj->b", d, Hd) + 1j * (d @ k.phi_e)
            tips[:, i] = tip
            step = 1j * tip[:, None] * k.A
            step[:, k.sl] += 1j * k.phi_e - Hd
            Jr[:, i + 1] = Jr[:, i] + z[:, i, None] * step
            Hde.append(Hd)
        return z, z * tips, Jr, tips, tuple(Hde)

    def _short_rates(self, dqb: np.ndarray, z: np.ndarray, tips: np.ndarray, Hde: tuple) -> np.ndarray:
        """The increments of the origins' velocity-product acceleration along the chain,
        ``e^{i alpha_i} (-omega^2 t_i + 2 i omega t_i' + t_i''^0)`` (nb, n), from `_short_frames`' parts."""
        omega = dqb @ self.A.T
        rates = np.empty_like(tips)
        for i, (k, sh) in enumerate(zip(self.links, self._short)):
            dd, w = dqb[:, k.sl], omega[:, i]
            tip_dot = -np.einsum("bj,bj->b", Hde[i], dd) + 1j * (dd @ k.phi_e)
            tip_dd0 = -np.einsum("bj,bj->b", dd @ sh.He, dd)
            rates[:, i] = -w * w * tips[:, i] + 2j * w * tip_dot + tip_dd0
        return z * rates

    def _short_points(self, i: int, qb: np.ndarray, z: np.ndarray, Jr: np.ndarray
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Link i's quadrature points: their Jacobians (nb, g, N), ``u = x - s + i w`` (nb, g) and
        ``H(x) delta`` (nb, g, n_i)."""
        k, sh = self.links[i], self._short[i]
        d = qb[:, k.sl]
        Hd = (d @ sh.H_rows).reshape(d.shape[0], -1, d.shape[1])   # (nb, g, n_i): H(x_g) delta
        u = sh.x - 0.5 * (Hd @ d[:, :, None])[..., 0] + 1j * (d @ sh.phi.T)
        zi = z[:, i, None, None]
        Jp = Jr[:, i, None, :] + (zi * 1j * u[..., None]) * k.A
        Jp[..., k.sl] += zi * (1j * sh.phi - Hd)
        return Jp, u, Hd

    def _short_geometry(self, qb: np.ndarray) -> tuple:
        """``(z, Jr, points, tips, Hde)`` of `_short_frames` and `_short_points` (every link) at `qb`.

        The last state's are kept: the forward dynamics evaluate B and h at
        the same q, and this geometry is most of the cost of both.
        """
        key = qb.tobytes()
        cached = self._geometry_cache
        if cached is not None and cached[0] == key:
            return cached[1]
        z, _, Jr, tips, Hde = self._short_frames(qb)
        out = (z, Jr, tuple(self._short_points(i, qb, z, Jr) for i in range(self.n_links)), tips, Hde)
        self._geometry_cache = (key, out)
        return out

    def _short_mass(self, qb: np.ndarray) -> np.ndarray:
        """B of the foreshortened field: rotors plus the Gram matrix of every point's Jacobian."""
        _, Jr, points, _, _ = self._short_geometry(qb)
        rows = [self._sqrt_point_masses * Jr]
        for root_w, (Jp, _, _) in zip(self._sqrt_rw, points):
            rows.append(root_w * Jp)
        G = np.concatenate(rows, axis=1)
        return self._B_rotors + np.real(G.conj().transpose(0, 2, 1) @ G)

    def _short_bias(self, qb: np.ndarray, dqb: np.ndarray) -> np.ndarray:
        """h of the foreshortened field by d'Alembert: ``sum m Re(conj(J_p)^T a_p^0)`` over the hubs,
        the payload and the quadrature points, ``a_p^0`` their velocity-product accelerations."""
        z, Jr, points, tips, Hde = self._short_geometry(qb)
        da = self._short_rates(dqb, z, tips, Hde)
        nb, n = qb.shape[0], self.n_links
        a0 = np.zeros((nb, n + 1), dtype=complex)
        np.cumsum(da, axis=1, out=a0[:, 1:])
        h = np.real(((self._point_masses * a0)[:, None, :] @ Jr.conj())[:, 0])
        omega = dqb @ self.A.T
        for i, (k, sh) in enumerate(zip(self.links, self._short)):
            Jp, u, Hd = points[i]
            dd, w = dqb[:, k.sl], omega[:, i, None]
            u_dot = -(Hd @ dd[:, :, None])[..., 0] + 1j * (dd @ sh.phi.T)
            u_dd0 = -((dd @ sh.H_rows).reshape(Hd.shape) @ dd[:, :, None])[..., 0]
            ap = a0[:, i, None] + z[:, i, None] * (-w * w * u + 2j * w * u_dot + u_dd0)
            h += np.real(((sh.rw * ap)[:, None, :] @ Jp.conj())[:, 0])
        return h
