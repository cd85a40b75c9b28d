"""Computed-torque PD baseline: the SMC law with its switching term off.

Through the same nominal equivalent control as the sliding-mode laws::

    tau = M (theta_d'' - lambda e' - K s) + h,     s = e' + lambda e,

so the nominal joint error obeys ``e'' + (lambda + K) e' + lambda K e = 0``:
a PD loop with real poles at ``-lambda`` and ``-K`` (``K_p = lambda K``,
``K_d = lambda + K``). It is `flexctl.controllers.smc` with ``kc = 0`` (the
law is the same object, so it runs on the same C twin), named for what it is.
"""

from __future__ import annotations

from typing import Any

import control as ct

from ..model.params import ArmParameters
from ..blocks.controller import DEFAULT_TAU_MAX
from .smc import smc

__all__ = ["computed_torque"]


def computed_torque(nominal: ArmParameters | None = None, *, lam: Any = 5.0, K: Any = 10.0,
                    decoupling: str = "reduced", dt: float = 1e-3, midpoint: bool = True, name: str = "ctpd",
                    tau_max: Any = DEFAULT_TAU_MAX, backend: str = "python") -> ct.NonlinearIOSystem:
    """Computed-torque PD (poles at ``-lam`` and ``-K``) as a python-control block.

    Parameters
    ----------
    nominal : ArmParameters, optional
        The controller's model of the arm.
    lam, K : float or array_like, shape (n,)
        The two error-dynamics poles [1/s] (``lam > 0``, ``K >= 0``).
    decoupling, dt, midpoint, name, tau_max, backend
        As for `flexctl.controllers.smc`.

    Returns
    -------
    control.NonlinearIOSystem
        Outputs ``tau[0..n-1]`` and ``s[0..n-1]``; params ``<name>_lam``, ``<name>_K``, ...

    Examples
    --------
    >>> from flexctl.controllers import computed_torque
    >>> c = computed_torque(lam=20.0, K=40.0)
    >>> c.params["ctpd_kc"].tolist(), c.dt
    ([0.0, 0.0], 0.001)
    """
    return smc(nominal, lam=lam, K=K, kc=0.0, phi=0.0, decoupling=decoupling, dt=dt, midpoint=midpoint,
               name=name, tau_max=tau_max, backend=backend)
