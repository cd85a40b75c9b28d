"""Kinematics of the planar flexible arm: tip deflections, slopes and angles, link tips, Jacobians.

`ArmKinematics` is the kinematic half of `flexctl.FlexibleArm` (which
inherits it): the one Python implementation of the tip kinematics, for one
state ``q`` (n_q,) or a batch (nb, n_q). The plant block's outputs
(`flexctl.plant`) and `flexctl.metrics.tip_path` call it; ``fmu/arm_model.c``
is its C twin, held equal by tests/test_engine.py.

Exact model: each frame turns by its predecessor's tip slope
(`flexctl.kinetics.ExactKinetics.link_tips`). First-order model (two links):
``p_E = e^{i th1} ((l1 + i w1e) + (1 + i w1e') e^{i th2} (l2 + i w2e))``.
"""

from __future__ import annotations

import cmath

import numpy as np

__all__ = ["ArmKinematics"]


class ArmKinematics:
    """Tip kinematics of a `flexctl.FlexibleArm` (a mixin: it reads the arm's mode data).

    The arm provides ``n_links``, ``n_q``, ``model``, ``params``, ``kinetics``
    (exact model), the tip mode values ``_tip_phi``/``_tip_dphi`` (n_links,
    n_q), the link lengths ``_lengths`` and the first-order constants
    (``phi1``, ``dphi1``, ``i1``, ...), and the checks ``_vector``/``_one``.

    Examples
    --------
    >>> import numpy as np
    >>> from flexctl import FlexibleArm
    >>> arm = FlexibleArm(); q = np.zeros(6); q[1] = np.pi / 2
    >>> arm.tip_position(q).round(12).tolist()
    [0.5, 0.5]
    """

    # ------------------------------------------------------------- kinematics
    def tip_deflections(self, q: np.ndarray) -> np.ndarray:
        """Tip deflections ``w_ie = sum_j phi_ij(l_i) delta_ij`` [m], shape (n_links,) or (nb, n_links)."""
        q = np.asarray(q, dtype=float)
        return self._tip_phi @ q if q.ndim == 1 else q @ self._tip_phi.T

    def tip_slopes(self, q: np.ndarray) -> np.ndarray:
        """Tip slopes ``w'_ie`` [rad], shape (n_links,) or (nb, n_links)."""
        q = np.asarray(q, dtype=float)
        return self._tip_dphi @ q if q.ndim == 1 else q @ self._tip_dphi.T

    def tip_angles(self, q: np.ndarray) -> np.ndarray:
        """Tip angles ``theta_i + w_ie / l_i`` of each link [rad], shape (n_links,) or (nb, n_links).

        The angle under which the link's tip is seen from its own joint,
        measured like ``theta_i`` (relative to the previous link's tip frame).
        """
        q = np.asarray(q, dtype=float)
        return q[..., :self.n_links] + self.tip_deflections(q) / self._lengths

    def _complex_parts(self, q: np.ndarray) -> tuple:
        """The first-order model's factors: Python complex numbers for one state, complex arrays for a batch."""
        p = self.params
        we, wpe = self.tip_deflections(q).T, self.tip_slopes(q).T
        if q.ndim == 1:                 # one state (the plant block's hot path): scalar arithmetic
            exp, th1, th2 = cmath.exp, float(q[0]), float(q[1])
            we, wpe = we.tolist(), wpe.tolist()
        else:
            exp, th1, th2 = np.exp, q[:, 0], q[:, 1]
        a = p.l1 + 1j * we[0]           # link-1 tip in link-1 frame
        b = 1.0 + 1j * wpe[0]           # linearized rotation E1 by link-1 tip slope
        c = p.l2 + 1j * we[1]           # link-2 tip in link-2 frame
        return exp(1j * th1), exp(1j * th2), a, b, c

    def link_tips(self, q: np.ndarray, *, check: bool = True) -> np.ndarray:
        """Planar positions of the tips of every link [m], shape (n_links, 2) or (nb, n_links, 2).

        The one tip kinematics of the package (the plant block's outputs and
        `flexctl.metrics.tip_path` call it; ``fmu/arm_model.c`` is its C twin).
        Exact model: each frame turns by its predecessor's tip slope
        (`flexctl.kinetics`). First-order model: the end effector is
        ``p_E = r2 + R(theta1) E1 R(theta2) [l2, w2e]``, with ``E1`` the
        linearized rotation by the tip slope of link 1. ``check=False``
        trusts `q` (a float ndarray of the right shape; the plant block's hot
        path), as `flexctl.FlexibleArm.mass_matrix`.

        Examples
        --------
        >>> import numpy as np
        >>> from flexctl import ArmParameters, FlexibleArm
        >>> arm = FlexibleArm(ArmParameters(model="first_order")); q = np.zeros((2, 6)); q[1, 1] = np.pi / 2
        >>> arm.link_tips(q)[:, -1].round(12).tolist()
        [[1.0, 0.0], [0.5, 0.5]]
        """
        if check:
            q = self._vector(q, "q")
        if self.model == "exact":
            return self.kinetics.link_tips(q)
        E1, E2, a, b, c = self._complex_parts(q)
        tips = np.stack([E1 * a, E1 * (a + b * E2 * c)], axis=-1)
        return np.stack([tips.real, tips.imag], axis=-1)

    def tip_position(self, q: np.ndarray, *, check: bool = True) -> np.ndarray:
        """End-effector position ``P = f(theta, delta)`` [m], shape (2,) or (nb, 2) (`link_tips`' last)."""
        return self.link_tips(q, check=check)[..., -1, :]

    def jacobians(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Jacobians ``J_theta`` (2 x n_links) and ``J_delta`` (2 x n_delta) of eq. (1)."""
        q = self._one(q, "q")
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
        dq = self._one(dq, "dq")
        nl = self.n_links
        return Jt @ dq[:nl] + Jd @ dq[nl:]

    def tip_acceleration(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """End-effector acceleration of eq. (2): ``J q'' + J' q'`` [m/s^2]."""
        q, dq, ddq = self._one(q, "q"), self._one(dq, "dq"), self._one(ddq, "ddq")
        Jt, Jd = self.jacobians(q)
        nl = self.n_links
        return Jt @ ddq[:nl] + Jd @ ddq[nl:] + self.jacobian_rate_times_velocity(q, dq)

    def jacobian_rate_times_velocity(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """``J_theta' theta' + J_delta' delta'``, the velocity-product term of eq. (2)."""
        q, dq = self._one(q, "q"), self._one(dq, "dq")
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
