"""Super-twisting controller (STA), eqs. 7-15 of the paper, per joint.

Decouple first, then run a scalar STA on each sliding variable::

    tau = M (theta_d'' - lambda e' + v) + h       =>   s' = v + rho

``form="simplified"`` (eqs. 14-15)::

    v = -k1 |s|^(1/2) sw(s) + z,     z' = -k2 sw(s)

``form="saturated"`` (eqs. 7-11, Levant 1993) acts on the normalized control
``u = v / v_max`` (the "1" of eqs. 8-9 is a normalized bound, not 1 rad/s^2)::

    u = u1 + u2
    u2 = -lam_u min(|s|, s0)^rho sw(s)                        (eqs. 10-11)
    u1' = -u  if |u| > 1,   -W sw(s)  otherwise               (eqs. 8-9)

``sw = sign`` for ``phi = 0``, else ``sat(s/phi)`` (smooth enough for
`control.linearize`). Units: s [rad/s], v [rad/s^2], k1
[(rad/s^2)/(rad/s)^(1/2)], k2 [rad/s^3]; W [1/s] and lam_u
[(rad/s)^-rho] act on the dimensionless u.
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

__all__ = ["super_twisting", "STALaw", "SaturatedSTALaw", "FORMS"]

FORMS = ("simplified", "saturated")


class STALaw(ControlLaw):
    """Simplified STA (eqs. 14-15). Gains: lam, k1, k2, phi, kappa. States z[0..n-1]."""

    gain_names = gain_layout("STALaw")
    default_gains = {"lam": 5.0, "k1": 15.0, "k2": 110.0, "phi": 0.0, "kappa": 0.0}
    state_vectors = ("z",)

    def validate(self, gains: dict[str, Any]) -> dict[str, Any]:
        g = {**self.default_gains, **gains}
        return {k: check_gain(k, g[k], positive=(k == "lam"), n=self.n_links) for k in self.gain_names}

    def hard_switch(self, g: dict[str, Any]) -> bool:
        return bool(np.any(g["phi"] <= 0))

    def law(self, z, st: SurfaceState, sig, g):
        sw = switch(st.s, g["phi"])
        return -g["k1"] * np.sqrt(np.abs(st.s)) * sw + z, -g["k2"] * sw


class SaturatedSTALaw(ControlLaw):
    """Saturated STA (eqs. 7-11). Gains: lam, W, lam_u, rho, s0, v_max, phi, kappa. States u1[0..n-1]."""

    gain_names = gain_layout("SaturatedSTALaw")
    default_gains = {"lam": 5.0, "W": 1.1, "lam_u": 1.5, "rho": 0.5, "s0": 1.0, "v_max": 100.0,
                     "phi": 0.0, "kappa": 0.0}
    state_vectors = ("u1",)

    def validate(self, gains: dict[str, Any]) -> dict[str, Any]:
        g = {**self.default_gains, **gains}
        out = {k: check_gain(k, g[k], positive=k in ("lam", "s0", "v_max"), n=self.n_links)
               for k in self.gain_names}
        if np.any(out["rho"] > 1) or np.any(out["rho"] <= 0):
            raise ValueError(f"rho must be in (0, 1], got {out['rho']}")
        return out

    def hard_switch(self, g: dict[str, Any]) -> bool:
        return bool(np.any(g["phi"] <= 0))

    def law(self, z, st: SurfaceState, sig, g):
        sw = switch(st.s, g["phi"])
        u = z - g["lam_u"] * np.minimum(np.abs(st.s), g["s0"]) ** g["rho"] * sw
        rate = np.where(np.abs(u) > 1.0, -u, -g["W"] * sw)
        return g["v_max"] * u, rate


def super_twisting(nominal: ArmParameters | None = None, *, form: str = "simplified",
                   decoupling: str = "reduced", dt: float = 1e-3, midpoint: bool = True, name: str = "sta",
                   tau_max: Any = DEFAULT_TAU_MAX, backend: str = "python", **gains: Any) -> ct.NonlinearIOSystem:
    """Super-twisting controller as a python-control block.

    Parameters
    ----------
    nominal : ArmParameters, optional
        The controller's model of the arm (its equivalent control): n joints,
        any modes per link, either kinetic energy. Every per-joint gain has
        shape (n,); a scalar is used for every joint.
    form : {"simplified", "saturated"}
        Eqs. 14-15 (states ``z[0..n-1]``) or eqs. 7-11 (states ``u1[0..n-1]``).
    decoupling : {"reduced", "rigid", "collocated"}
        Equivalent control used for decoupling.
    dt : float
        The sample time Ts [s] of the sampled-data controller (default 1 ms,
        the paper's setting), or 0 for a continuous-time block; a continuous
        block with a hard sign (``phi = 0``) warns, since adaptive solvers
        stall on it (use ``dt > 0`` or a boundary layer ``phi > 0``).
    midpoint : bool
        Sampled-data only: evaluate the equivalent control at the mid-sample
        configuration ``q + (Ts/2) q'`` (see `flexctl.controllers.block`).
    name : str
        Block name and param prefix.
    tau_max : float or array_like, shape (n,) or None
        Per-joint torque limit [N m] (actuator saturation, applied after the
        equivalent control); default `DEFAULT_TAU_MAX` = (2.0, 0.8) N m,
        about 2.5 times the peak torque of the paper's move (for n joints
        `flexctl.controllers.block.default_tau_max`); None = no limit.
    backend : {"python", "c"}
        Evaluate the law in Python (the specification) or by its C twin
        (``fmu/arm_control.c`` through `flexctl.engine`).
    **gains
        ``simplified``: lam [1/s] (default 5), k1 (15), k2 [rad/s^3] (110),
        phi [rad/s] (0 = hard sign), kappa (0). Use
        `flexctl.controllers.levant_gains` for k1, k2 (defaults: L = 100).
        ``saturated``: lam, W (1.1), lam_u (1.5), rho (0.5), s0 [rad/s] (1),
        v_max [rad/s^2] (100), phi, kappa; see `sta_bound_gains`.

    Returns
    -------
    control.NonlinearIOSystem
        Outputs ``tau[0..n-1]`` and ``s[0..n-1]``.

    Raises
    ------
    ValueError
        For an unknown form or gain, a negative gain, or dt < 0.

    Examples
    --------
    >>> from flexctl.controllers import super_twisting, levant_gains
    >>> k1, k2 = levant_gains(50.0)
    >>> c = super_twisting(k1=k1, k2=k2, phi=0.01)
    >>> c.state_labels, c.params["sta_k2"].tolist()
    (['z[0]', 'z[1]'], [55.00000000000001, 55.00000000000001])
    >>> super_twisting(form="saturated", dt=1e-3).state_labels
    ['u1[0]', 'u1[1]']
    """
    if form not in FORMS:
        raise ValueError(f"form must be one of {FORMS}, got {form!r}")
    cls = STALaw if form == "simplified" else SaturatedSTALaw
    return controller_block(cls(nominal, decoupling, tau_max=tau_max, **gains), name, dt, midpoint, backend)
