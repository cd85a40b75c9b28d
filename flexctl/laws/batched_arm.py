"""The arm's equations of motion evaluated for a batch of states at once.

`BatchedArm` runs the very equations of `flexctl.arm.FlexibleArm` on arrays
with a leading batch axis, so that one numpy call serves many runs: for the
first-order model the same constant matrices ``A0, A1, G`` and Christoffel
bias forces; for the exact model (any number of links) the very methods of
`flexctl.kinetics.ExactKinetics`, which take a batch of states as they take
one. ``K`` (and the curvature force of `flexctl.bending`), ``D`` and the
joint friction are those of the arm.
Controllers use it with a batch of one inside their python-control blocks;
the fast closed-loop path (`flexctl.loops.simulate_batch`) uses it for whole
Monte Carlo grids. `tests/test_controllers.py` holds it to `FlexibleArm`.
"""

from __future__ import annotations

import numpy as np

from ..model.arm import MAX_TIP_DEFLECTION_RATIO, FlexibleArm
from ..model.params import ArmParameters

__all__ = ["BatchedArm"]


class BatchedArm:
    """Batched inertia, bias forces and accelerations of a `FlexibleArm`.

    Parameters
    ----------
    arm : FlexibleArm or ArmParameters or None
        The model; the default arm if None.

    Examples
    --------
    >>> import numpy as np
    >>> from flexctl import FlexibleArm
    >>> from flexctl.controllers.batched_arm import BatchedArm
    >>> arm = FlexibleArm(); b = BatchedArm(arm)
    >>> q = np.zeros((3, arm.n_q)); q[:, 1] = [0.0, 0.3, 0.6]
    >>> bool(np.allclose(b.mass(q)[1], arm.mass_matrix(q[1])))
    True
    >>> from flexctl import ArmParameters
    >>> three = BatchedArm(ArmParameters.uniform(3, model="exact"))
    >>> three.n_links, three.n_q, three.accel(np.zeros((2, 9)), np.zeros((2, 9)), np.ones((2, 3))).shape
    (3, 9, (2, 9))
    """

    def __init__(self, arm: FlexibleArm | ArmParameters | None = None) -> None:
        if not isinstance(arm, FlexibleArm):
            arm = FlexibleArm(arm)
        self.arm = arm
        self.n_links, self.n_q, self.n_delta = arm.n_links, arm.n_q, arm.n_delta
        self.model = arm.model
        if arm.model == "first_order":
            self._A0, self._A1, self._G = arm.A0, arm.A1, arm.G
            self._G_flat = arm.G.reshape(arm.n_delta, -1)
        self._Kd, self._Dd = np.diag(arm.K).copy(), np.diag(arm.D).copy()
        p = arm.params
        self._viscous = arm._viscous.copy()
        self._coulomb = arm._coulomb.copy()
        self._cv = p.coulomb_velocity
        self._has_friction = bool(np.any(self._viscous) or np.any(self._coulomb))
        self.tip_phi = arm._tip_phi.copy()
        self.lengths = arm._lengths.copy()
        self.w_max = MAX_TIP_DEFLECTION_RATIO * self.lengths

    def mass(self, q: np.ndarray) -> np.ndarray:
        """Inertia matrices ``B(q)``, shape (nb, n_q, n_q)."""
        if self.model == "exact":
            return self.arm.kinetics.mass(q)
        if q.shape[0] == 1:         # same equations, unbatched (faster for one run)
            return self.arm._mass(q[0])[None]
        c2, s2 = np.cos(q[:, 1]), np.sin(q[:, 1])
        N = self.n_q
        return (self._A0 + c2[:, None, None] * self._A1
                + s2[:, None, None] * (q[:, 2:] @ self._G_flat).reshape(-1, N, N))

    def bias(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """Coriolis and centrifugal forces ``h(q, q')``, shape (nb, n_q)."""
        if self.model == "exact":
            return self.arm.kinetics.bias(q, dq)
        if q.shape[0] == 1:
            return self.arm._bias(q[0], dq[0])[None]
        c2, s2 = np.cos(q[:, 1])[:, None], np.sin(q[:, 1])[:, None]
        Gq = np.einsum("kij,bj->bki", self._G, dq)                  # row k: G_k q'
        dB2 = -s2 * (dq @ self._A1.T) + c2 * np.einsum("bk,bki->bi", q[:, 2:], Gq)
        h = dq[:, 1:2] * dB2 + s2 * np.einsum("bk,bki->bi", dq[:, 2:], Gq)
        h[:, 1] -= 0.5 * np.einsum("bi,bi->b", dq, dB2)
        h[:, 2:] -= 0.5 * s2 * np.einsum("bki,bi->bk", Gq, dq)
        return h

    def nonlinear_forces(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """``n = h + D q' + K q + [f(theta'); 0]``, so that ``B q'' + n = Q u``."""
        n = self.bias(q, dq) + self._Dd * dq + self._Kd * q
        if self.arm.curvature is not None:
            n += self.arm.curvature.force(q)
        if self._has_friction:
            w = dq[:, :self.n_links]
            n[:, :self.n_links] += self._viscous * w + self._coulomb * np.tanh(w / self._cv)
        return n

    def accel(self, q: np.ndarray, dq: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Accelerations ``q''`` for joint torques ``u = tau + d``, shape (nb, n_q)."""
        rhs = -self.nonlinear_forces(q, dq)
        rhs[:, :self.n_links] += u
        return np.linalg.solve(self.mass(q), rhs[..., None])[..., 0]

    def failure(self, q: np.ndarray) -> np.ndarray:
        """Per run, why `accel` at `q` would fail under `FlexibleArm`'s rule (0: it would not).

        1: a tip deflection beyond the model's range, 2: ``B(q)`` not positive
        definite, 3: non-finite state (the codes of ``fmu/arm_model.h``).
        """
        w = q @ self.tip_phi.T
        code = np.zeros(q.shape[0], dtype=int)
        code[~np.isfinite(w).all(axis=1) | ~np.isfinite(q).all(axis=1)] = 3
        code[(code == 0) & (np.abs(w) > self.w_max).any(axis=1)] = 1
        ok = np.flatnonzero(code == 0)
        if ok.size:
            B = self.mass(q[ok])
            try:
                np.linalg.cholesky(B)
            except np.linalg.LinAlgError:       # find which (rare: only when one fails)
                for i, Bi in zip(ok, B):
                    try:
                        np.linalg.cholesky(Bi)
                    except np.linalg.LinAlgError:
                        code[i] = 2
        return code

    def invalid(self, q: np.ndarray) -> np.ndarray:
        """Boolean mask of states outside the model's validity range (or non-finite)."""
        w = np.abs(q @ self.tip_phi.T)
        return ~np.isfinite(w).all(axis=1) | (w > self.w_max).any(axis=1)
