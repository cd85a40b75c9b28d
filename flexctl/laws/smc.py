"""Classic sliding-mode controller (eq. 20, corrected).

The paper's eq. 20, ``u = -mu - k_c sign(s)``, drops the feedforward ``B``
and cannot make ``V' < 0`` (see docs/errata-controllers.md). The corrected
law, written at acceleration level through the nominal equivalent control::

    tau = M (theta_d'' - lambda e' - K s - k_c sw(s)) + h

with ``sw = sign`` (``phi = 0``) or the boundary layer ``sat(s/phi)``, gives
``s' = -K s - k_c sw(s) + rho`` and reaches ``s = 0`` for ``k_c > |rho|``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import control as ct

from ..model.params import ArmParameters
from ..blocks.controller import DEFAULT_TAU_MAX, ControlLaw, controller_block
from ..native.codes import gain_layout
from .gains import check_gain
from .sliding_surface import SurfaceState, switch

__all__ = ["smc", "SMCLaw"]


class SMCLaw(ControlLaw):
    """Batched classic SMC law. Gains: lam [1/s], K [1/s], kc [rad/s^2], phi [rad/s], kappa [-]."""

    gain_names = gain_layout("SMCLaw")
    default_gains = {"lam": 5.0, "K": 0.0, "kc": 5.0, "phi": 0.0, "kappa": 0.0}

    def validate(self, gains: dict[str, Any]) -> dict[str, Any]:
        g = {**self.default_gains, **gains}
        n = self.n_links
        return {"lam": check_gain("lam", g["lam"], positive=True, n=n), "K": check_gain("K", g["K"], n=n),
                "kc": check_gain("kc", g["kc"], n=n), "phi": check_gain("phi", g["phi"], n=n),
                "kappa": check_gain("kappa", g["kappa"], n=n)}

    def hard_switch(self, g: dict[str, Any]) -> bool:
        return bool(np.any((g["phi"] <= 0) & (g["kc"] > 0)))

    def law(self, z, st: SurfaceState, sig, g):
        v = -g["K"] * st.s - g["kc"] * switch(st.s, g["phi"])
        return v, np.zeros((st.s.shape[0], 0))


def smc(nominal: ArmParameters | None = None, *, lam: Any = 5.0, K: Any = 0.0, kc: Any = 5.0,
        phi: Any = 0.0, kappa: Any = 0.0, decoupling: str = "reduced", dt: float = 1e-3, midpoint: bool = True,
        name: str = "smc", tau_max: Any = DEFAULT_TAU_MAX, backend: str = "python") -> ct.NonlinearIOSystem:
    """Classic SMC (eq. 20, corrected) as a python-control block.

    Parameters
    ----------
    nominal : ArmParameters, optional
        The controller's model of the arm (its equivalent control): n joints,
        any modes per link, either kinetic energy. Every per-joint gain has
        shape (n,); a scalar is used for every joint.
    lam : float or array_like, shape (n,)
        Surface slope lambda [1/s], > 0.
    K : float or array_like, shape (n,)
        Linear reaching gain [1/s], >= 0.
    kc : float or array_like, shape (n,)
        Switching gain [rad/s^2], >= 0; must exceed the perturbation ``|rho|``.
    phi : float or array_like, shape (n,)
        Boundary layer [rad/s]; 0 = hard sign.
    kappa : float or array_like, shape (n,)
        Elastic surface weight [-] (0 = the paper's joint surface).
    decoupling : {"reduced", "rigid", "collocated"}
        Equivalent control (see `flexctl.controllers.equivalent_control`).
    dt : float
        The sample time Ts [s] of the sampled-data controller (default 1 ms,
        the paper's setting), or 0 for a continuous-time block; a continuous
        block with a hard sign (``phi = 0``) warns, since adaptive solvers
        stall on it (use ``dt > 0`` or a boundary layer ``phi > 0``).
    midpoint : bool
        Sampled-data only: evaluate the equivalent control at the mid-sample
        configuration ``q + (Ts/2) q'`` (see `flexctl.controllers.block`).
    name : str
        Block name and param prefix (``smc_lam``, ``smc_kc``, ...).
    tau_max : float or array_like, shape (n,) or None
        Per-joint torque limit [N m] (actuator saturation, applied after the
        equivalent control); default `DEFAULT_TAU_MAX` = (2.0, 0.8) N m,
        about 2.5 times the peak torque of the paper's move (for n joints
        `flexctl.controllers.block.default_tau_max`); None = no limit.
    backend : {"python", "c"}
        Evaluate the law in Python (the specification) or by its C twin
        (``fmu/arm_control.c`` through `flexctl.engine`).

    Returns
    -------
    control.NonlinearIOSystem
        Static block; outputs ``tau[0..n-1]`` [N m] and ``s[0..n-1]`` [rad/s].

    Raises
    ------
    ValueError
        For a negative gain, a bad shape or NaN (naming the gain), or dt < 0.

    Examples
    --------
    >>> import numpy as np
    >>> from flexctl.controllers import smc
    >>> c = smc(kc=2.0, phi=0.05, dt=1e-3)
    >>> c.output_labels, c.isdtime(strict=True)
    (['tau[0]', 'tau[1]', 's[0]', 's[1]'], True)
    >>> sorted(c.params)[:3]
    ['smc_K', 'smc_kappa', 'smc_kc']
    >>> smc(kc=-1.0)
    Traceback (most recent call last):
    ...
    ValueError: kc must be >= 0, got [-1. -1.]
    """
    law = SMCLaw(nominal, decoupling, tau_max=tau_max, lam=lam, K=K, kc=kc, phi=phi, kappa=kappa)
    return controller_block(law, name, dt, midpoint, backend)
