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
This module is pure numpy: it knows nothing of python-control.
"""

from __future__ import annotations

from dataclasses import dataclass

import math

import numpy as np
from scipy.linalg import lapack

from .bending import CurvatureEnergy
from .kinetics import ExactKinetics
from .modes import arm_modes
from .params import ArmParameters

__all__ = ["FlexibleArm", "ModelValidityError", "Energy"]

# Relative deflection |w_e| / l above which the first-order closed form is
# no longer trusted. Chosen well below the ~0.3 where B was seen to lose
# positive definiteness; see docs/model.rst ("Range of validity").
MAX_TIP_DEFLECTION_RATIO = 0.2


class ModelValidityError(ValueError):
    """The state is outside the range in which the model is valid."""


@dataclass(frozen=True)
class Energy:
    """Kinetic and elastic energy of the arm [J]."""

    kinetic: float
    elastic: float

    @property
    def total(self) -> float:
        """Kinetic plus elastic energy [J]."""
        return self.kinetic + self.elastic


class FlexibleArm:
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
    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Inertia matrix ``B(q)``, symmetric (first order in the deflections for ``model="first_order"``).

        Parameters
        ----------
        q : array_like, shape (n_q,)
            Generalized coordinates.
        """
        return self._mass(self._vector(q, "q"))

    def _mass(self, q: np.ndarray) -> np.ndarray:
        N = self.n_q
        return self.A0 + math.cos(q[1]) * self.A1 + math.sin(q[1]) * (q[2:] @ self._G_flat).reshape(N, N)

    def bias_forces(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """Coriolis and centrifugal forces ``h(q, q') = B' q' - 1/2 d(q'^T B q')/dq``."""
        q, dq = self._vector(q, "q"), self._vector(dq, "dq")
        return self._bias(q, dq)

    def _bias(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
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

    def friction(self, dq: np.ndarray) -> np.ndarray:
        """Joint friction torques (viscous plus smooth Coulomb), shape (n_links,)."""
        w = np.asarray(dq, dtype=float)[:self.n_links]
        return self._viscous * w + self._coulomb * np.tanh(w / self.params.coulomb_velocity)

    def generalized_forces(self, q: np.ndarray, dq: np.ndarray, tau: np.ndarray,
                           d: np.ndarray | None = None) -> np.ndarray:
        """Right-hand side ``Q (tau + d) - h - D q' - K q - f``."""
        q, dq = self._vector(q, "q"), self._vector(dq, "dq")
        u = self._joint_input(tau, d)
        return self._forces(q, dq, u)

    def _forces(self, q: np.ndarray, dq: np.ndarray, u: np.ndarray) -> np.ndarray:
        rhs = -self._bias(q, dq) - self._Dd * dq - self._Kd * q
        if self.curvature is not None:
            rhs -= self.curvature.force(q)
        nl = self.n_links
        rhs[:nl] += u
        if self._has_friction:
            rhs[:nl] -= self.friction(dq)
        return rhs

    def forward_dynamics(self, q: np.ndarray, dq: np.ndarray, tau: np.ndarray,
                         d: np.ndarray | None = None) -> np.ndarray:
        """Accelerations ``q''`` from ``B q'' = Q (tau + d) - h - D q' - K q - f``.

        ``B`` is ill-conditioned (cond ~ 8e3): the system is solved by a
        Cholesky factorization (LAPACK ``dposv``), never by inverting ``B``.

        Parameters
        ----------
        q, dq : array_like, shape (n_q,)
            Coordinates and velocities.
        tau, d : array_like, shape (n_links,)
            Joint torques and joint disturbance torques [N m].

        Raises
        ------
        ModelValidityError
            If a tip deflection exceeds ``MAX_TIP_DEFLECTION_RATIO`` of its
            link length, or ``B`` is not positive definite.
        ValueError
            For wrong shapes or non-finite values.
        """
        q, dq = self._vector(q, "q"), self._vector(dq, "dq")
        u = self._joint_input(tau, d)
        return self._accel(q, dq, u)

    def _accel(self, q: np.ndarray, dq: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Unchecked forward dynamics for the simulation hot path (u = tau + d)."""
        if np.any(np.abs(self._tip_phi @ q) > self._w_max):
            self.check_validity(q)
        _, x, info = lapack.dposv(self._mass(q), self._forces(q, dq, u))
        if info != 0 or not math.isfinite(x.sum()):
            if not (np.all(np.isfinite(q)) and np.all(np.isfinite(dq)) and np.all(np.isfinite(u))):
                raise ValueError(f"FlexibleArm: non-finite state or input: q = {q}, dq = {dq}, u = {u}")
            raise ModelValidityError(self._validity_message(q, "B(q) is not positive definite"))
        return x

    def check_validity(self, q: np.ndarray) -> None:
        """Raise `ModelValidityError` if ``q`` is outside the model's valid range.

        The range accepted is ``|w_ie| <= MAX_TIP_DEFLECTION_RATIO * l_i`` for
        every link: the assumed modes are small-slope Euler-Bernoulli beams.
        """
        if np.any(np.abs(self.tip_deflections(q)) > self._w_max):
            raise ModelValidityError(self._validity_message(q, "tip deflection beyond the model's range"))

    def _validity_message(self, q: np.ndarray, why: str) -> str:
        w = self.tip_deflections(q)
        parts = ", ".join(f"tip_deflection[{i}] = {w[i]:.4g} m ({abs(w[i]) / self._lengths[i]:.1%} of link {i})"
                          for i in range(self.n_links))
        model = "first-order" if self.model == "first_order" else "exact"
        return (f"FlexibleArm: {why}: {parts}; the {model} model is valid "
                f"for |w_e| <= {MAX_TIP_DEFLECTION_RATIO:.0%} of the link length. "
                f"State q = {np.array2string(np.asarray(q), precision=4)}")

    def energy(self, q: np.ndarray, dq: np.ndarray) -> Energy:
        """Kinetic ``1/2 q'^T B q'`` and elastic ``1/2 q^T K q`` (plus ``V4``, `flexctl.bending`) energy [J]."""
        q, dq = self._vector(q, "q"), self._vector(dq, "dq")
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
        q = self._vector(q, "q")
        if self.curvature is None:
            return self.K.copy()
        return self.K + self.curvature.stiffness(q)

    def power(self, q: np.ndarray, dq: np.ndarray, tau: np.ndarray,
              d: np.ndarray | None = None) -> float:
        """Net power into the arm: ``(tau + d) . theta' - delta'^T D delta' - f . theta'`` [W]."""
        dq = self._vector(dq, "dq")
        u = np.asarray(tau, dtype=float) + (0.0 if d is None else np.asarray(d, dtype=float))
        nl = self.n_links
        return float(u @ dq[:nl] - dq @ self.D @ dq - self.friction(dq) @ dq[:nl])

    # ------------------------------------------------------------- kinematics
    def tip_deflections(self, q: np.ndarray) -> np.ndarray:
        """Tip deflections ``w_ie = sum_j phi_ij(l_i) delta_ij`` [m], shape (n_links,)."""
        return self._tip_phi @ np.asarray(q, dtype=float)

    def tip_slopes(self, q: np.ndarray) -> np.ndarray:
        """Tip slopes ``w'_ie`` [rad], shape (n_links,)."""
        return self._tip_dphi @ np.asarray(q, dtype=float)

    def tip_angles(self, q: np.ndarray) -> np.ndarray:
        """Tip angles ``theta_i + w_ie / l_i`` of each link [rad], shape (n_links,).

        The angle under which the link's tip is seen from its own joint,
        measured like ``theta_i`` (relative to the previous link's tip frame).
        """
        q = np.asarray(q, dtype=float)
        return q[:self.n_links] + self.tip_deflections(q) / self._lengths

    def _complex_parts(self, q: np.ndarray) -> tuple:
        p = self.params
        we, wpe = self.tip_deflections(q), self.tip_slopes(q)
        E1, E2 = np.exp(1j * q[0]), np.exp(1j * q[1])
        a = p.l1 + 1j * we[0]       # link-1 tip in link-1 frame
        b = 1.0 + 1j * wpe[0]       # linearized rotation E1 by link-1 tip slope
        c = p.l2 + 1j * we[1]       # link-2 tip in link-2 frame
        return E1, E2, a, b, c

    def link_tips(self, q: np.ndarray) -> np.ndarray:
        """Planar positions of the tips of every link [m], shape (n_links, 2).

        Exact model: each frame turns by its predecessor's tip slope
        (`flexctl.kinetics`). First-order model: the end effector is
        ``p_E = r2 + R(theta1) E1 R(theta2) [l2, w2e]``, with ``E1`` the
        linearized rotation by the tip slope of link 1.
        """
        q = self._vector(q, "q")
        if self.model == "exact":
            return self.kinetics.link_tips(q)
        E1, E2, a, b, c = self._complex_parts(q)
        tips = np.array([E1 * a, E1 * (a + b * E2 * c)])
        return np.column_stack([tips.real, tips.imag])

    def tip_position(self, q: np.ndarray) -> np.ndarray:
        """End-effector position ``P = f(theta, delta)`` [m], shape (2,)."""
        return self.link_tips(q)[-1]

    def jacobians(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Jacobians ``J_theta`` (2 x n_links) and ``J_delta`` (2 x n_delta) of eq. (1)."""
        q = self._vector(q, "q")
        if self.model == "exact":
            J = self.kinetics.tip_jacobian(q)
            return J[:, :self.n_links], J[:, self.n_links:]
        E1, E2, a, b, c = self._complex_parts(q)
        p_E = E1 * (a + b * E2 * c)
        cols = np.empty(self.n_q, dtype=complex)
        cols[0] = 1j * p_E
        cols[1] = E1 * b * 1j * E2 * c
        cols[self.i1] = E1 * 1j * (self.phi1 + self.dphi1 * E2 * c)
        cols[self.i2] = E1 * b * E2 * 1j * self.phi2
        J = np.vstack([cols.real, cols.imag])
        return J[:, :2], J[:, 2:]

    def tip_velocity(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """End-effector velocity ``J_theta theta' + J_delta delta'`` (eq. 1) [m/s]."""
        Jt, Jd = self.jacobians(q)
        dq = self._vector(dq, "dq")
        nl = self.n_links
        return Jt @ dq[:nl] + Jd @ dq[nl:]

    def tip_acceleration(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """End-effector acceleration of eq. (2): ``J q'' + J' q'`` [m/s^2]."""
        q, dq, ddq = self._vector(q, "q"), self._vector(dq, "dq"), self._vector(ddq, "ddq")
        Jt, Jd = self.jacobians(q)
        nl = self.n_links
        return Jt @ ddq[:nl] + Jd @ ddq[nl:] + self.jacobian_rate_times_velocity(q, dq)

    def jacobian_rate_times_velocity(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """``J_theta' theta' + J_delta' delta'``, the velocity-product term of eq. (2)."""
        q, dq = self._vector(q, "q"), self._vector(dq, "dq")
        if self.model == "exact":
            return self.kinetics.tip_bias_acceleration(q, dq)
        E1, E2, a, b, c = self._complex_parts(q)
        we_dot = np.array([self.phi1 @ dq[self.i1], self.phi2 @ dq[self.i2]])
        da, db, dc = 1j * we_dot[0], 1j * (self.dphi1 @ dq[self.i1]), 1j * we_dot[1]
        w1, w2 = dq[0], dq[1]
        u = a + b * E2 * c
        du = da + db * E2 * c + b * 1j * w2 * E2 * c + b * E2 * dc
        ddu = 2 * db * 1j * w2 * E2 * c + 2 * db * E2 * dc + 2 * b * 1j * w2 * E2 * dc - b * w2**2 * E2 * c
        acc = -w1**2 * E1 * u + 2j * w1 * E1 * du + E1 * ddu
        return np.array([acc.real, acc.imag])

    # ---------------------------------------------------------------- helpers
    def _joint_input(self, tau: np.ndarray, d: np.ndarray | None) -> np.ndarray:
        """Checked ``tau + d`` (d optional), shape (n_links,)."""
        u = self._vector(tau, "tau", self.n_links)
        return u if d is None else u + self._vector(d, "d", self.n_links)

    def _vector(self, x: np.ndarray, name: str, size: int | None = None) -> np.ndarray:
        size = self.n_q if size is None else size
        x = np.asarray(x, dtype=float)
        if x.shape != (size,):
            raise ValueError(f"FlexibleArm: {name} must have shape ({size},), got {x.shape}")
        if not np.all(np.isfinite(x)):
            raise ValueError(f"FlexibleArm: {name} must be finite, got {np.array2string(x, precision=4)}")
        return x

    def __repr__(self) -> str:
        return f"FlexibleArm(n_links={self.n_links}, n_modes={self.n_modes}, model={self.model!r}, params={self.params!r})"
