"""Equivalent control: the torque that imposes a joint acceleration on the arm.

The arm is underactuated: ``B q'' + n(q, q') = [tau; 0]`` with ``q = [theta;
delta]``. Eliminating ``delta''`` from the elastic rows gives the exact joint
subsystem (``"reduced"``)::

    M_r theta'' + h_r = tau,
    M_r = B_tt - B_td B_dd^-1 B_dt          (Schur complement, SPD)
    h_r = n_t  - B_td B_dd^-1 n_d

so ``tau = M_r a + h_r`` imposes ``theta'' = a`` exactly (collocated partial
feedback linearization). It needs the modal state. The ``"rigid"`` variant
uses the rigid-arm model instead, ``tau = B_tt(theta, 0) a + n_t(theta, 0;
theta', 0)``: no deflection measurement, but the joint-2 inertia it assumes
(~0.13 kg m^2) is ~600 times the instantaneous one (~2e-4 kg m^2), so at
frequencies above the flexible modes it multiplies the joint-2 loop gain
accordingly. Both use a *nominal* model, so mismatch can be studied.

The ``"collocated"`` variant keeps the reduced inertia but of the undeformed
arm, and cancels no elastic force::

    tau = M_r(theta, delta = 0) a + n_t(theta, theta'; delta = 0, delta' = 0)

Linearized at rest it is ``tau = M_r a``: for the sliding and PD laws, whose
``a`` is ``-(lam + K) e' - lam K e`` at rest, a collocated PD on the joints
(joint torque from joint angle and rate only), which is passive for any
stiffness and payload. The reduced variant is not: a stiffness error feeds
``B_td B_dd^-1 (K_nom - K_true) delta`` into the joint with the gain
``M_r^-1`` (~4300 on joint 1), which turns a softer link into a negative
spring (docs/controllers.md, "Why the tuned laws break on a stiffness
error"). It needs no deflection measurement.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import lapack

from ..params import ArmParameters
from .batched_arm import BatchedArm

__all__ = ["EquivalentControl", "VARIANTS"]

VARIANTS = ("reduced", "rigid", "collocated")


class EquivalentControl:
    """Torque ``tau = M(q) a + h(q, q')`` of the nominal arm, batched.

    Parameters
    ----------
    nominal : ArmParameters, optional
        The controller's model of the arm (default arm if None).
    variant : {"reduced", "rigid", "collocated"}
        Reduced joint inertia (Schur complement) with the nominal elastic
        forces, rigid joint block, or the reduced inertia of the undeformed
        arm with the rigid-body forces only (no elastic-force cancellation).

    Examples
    --------
    >>> import numpy as np
    >>> from flexctl.controllers.equivalent_control import EquivalentControl
    >>> q = np.zeros((1, 6)); dq = np.zeros((1, 6))
    >>> Mr = EquivalentControl(variant="reduced").inertia(q, dq)[0]
    >>> Mb = EquivalentControl(variant="rigid").inertia(q, dq)[0]
    >>> round(float(Mr[1, 1]), 6), round(float(Mb[1, 1]), 4)
    (0.000233, 0.1338)
    >>> q[0, 2] = 1e-3                      # a deflection: only "reduced" cancels its elastic force
    >>> [round(float(EquivalentControl(variant=v).torque(q, dq, np.zeros((1, 2)))[0, 0]), 5)
    ...  for v in ("reduced", "collocated")]
    [-0.00183, 0.0]
    """

    def __init__(self, nominal: ArmParameters | None = None, variant: str = "reduced") -> None:
        if variant not in VARIANTS:
            raise ValueError(f"decoupling must be one of {VARIANTS}, got {variant!r}")
        if nominal is not None and not isinstance(nominal, ArmParameters):
            raise ValueError(f"nominal must be ArmParameters or None, got {type(nominal).__name__}")
        self.variant = variant
        self.model = BatchedArm(nominal)
        self.nominal = self.model.arm.params
        self._rest: tuple[np.ndarray, np.ndarray] | None = None

    def _terms(self, q: np.ndarray, dq: np.ndarray, rest: bool = False
               ) -> tuple[np.ndarray, np.ndarray]:
        rest = rest and q.shape[0] == 1
        if rest and self._rest is not None:
            return self._rest       # memo of this pure function at q = q' = 0
        M, h = self._compute(q, dq)
        if rest:
            self._rest = (M, h)
        return M, h

    def _compute(self, q: np.ndarray, dq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if self.variant == "collocated":
            return self._collocated(q, dq)
        if q.shape[0] == 1 and self.variant == "reduced":
            M, h = self._reduced_single(q[0], dq[0])
            return M[None], h[None]
        if self.variant == "rigid":
            q, dq = q.copy(), dq.copy()
            q[:, 2:] = 0.0
            dq[:, 2:] = 0.0
        B = self.model.mass(q)
        n = self.model.nonlinear_forces(q, dq)
        if self.variant == "rigid":
            return B[:, :2, :2], n[:, :2]
        Btd = B[:, :2, 2:]
        rhs = np.concatenate((B[:, 2:, :2], n[:, 2:, None]), axis=2)
        X = np.linalg.solve(B[:, 2:, 2:], rhs)            # B_dd^-1 [B_dt, n_d]
        M = B[:, :2, :2] - Btd @ X[:, :, :2]
        h = n[:, :2] - (Btd @ X[:, :, 2:])[..., 0]
        return M, h

    def _collocated(self, q: np.ndarray, dq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Reduced inertia and rigid-body joint forces of the undeformed arm (delta = delta' = 0)."""
        q, dq = q.copy(), dq.copy()
        q[:, 2:] = 0.0
        dq[:, 2:] = 0.0
        if q.shape[0] == 1:
            M = self._reduced_single(q[0], dq[0])[0][None]
        else:
            B = self.model.mass(q)
            M = B[:, :2, :2] - B[:, :2, 2:] @ np.linalg.solve(B[:, 2:, 2:], B[:, 2:, :2])
        return M, self.model.nonlinear_forces(q, dq)[:, :2]

    def _reduced_single(self, q: np.ndarray, dq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The reduced terms for one state (same equations, without the batch axis)."""
        B = self.model.arm._mass(q)
        n = self.model.nonlinear_forces(q[None], dq[None])[0]
        Btd = B[:2, 2:]
        rhs = np.empty((self.model.n_delta, 3))
        rhs[:, :2], rhs[:, 2] = B[2:, :2], n[2:]
        X = lapack.dposv(B[2:, 2:], rhs)[1]              # B_dd^-1 [B_dt, n_d] (Cholesky)
        Y = Btd @ X
        return B[:2, :2] - Y[:, :2], n[:2] - Y[:, 2]

    def inertia(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """Joint inertia ``M`` used by the variant, shape (nb, 2, 2)."""
        return self._terms(q, dq)[0]

    def torque(self, q: np.ndarray, dq: np.ndarray, a: np.ndarray, rest: bool = False) -> np.ndarray:
        """Joint torques imposing joint accelerations `a` (nb, 2) on the nominal arm.

        ``rest=True`` asserts ``q = q' = 0`` (one state), whose terms are memoized.
        """
        M, h = self._terms(q, dq, rest)
        return (M @ a[:, :, None])[:, :, 0] + h
