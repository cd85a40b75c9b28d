"""Numeric model of a planar arm of flexible links.

Generalized coordinates ``q = [theta_0..theta_{n-1}, delta_0(1..n_0), ..., delta_{n-1}(1..n_{n-1})]``
with ``n_i`` clamped-mass modes on link i. The equations of motion are::

    B(q) q'' + h(q, q') + D q' + K q + f(theta') = Q (tau + d),

with ``Q = [I_n; 0]``. Two kinetic energies are available
(``ArmParameters.model``):

- ``"exact"``: the assumed-modes field's kinetic energy kept exactly, for any
  number of links (`flexctl.kinetics`). ``B`` is a Gram matrix, positive
  definite for every ``q``.
- ``"first_order"``: the paper's two-link closed form (De Luca & Siciliano
  1991), first order in the deflections. Every entry of it is a constant, a
  constant times cos(theta2), or sin(theta2) times a term linear in delta, so::

    B(q) = A0 + cos(theta2) A1 + sin(theta2) sum_k delta_k G_k

with constant matrices computed once from the mode data. ``h`` follows from
``B`` through the Christoffel symbols, ``h = B' q' - 1/2 d(q'^T B q')/dq``.

The elastic force is ``K q``, the modal bending stiffness; with
``ArmParameters(curvature=True)`` (exact model) it also has the gradient of
the exact curvature's quartic energy (`flexctl.bending`), so the elastic
force is ``K q + dV4/dq``.
Every method of the dynamics takes one state ``q`` (n_q,) or a batch (nb, n_q)
and answers in kind: the plant block evaluates one state, the laws and
`flexctl.loops.simulate_batch`'s numpy backend a batch (there is no batched
copy of the arm). The same class holds the one Schur decoupling of the joints
(`FlexibleArm.reduced_dynamics`), the one validity rule (`FlexibleArm.failure`,
codes `FAILURES`) and, through `flexctl.model.kinematics.ArmKinematics`, the
one tip kinematics; ``fmu/arm_model.c`` is the C twin of all of them.
This module is pure numpy: it knows nothing of python-control.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
from scipy.linalg import lapack

from .bending import CurvatureEnergy
from .kinematics import ArmKinematics
from .kinetics import ExactKinetics
from .modes import arm_modes
from .params import ArmParameters
from .validity import FAILURES, MAX_TIP_DEFLECTION_RATIO, ArmValidity, ModelValidityError

__all__ = ["FlexibleArm", "ModelValidityError", "Energy", "FAILURES", "MAX_TIP_DEFLECTION_RATIO", "arm_params", "arm_of"]


@dataclass(frozen=True)
class Energy:
    """Kinetic and elastic energy of the arm [J]."""

    kinetic: float
    elastic: float

    @property
    def total(self) -> float:
        """Kinetic plus elastic energy [J]."""
        return self.kinetic + self.elastic


class FlexibleArm(ArmKinematics, ArmValidity):
    """Dynamics and kinematics of a planar arm of flexible links.

    Parameters
    ----------
    params : ArmParameters, optional
        Physical parameters; the De Luca & Siciliano arm by default.

    Examples
    --------
    >>> import numpy as np
    >>> from flexctl import FlexibleArm
    >>> arm = FlexibleArm()
    >>> arm.n_q
    6
    >>> np.round(np.diag(arm.mass_matrix(np.zeros(6))), 5)
    array([0.61717, 0.13383, 0.11832, 0.08192, 0.1    , 0.1    ])
    >>> ddq = arm.forward_dynamics(np.zeros(6), np.zeros(6), [0.1, 0.0])
    >>> bool(ddq[0] > 0)
    True
    """

    def __init__(self, params: ArmParameters | None = None) -> None:
        if params is None:
            params = ArmParameters()
        if not isinstance(params, ArmParameters):
            raise ValueError(f"FlexibleArm: params must be ArmParameters, got {type(params).__name__}")
        self.params = params
        self.link_modes = arm_modes(params)
        nl = params.n_links
        counts = params.modes_per_link
        self.n_links = nl
        self.modes_per_link = counts
        self.n_modes = params.n_modes
        self.n_delta = sum(counts)
        self.n_q = nl + self.n_delta
        starts = np.cumsum((nl,) + counts)
        #: Modal coordinates of each link in q.
        self.link_slices = tuple(slice(int(starts[i]), int(starts[i + 1])) for i in range(nl))
        self.model = params.model
        self.K = self._stiffness()
        self.D = self._damping()
        self._Kd, self._Dd = np.diag(self.K).copy(), np.diag(self.D).copy()
        self._viscous = np.array([link.viscous for link in params.links])
        self._coulomb = np.array([link.coulomb for link in params.links])
        self._has_friction = bool(np.any(self._viscous) or np.any(self._coulomb))
        self._tip_phi = np.zeros((nl, self.n_q))
        self._tip_dphi = np.zeros((nl, self.n_q))
        for i, (sl, lm) in enumerate(zip(self.link_slices, self.link_modes)):
            self._tip_phi[i, sl], self._tip_dphi[i, sl] = lm.phi_e, lm.dphi_e
        self._lengths = np.array([link.length for link in params.links])
        #: Link lengths [m], shape (n_links,).
        self.lengths = self._lengths
        self._w_max = MAX_TIP_DEFLECTION_RATIO * self._lengths
        if nl == 2:
            self.link1, self.link2 = self.link_modes
            self.i1, self.i2 = self.link_slices
            self._modal_constants()
        if self.model == "first_order":
            self.A0, self.A1, self.G = self._inertia_structure()
            self._G_flat = self.G.reshape(self.n_delta, -1)
            self._AG_rows = np.vstack([self.A1, self.G.reshape(self.n_delta * self.n_q, self.n_q)])
        else:
            self.kinetics = ExactKinetics(params, self.link_modes)
            self._mass = self.kinetics.mass
            self._bias = self.kinetics.bias
        #: The curvature energy V4 (`flexctl.bending.CurvatureEnergy`), None unless ``params.curvature``.
        self.curvature = CurvatureEnergy(params, self.link_modes) if params.curvature else None

    # ------------------------------------------------------------------ setup
    def _modal_constants(self) -> None:
        p, L1, L2 = self.params, self.link1, self.link2
        self.phi1, self.dphi1 = L1.phi_e, L1.dphi_e
        self.phi2, self.dphi2 = L2.phi_e, L2.dphi_e
        self.v1, self.w1 = L1.v, L1.w
        self.v2, self.w2 = L2.v, L2.w
        m2 = p.m2
        self.Jo1 = p.rho1 * p.l1**3 / 3.0
        self.Jo2 = p.rho2 * p.l2**3 / 3.0
        self.md = m2 * p.l2 / 2.0 + p.mp * p.l2                 # first moment of link 2 + payload
        self.Jt = p.Jh2 + self.Jo2 + p.Jp + p.mp * p.l2**2      # inertia beyond joint 2
        self.Mt = p.mh2 + m2 + p.mp                             # mass beyond joint 2
        self.a2 = self.v2 + p.mp * self.phi2
        self.g2 = self.w2 + p.Jp * self.dphi2 + p.mp * p.l2 * self.phi2

    def _inertia_structure(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Constant matrices of ``B = A0 + c2 A1 + s2 sum_k delta_k G_k`` (§1.4 of the notes)."""
        p, N = self.params, self.n_q
        n1, n2 = self.modes_per_link
        i1, i2 = self.i1, self.i2
        phi1, dphi1, a2, g2, md, Jt, Mt = self.phi1, self.dphi1, self.a2, self.g2, self.md, self.Jt, self.Mt
        l1 = p.l1
        A0, A1 = np.zeros((N, N)), np.zeros((N, N))
        A0[0, 0] = p.Jh1 + self.Jo1 + p.Jh2 + self.Jo2 + p.Jp + Mt * l1**2 + p.mp * p.l2**2
        A0[0, 1] = Jt
        A0[0, i1] = self.w1 + Jt * dphi1 + Mt * l1 * phi1
        A0[0, i2] = g2
        A0[1, 1] = Jt
        A0[1, i1] = Jt * dphi1
        A0[1, i2] = g2
        A0[i1, i1] = p.m1 * np.eye(n1)
        A0[i1, i2] = np.outer(dphi1, g2)
        A0[i2, i2] = p.m2 * np.eye(n2)
        A1[0, 0] = 2 * md * l1
        A1[0, 1] = md * l1
        A1[0, i1] = md * (phi1 + l1 * dphi1)
        A1[0, i2] = a2 * l1
        A1[1, i1] = md * phi1
        A1[i1, i1] = md * (np.outer(phi1, dphi1) + np.outer(dphi1, phi1))
        A1[i1, i2] = np.outer(phi1, a2)
        # G[k]: coefficient of s2 * delta_k. First link-1 deflections, then link-2.
        G = np.zeros((n1 + n2, N, N))
        t1 = phi1 - l1 * dphi1          # d t1 / d delta_1k
        sym = np.outer(phi1, dphi1) + np.outer(dphi1, phi1)
        for k in range(n1):
            Gk = G[k]                   # delta_1k
            Gk[0, 0] = 2 * md * t1[k]
            Gk[0, 1] = md * t1[k]
            Gk[0, i1] = -md * (phi1 * dphi1[k] - phi1[k] * dphi1)
            Gk[0, i2] = a2 * t1[k]
            Gk[1, i1] = -md * phi1 * dphi1[k]
            Gk[i1, i2] = -np.outer(phi1, a2) * dphi1[k]
        for k in range(n2):
            Gk = G[n1 + k]              # delta_2k
            Gk[0, 0] = -2 * l1 * a2[k]
            Gk[0, 1] = -l1 * a2[k]
            Gk[0, i1] = -(phi1 + l1 * dphi1) * a2[k]
            Gk[1, i1] = -phi1 * a2[k]
            Gk[i1, i1] = -sym * a2[k]
        symmetrize = lambda M: np.triu(M) + np.triu(M, 1).T  # noqa: E731
        return symmetrize(A0), symmetrize(A1), np.array([symmetrize(g) for g in G])

    def _stiffness(self) -> np.ndarray:
        k = [link.mass * lm.omega**2 for link, lm in zip(self.params.links, self.link_modes)]
        return np.diag(np.concatenate([np.zeros(self.n_links)] + k))

    def _damping(self) -> np.ndarray:
        d = [2 * link.zeta * link.mass * lm.omega for link, lm in zip(self.params.links, self.link_modes)]
        return np.diag(np.concatenate([np.zeros(self.n_links)] + d))

    # --------------------------------------------------------------- dynamics
    # Every method takes one state, q of shape (n_q,), or a batch, (nb, n_q), and answers in kind
    # (a leading nb axis). The batch is the laws' and `flexctl.loops.simulate_batch`'s; one state
    # is the plant block's.
    def mass_matrix(self, q: np.ndarray, *, check: bool = True) -> np.ndarray:
        """Inertia matrix ``B(q)``, symmetric (first order in the deflections for ``model="first_order"``).

        Parameters
        ----------
        q : array_like, shape (n_q,) or (nb, n_q)
            Generalized coordinates: one state or a batch.
        check : bool
            Check the shape and finiteness of `q` (False: the laws' hot path,
            a float ndarray of the right shape is trusted and a non-finite
            state gives non-finite numbers, as in the engine).

        Returns
        -------
        ndarray, shape (n_q, n_q) or (nb, n_q, n_q)

        Examples
        --------
        >>> import numpy as np
        >>> from flexctl import FlexibleArm
        >>> arm = FlexibleArm(); q = np.zeros((3, arm.n_q)); q[:, 1] = [0.0, 0.3, 0.6]
        >>> B = arm.mass_matrix(q)
        >>> B.shape, bool(np.array_equal(B[1], arm.mass_matrix(q[1])))
        ((3, 6, 6), True)
        """
        return self._mass(self._vector(q, "q") if check else q)

    def _mass(self, q: np.ndarray) -> np.ndarray:
        N = self.n_q
        if q.ndim == 1:
            return self.A0 + math.cos(q[1]) * self.A1 + math.sin(q[1]) * (q[2:] @ self._G_flat).reshape(N, N)
        if q.shape[0] == 1:         # the same equations without the batch axis (faster for one run)
            return self._mass(q[0])[None]
        c2, s2 = np.cos(q[:, 1]), np.sin(q[:, 1])
        return (self.A0 + c2[:, None, None] * self.A1
                + s2[:, None, None] * (q[:, 2:] @ self._G_flat).reshape(-1, N, N))

    def bias_forces(self, q: np.ndarray, dq: np.ndarray, *, check: bool = True) -> np.ndarray:
        """Coriolis and centrifugal forces ``h(q, q') = B' q' - 1/2 d(q'^T B q')/dq``, shape of `q`.

        `check` as in `mass_matrix`.
        """
        if check:
            q, dq = self._pair(q, dq)
        return self._bias(q, dq)

    def _bias(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        if q.ndim == 2:
            return self._bias(q[0], dq[0])[None] if q.shape[0] == 1 else self._bias_batch(q, dq)
        # Rows of P: A1 q', G_1 q', ..., G_nd q'. With them
        #   B' q'            = -s2 th2' A1 q' + sum_k (c2 th2' delta_k + s2 delta_k') G_k q'
        #   d(q'^T B q')/dth2 = q'^T (-s2 A1 + c2 sum_k delta_k G_k) q'
        #   d(q'^T B q')/ddk  = s2 q'^T G_k q'
        c2, s2 = math.cos(q[1]), math.sin(q[1])
        P = (self._AG_rows @ dq).reshape(self.n_delta + 1, self.n_q)
        w = np.empty(self.n_delta + 1)
        w[0] = -s2 * dq[1]
        w[1:] = (c2 * dq[1]) * q[2:] + s2 * dq[2:]
        h = w @ P
        Pd = P @ dq
        h[1] -= 0.5 * (c2 * (q[2:] @ Pd[1:]) - s2 * Pd[0])
        h[2:] -= (0.5 * s2) * Pd[1:]
        return h

    def _bias_batch(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """`_bias`'s terms for nb > 1 states: ``dB/dth2 q'`` and ``G_k q'`` per state."""
        c2, s2 = np.cos(q[:, 1])[:, None], np.sin(q[:, 1])[:, None]
        Gq = np.einsum("kij,bj->bki", self.G, dq)                   # row k: G_k q'
        dB2 = -s2 * (dq @ self.A1.T) + c2 * np.einsum("bk,bki->bi", q[:, 2:], Gq)
        h = dq[:, 1:2] * dB2 + s2 * np.einsum("bk,bki->bi", dq[:, 2:], Gq)
        h[:, 1] -= 0.5 * np.einsum("bi,bi->b", dq, dB2)
        h[:, 2:] -= 0.5 * s2 * np.einsum("bki,bi->bk", Gq, dq)
        return h

    def friction(self, dq: np.ndarray) -> np.ndarray:
        """Joint friction torques (viscous plus smooth Coulomb), shape (n_links,) or (nb, n_links)."""
        w = np.asarray(dq, dtype=float)[..., :self.n_links]
        return self._viscous * w + self._coulomb * np.tanh(w / self.params.coulomb_velocity)

    def nonlinear_forces(self, q: np.ndarray, dq: np.ndarray, *, check: bool = True) -> np.ndarray:
        """``n = h + D q' + K q (+ dV4/dq) + [f(theta'); 0]``, so that ``B q'' + n = Q (tau + d)``.

        Shape of `q`; `check` as in `mass_matrix`.

        Examples
        --------
        >>> import numpy as np
        >>> from flexctl import FlexibleArm
        >>> arm = FlexibleArm(); q = np.full((2, 6), 0.01); dq = np.ones((2, 6))
        >>> n = arm.nonlinear_forces(q, dq)
        >>> n.shape, bool(np.allclose(n[0], arm.nonlinear_forces(q[0], dq[0]), rtol=1e-13, atol=0))
        ((2, 6), True)
        """
        if check:
            q, dq = self._pair(q, dq)
        return self._nonlinear(q, dq)

    def _nonlinear(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        n = self._smooth(q, dq)
        if self._has_friction:
            n[..., :self.n_links] += self.friction(dq)
        return n

    def _smooth(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """``h + D q' + K q (+ dV4/dq)``: the nonlinear forces but the joint friction."""
        n = self._bias(q, dq) + self._Dd * dq + self._Kd * q
        if self.curvature is not None:
            n += self.curvature.force(q)
        return n

    def generalized_forces(self, q: np.ndarray, dq: np.ndarray, tau: np.ndarray,
                           d: np.ndarray | None = None) -> np.ndarray:
        """Right-hand side ``Q (tau + d) - h - D q' - K q - f``, shape of `q`."""
        q, dq = self._pair(q, dq)
        return self._forces(q, dq, self._joint_input(tau, d, q))

    def _forces(self, q: np.ndarray, dq: np.ndarray, u: np.ndarray) -> np.ndarray:
        rhs = -self._smooth(q, dq)
        rhs[..., :self.n_links] += u
        if self._has_friction:
            rhs[..., :self.n_links] -= self.friction(dq)
        return rhs

    def forward_dynamics(self, q: np.ndarray, dq: np.ndarray, tau: np.ndarray,
                         d: np.ndarray | None = None) -> np.ndarray:
        """Accelerations ``q''`` from ``B q'' = Q (tau + d) - h - D q' - K q - f``.

        ``B`` is ill-conditioned (cond ~ 8e3): one state is solved by a
        Cholesky factorization (LAPACK ``dposv``), never by inverting ``B``; a
        batch by LU (`numpy.linalg.solve`), which agrees to ~1e-12 relative.

        Parameters
        ----------
        q, dq : array_like, shape (n_q,) or (nb, n_q)
            Coordinates and velocities: one state or a batch.
        tau, d : array_like, shape (n_links,) or (nb, n_links)
            Joint torques and joint disturbance torques [N m].

        Raises
        ------
        ModelValidityError
            If a state is outside the model's range (`failure`): a tip
            deflection beyond ``MAX_TIP_DEFLECTION_RATIO`` of its link length,
            or ``B`` not positive definite.
        ValueError
            For wrong shapes or non-finite values.

        Examples
        --------
        >>> import numpy as np
        >>> from flexctl import FlexibleArm
        >>> arm = FlexibleArm(); q = np.zeros((2, 6)); q[1, 1] = 0.4
        >>> a = arm.forward_dynamics(q, np.zeros((2, 6)), np.full((2, 2), 0.1))
        >>> a.shape, bool(np.allclose(a[1], arm.forward_dynamics(q[1], np.zeros(6), [0.1, 0.1]), rtol=1e-11))
        ((2, 6), True)
        """
        q, dq = self._pair(q, dq)
        u = self._joint_input(tau, d, q)
        if q.ndim == 1:
            return self._accel(q, dq, u)
        code = self.failure(q)
        if code.any():
            i = int(np.flatnonzero(code)[0])
            raise ModelValidityError(self.failure_message(int(code[i]), q[i]))
        return self.accel(q, dq, u)

    def accel(self, q: np.ndarray, dq: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Unchecked accelerations ``q''`` for the joint torques ``u = tau + d``, shape of `q`.

        The simulation hot path (`flexctl.loops.simulate_batch`'s numpy
        backend): no shape, finiteness or validity check (see `failure` and
        `forward_dynamics`). One state is solved by Cholesky, a batch by LU.
        """
        rhs = self._forces(q, dq, u)
        if q.ndim == 1:
            return lapack.dposv(self._mass(q), rhs)[1]
        return np.linalg.solve(self._mass(q), rhs[..., None])[..., 0]

    def _accel(self, q: np.ndarray, dq: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Forward dynamics of one state for the plant block's hot path (u = tau + d): `failure`'s rule."""
        if self.beyond_range(q):
            raise ModelValidityError(self.failure_message(1, q))
        _, x, info = lapack.dposv(self._mass(q), self._forces(q, dq, u))
        if info != 0 or not math.isfinite(x.sum()):
            if not (np.all(np.isfinite(q)) and np.all(np.isfinite(dq)) and np.all(np.isfinite(u))):
                raise ValueError(f"FlexibleArm: non-finite state or input: q = {q}, dq = {dq}, u = {u}")
            raise ModelValidityError(self.failure_message(2, q))
        return x

    # ---------------------------------------------------- joint reduction
    def reduced_inertia(self, q: np.ndarray, *, check: bool = True) -> np.ndarray:
        """Joint inertia reduced over the elastic coordinates, ``M_r = B_tt - B_td B_dd^-1 B_dt``.

        The Schur complement of ``B_dd`` in ``B(q)`` (symmetric positive
        definite): the inertia a joint torque meets when the elastic rows are
        eliminated. Shape (n, n), or (nb, n, n) for a batch; `check` as in
        `mass_matrix`. One state is solved by Cholesky, a batch by LU.

        Examples
        --------
        >>> import numpy as np
        >>> from flexctl import FlexibleArm
        >>> round(float(FlexibleArm().reduced_inertia(np.zeros(6))[1, 1]), 6)
        0.000233
        """
        return self._schur(self.mass_matrix(q, check=check), None)[0]

    def reduced_dynamics(self, q: np.ndarray, dq: np.ndarray, *, check: bool = True
                         ) -> tuple[np.ndarray, np.ndarray]:
        """The exact joint subsystem ``M_r theta'' + h_r = tau``: ``(M_r, h_r)``.

        ``h_r = n_t - B_td B_dd^-1 n_d`` with `nonlinear_forces` ``n``; shapes
        (n, n) and (n,), or with a leading nb axis for a batch; `check` as in
        `mass_matrix`. ``tau = M_r a + h_r`` imposes ``theta'' = a`` exactly.

        Examples
        --------
        >>> import numpy as np
        >>> from flexctl import FlexibleArm
        >>> arm = FlexibleArm(); q = np.full(6, 0.01); dq = np.ones(6); a = np.array([1.0, -2.0])
        >>> M, h = arm.reduced_dynamics(q, dq)
        >>> bool(np.allclose(arm.forward_dynamics(q, dq, M @ a + h)[:2], a, rtol=1e-8))
        True
        """
        if check:
            q, dq = self._pair(q, dq)
        return self._schur(self._mass(q), self._nonlinear(q, dq))

    def _schur(self, B: np.ndarray, n: np.ndarray | None) -> tuple[np.ndarray, np.ndarray | None]:
        """The one Schur decoupling: ``B_tt - B_td X[:, :j]`` and ``n_t - B_td X[:, j]``, X = B_dd^-1 [B_dt, n_d]."""
        j = self.n_links
        if B.ndim == 2:             # one state: Cholesky (LAPACK dposv)
            rhs = np.empty((self.n_delta, j + (n is not None)))
            rhs[:, :j] = B[j:, :j]
            if n is not None:
                rhs[:, j] = n[j:]
            Y = B[:j, j:] @ lapack.dposv(B[j:, j:], rhs)[1]
            return B[:j, :j] - Y[:, :j], (None if n is None else n[:j] - Y[:, j])
        Btd = B[:, :j, j:]
        if n is None:
            return B[:, :j, :j] - Btd @ np.linalg.solve(B[:, j:, j:], B[:, j:, :j]), None
        X = np.linalg.solve(B[:, j:, j:], np.concatenate((B[:, j:, :j], n[:, j:, None]), axis=2))
        return B[:, :j, :j] - Btd @ X[:, :, :j], n[:, :j] - (Btd @ X[:, :, j:])[..., 0]

    def energy(self, q: np.ndarray, dq: np.ndarray) -> Energy:
        """Kinetic ``1/2 q'^T B q'`` and elastic ``1/2 q^T K q`` (plus ``V4``, `flexctl.bending`) energy [J]."""
        q, dq = self._one(q, "q"), self._one(dq, "dq")
        elastic = 0.5 * q @ self.K @ q
        if self.curvature is not None:
            elastic += self.curvature.energy(q)
        return Energy(0.5 * dq @ self._mass(q) @ dq, elastic)

    def stiffness(self, q: np.ndarray) -> np.ndarray:
        """Tangent stiffness: the Jacobian of the elastic force at `q`, shape (n_q, n_q).

        ``K`` itself, plus the Hessian of the curvature energy with
        ``params.curvature`` (which vanishes at rest).

        Examples
        --------
        >>> import numpy as np
        >>> from flexctl import ArmParameters, FlexibleArm
        >>> arm = FlexibleArm(ArmParameters(model="exact", curvature=True))
        >>> bool(np.array_equal(arm.stiffness(np.zeros(6)), arm.K))
        True
        """
        q = self._one(q, "q")
        if self.curvature is None:
            return self.K.copy()
        return self.K + self.curvature.stiffness(q)

    def power(self, q: np.ndarray, dq: np.ndarray, tau: np.ndarray,
              d: np.ndarray | None = None) -> float:
        """Net power into the arm: ``(tau + d) . theta' - delta'^T D delta' - f . theta'`` [W]."""
        dq = self._one(dq, "dq")
        u = np.asarray(tau, dtype=float) + (0.0 if d is None else np.asarray(d, dtype=float))
        nl = self.n_links
        return float(u @ dq[:nl] - dq @ self.D @ dq - self.friction(dq) @ dq[:nl])

    # ---------------------------------------------------------------- helpers
    def _joint_input(self, tau: np.ndarray, d: np.ndarray | None, q: np.ndarray) -> np.ndarray:
        """Checked ``tau + d`` (d optional), shape (n_links,) or, for a batch `q`, (nb, n_links)."""
        u = self._vector(tau, "tau", self.n_links)
        if d is not None:
            u = u + self._vector(d, "d", self.n_links)
        if u.ndim == 2 and (q.ndim == 1 or u.shape[0] != q.shape[0]):
            raise ValueError(f"FlexibleArm: tau and d must have shape ({self.n_links},) or "
                             f"({q.shape[0] if q.ndim == 2 else 1}, {self.n_links}) for q of shape {q.shape}, "
                             f"got {u.shape}")
        return u

    def _vector(self, x: np.ndarray, name: str, size: int | None = None) -> np.ndarray:
        """`x` as a checked float array of shape (size,) or a batch (nb, size) (size = n_q by default)."""
        size = self.n_q if size is None else size
        x = np.asarray(x, dtype=float)
        if x.ndim not in (1, 2) or x.shape[-1] != size or x.ndim == 2 and x.shape[0] == 0:
            raise ValueError(f"FlexibleArm: {name} must have shape ({size},) or (nb, {size}), got {x.shape}")
        if not np.all(np.isfinite(x)):
            raise ValueError(f"FlexibleArm: {name} must be finite, got {np.array2string(x, precision=4)}")
        return x

    def _one(self, x: np.ndarray, name: str) -> np.ndarray:
        """`x` as one checked state, shape (n_q,)."""
        x = self._vector(x, name)
        if x.ndim != 1:
            raise ValueError(f"FlexibleArm: {name} must have shape ({self.n_q},) (one state), got {x.shape}")
        return x

    def _pair(self, q: np.ndarray, dq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Checked ``q, q'`` of the same shape, (n_q,) or (nb, n_q)."""
        q, dq = self._vector(q, "q"), self._vector(dq, "dq")
        if q.shape != dq.shape:
            raise ValueError(f"FlexibleArm: q and dq must have the same shape, got {q.shape} and {dq.shape}")
        return q, dq

    def __repr__(self) -> str:
        return f"FlexibleArm(n_links={self.n_links}, n_modes={self.n_modes}, model={self.model!r}, params={self.params!r})"


def arm_params(arm: Any) -> ArmParameters:
    """The `ArmParameters` of a `FlexibleArm`, of itself, or the default arm for None.

    Raises
    ------
    ValueError
        For anything else (the message names ``arm`` and the type given).

    Examples
    --------
    >>> from flexctl import FlexibleArm
    >>> from flexctl.model.arm import arm_params
    >>> arm_params(FlexibleArm()).n_links, arm_params(None).n_links
    (2, 2)
    """
    if arm is None:
        return ArmParameters()
    if isinstance(arm, FlexibleArm):
        return arm.params
    if isinstance(arm, ArmParameters):
        return arm
    raise ValueError(f"arm must be FlexibleArm, ArmParameters or None, got {type(arm).__name__}")


@lru_cache(maxsize=32)
def arm_of(p: ArmParameters) -> FlexibleArm:
    """The `FlexibleArm` of `p`, built once (parameter sets are hashable and immutable).

    Examples
    --------
    >>> from flexctl import ArmParameters
    >>> from flexctl.model.arm import arm_of
    >>> arm_of(ArmParameters()) is arm_of(ArmParameters())
    True
    """
    return FlexibleArm(p)
