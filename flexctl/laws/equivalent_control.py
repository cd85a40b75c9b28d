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

For an arm of n joints the joint block is n x n (``theta = q[:n]``, ``delta
= q[n:]``); nothing else changes. The nominal model may be either kinetic
energy (`flexctl.params.ArmParameters.model`): the terms are the arm's own
(`flexctl.FlexibleArm.reduced_dynamics`, the one Schur decoupling of the
package, and `~flexctl.FlexibleArm.nonlinear_forces`), on one state or a batch.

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

from ..model.arm import FlexibleArm
from ..model.params import ArmParameters

__all__ = ["EquivalentControl", "VARIANTS", "nominal_model"]

VARIANTS = ("reduced", "rigid", "collocated")


def nominal_model(nominal: ArmParameters | FlexibleArm | None = None) -> FlexibleArm:
    """The model a law evaluates on batches: the nominal `FlexibleArm` (any links, either model).

    Examples
    --------
    >>> from flexctl.params import ArmParameters
    >>> from flexctl.controllers.equivalent_control import nominal_model
    >>> type(nominal_model()).__name__, nominal_model(ArmParameters(n_links=3)).n_q
    ('FlexibleArm', 9)
    """
    return nominal if isinstance(nominal, FlexibleArm) else FlexibleArm(nominal)


class EquivalentControl:
    """Torque ``tau = M(q) a + h(q, q')`` of the nominal arm, batched.

    Parameters
    ----------
    nominal : ArmParameters or FlexibleArm, optional
        The controller's model of the arm (default arm if None), any number
        of links and either kinetic energy.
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
    >>> from flexctl.params import ArmParameters
    >>> ec3 = EquivalentControl(ArmParameters(n_links=3), "reduced")
    >>> ec3.inertia(np.zeros((1, 9)), np.zeros((1, 9))).shape
    (1, 3, 3)
    """

    def __init__(self, nominal: ArmParameters | None = None, variant: str = "reduced") -> None:
        if variant not in VARIANTS:
            raise ValueError(f"decoupling must be one of {VARIANTS}, got {variant!r}")
        if nominal is not None and not isinstance(nominal, (ArmParameters, FlexibleArm)):
            raise ValueError(f"nominal must be ArmParameters, FlexibleArm or None, got {type(nominal).__name__}")
        self.variant = variant
        self.model = nominal_model(nominal)
        self.nominal = self.model.params
        #: Number of joints (the size of the joint block).
        self.n_links: int = self.model.n_links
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
        j = self.n_links                 # the joint block is q[:j]
        if self.variant != "reduced":    # the undeformed arm: delta = delta' = 0
            q, dq = q.copy(), dq.copy()
            q[:, j:] = 0.0
            dq[:, j:] = 0.0
        arm = self.model
        if self.variant == "rigid":
            return arm.mass_matrix(q, check=False)[:, :j, :j], arm.nonlinear_forces(q, dq, check=False)[:, :j]
        if q.shape[0] == 1:              # one state (the blocks): the same equations without the batch axis
            M, h = arm.reduced_dynamics(q[0], dq[0], check=False)
            M, h = M[None], h[None]
        elif self.variant == "reduced":
            M, h = arm.reduced_dynamics(q, dq, check=False)
        else:
            M = arm.reduced_inertia(q, check=False)
        return M, (h if self.variant == "reduced" else arm.nonlinear_forces(q, dq, check=False)[:, :j])

    def inertia(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """Joint inertia ``M`` used by the variant, shape (nb, n, n)."""
        return self._terms(q, dq)[0]

    def torque(self, q: np.ndarray, dq: np.ndarray, a: np.ndarray, rest: bool = False) -> np.ndarray:
        """Joint torques imposing joint accelerations `a` (nb, n) on the nominal arm.

        ``rest=True`` asserts ``q = q' = 0`` (one state), whose terms are memoized.
        """
        M, h = self._terms(q, dq, rest)
        return (M @ a[:, :, None])[:, :, 0] + h
