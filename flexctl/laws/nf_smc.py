"""Neuro-fuzzy sliding-mode controller (NF-SMC), eqs. 28-40, corrected.

At acceleration level through the nominal equivalent control::

    tau = M (theta_d'' - lambda e' - K s + T Z(x) - k_f(s)) + h
    T'  = -gamma (s Z^T + nu T)

- ``Z(x)`` is the five-layer network of eqs. 28-35
  (`flexctl.controllers.neuro_fuzzy`); its inputs ``x`` default to the sliding
  variables (``inputs="s"``), or ``"e"`` / ``"de"``.
- ``T`` (2x9) is held as 18 controller states ``T[0] .. T[17]`` (row-major:
  ``T[9 k + j] = T_kj``). For n joints ``T`` is n x 3^n (``n 3^n`` states
  ``T[3^n k + j]``: 81 for three joints, 324 for four); every per-joint gain
  (lam, K, nu, spread, kf, phi_f, kappa) has shape (n,). ``nu >= 0`` is an
  optional sigma-modification leak (0 = the paper's eq. 37).
- ``k_f`` is the five-rule fuzzy gain (`flexctl.controllers.fuzzy_gain`),
  entering with a minus sign.
- Corrections to eq. 40: ``+B`` (here: ``+h`` and the ``M theta_d''``
  feedforward), ``+T Z`` instead of ``(1 + gamma) T Z``, ``-K s`` in place
  of ``-s``; ``M`` is the reduced inertia or the rigid block.

With ``f = -rho = T* Z + eps``: ``s' = -K s + (T - T*) Z - k_f(s) - eps`` and
``V = s^T s / 2 + tr(T~ T~^T)/(2 gamma)`` gives ``V' = -s^T K s - s^T (k_f + eps)``.
Units: s [rad/s], T Z and k_f [rad/s^2], gamma [1/s^2], K [1/s].
"""

from __future__ import annotations

from typing import Any

import numpy as np
import control as ct

from ..model.params import ArmParameters
from ..blocks.controller import DEFAULT_TAU_MAX, ControlLaw, controller_block
from ..native.codes import gain_layout
from .fuzzy_gain import DEFAULT_SINGLETONS, fuzzy_gain
from .gains import check_gain
from .neuro_fuzzy import NETWORK_INPUTS, n_rules, rule_features
from .sliding_surface import SurfaceState

__all__ = ["nf_smc", "NFSMCLaw"]


class NFSMCLaw(ControlLaw):
    """Batched NF-SMC law. Gains: lam, K, gamma, nu, spread, kf, phi_f, kappa. States T[0..n 3^n - 1]."""

    gain_names = gain_layout("NFSMCLaw")
    default_gains = {"lam": 5.0, "K": 10.0, "gamma": 50.0, "nu": 0.0, "spread": 0.5, "kf": 2.0,
                     "phi_f": 0.05, "kappa": 0.0}

    def __init__(self, nominal: Any = None, decoupling: str = "reduced", inputs: str = "s",
                 singletons: Any = DEFAULT_SINGLETONS, **gains: Any) -> None:
        if inputs not in NETWORK_INPUTS:
            raise ValueError(f"inputs must be one of {NETWORK_INPUTS}, got {inputs!r}")
        c = np.asarray(singletons, dtype=float)
        if c.shape != (5,) or not np.all(np.diff(c) >= 0) or not np.allclose(c, -c[::-1]):
            raise ValueError(f"singletons must be 5 odd, non-decreasing values, got {singletons!r}")
        self.inputs, self.singletons = inputs, c
        self._rest_cache: dict[tuple, np.ndarray] = {}
        super().__init__(nominal, decoupling, **gains)
        self.n_rules = n_rules(self.n_links)

    def make_state_names(self, n_links: int) -> tuple[str, ...]:
        """``T[0 .. n 3^n - 1]``: the weights T (n x 3^n), row-major."""
        return tuple(f"T[{i}]" for i in range(n_links * n_rules(n_links)))

    def validate(self, gains: dict[str, Any]) -> dict[str, Any]:
        g = {**self.default_gains, **gains}
        out = {k: check_gain(k, g[k], positive=k in ("lam", "spread", "phi_f"), n=self.n_links)
               for k in self.gain_names if k != "gamma"}
        gamma = np.asarray(g["gamma"], dtype=float)
        if gamma.ndim != 0 or not np.isfinite(gamma) or gamma < 0:
            raise ValueError(f"gamma must be a finite scalar >= 0, got {g['gamma']!r}")
        out["gamma"] = float(gamma)
        return out

    def _rest_features(self, x: np.ndarray, spread: np.ndarray) -> np.ndarray:
        """``Z(0)``, memoized per spread (python-control probes with zero inputs every step)."""
        key = (x.shape, spread.tobytes())
        if key not in self._rest_cache:
            self._rest_cache[key] = rule_features(x, spread)
        return self._rest_cache[key]

    def network_inputs(self, st: SurfaceState) -> np.ndarray:
        """The network inputs x (nb, n) selected by `inputs`."""
        return {"s": st.s, "e": st.e, "de": st.de}[self.inputs]

    def law(self, z, st: SurfaceState, sig, g):
        x = self.network_inputs(st)
        Z = self._rest_features(x, g["spread"]) if st.rest else rule_features(x, g["spread"])
        T = z.reshape(-1, self.n_links, self.n_rules)
        v = (T @ Z[:, :, None])[:, :, 0] - g["K"] * st.s
        if not st.rest:                                   # k_f(0) = 0: the rule base is odd
            v -= fuzzy_gain(st.s, g["kf"], g["phi_f"], self.singletons)
        dT = st.s[:, :, None] * Z[:, None, :]
        nu = g["nu"]
        if any(nu.tolist()):
            dT += nu[None, :, None] * T
        return v, (-g["gamma"] * dT).reshape(z.shape)


def nf_smc(nominal: ArmParameters | None = None, *, inputs: str = "s", decoupling: str = "reduced",
           singletons: Any = DEFAULT_SINGLETONS, dt: float = 1e-3, midpoint: bool = True, name: str = "nfsmc",
           tau_max: Any = DEFAULT_TAU_MAX, backend: str = "python", **gains: Any) -> ct.NonlinearIOSystem:
    """Neuro-fuzzy SMC as a python-control block.

    Parameters
    ----------
    nominal : ArmParameters, optional
        The controller's model of the arm (its equivalent control): n joints,
        any modes per link, either kinetic energy. Every per-joint gain has
        shape (n,); a scalar is used for every joint.
    inputs : {"s", "e", "de"}
        Network inputs x: sliding variables (default), joint errors, or joint
        velocity errors.
    decoupling : {"reduced", "rigid", "collocated"}
        Equivalent control used for decoupling.
    singletons : sequence of 5 floats
        Fuzzy-gain rule outputs NB..PB in units of ``kf``.
    dt : float
        The sample time Ts [s] of the sampled-data controller (default 1 ms,
        the paper's setting), or 0 for a continuous-time block; a continuous
        block with a hard sign (``phi = 0``) warns, since adaptive solvers
        stall on it (use ``dt > 0`` or a boundary layer ``phi > 0``).
    midpoint : bool
        Sampled-data only: evaluate the equivalent control at the mid-sample
        configuration ``q + (Ts/2) q'`` (see `flexctl.controllers.block`).
    name : str
        Block name and param prefix (``nfsmc_gamma``, ...).
    tau_max : float or array_like, shape (n,) or None
        Per-joint torque limit [N m] (actuator saturation, applied after the
        equivalent control); default `DEFAULT_TAU_MAX` = (2.0, 0.8) N m,
        about 2.5 times the peak torque of the paper's move (for n joints
        `flexctl.controllers.block.default_tau_max`); None = no limit.
    backend : {"python", "c"}
        Evaluate the law in Python (the specification) or by its C twin
        (``fmu/arm_control.c`` through `flexctl.engine`).
    **gains
        lam [1/s] (5), K [1/s] (10), gamma [1/s^2] (50, scalar), nu [-] (0,
        leak), spread (0.5, in the unit of x: centre of the P set), kf
        [rad/s^2] (2), phi_f [rad/s] (0.05, fuzzy universe), kappa (0).

    Returns
    -------
    control.NonlinearIOSystem
        States ``T[0..17]`` (``T[0 .. n 3^n - 1]`` for n joints); outputs
        ``tau[0..n-1]``, ``s[0..n-1]``.

    Raises
    ------
    ValueError
        For a bad gain (named), inputs or singletons, or dt < 0.

    Examples
    --------
    >>> from flexctl.controllers import nf_smc
    >>> c = nf_smc(gamma=20.0, dt=1e-3)
    >>> c.nstates, c.params["nfsmc_gamma"]
    (18, 20.0)
    >>> nf_smc(gamma=-1.0)
    Traceback (most recent call last):
    ...
    ValueError: gamma must be a finite scalar >= 0, got -1.0
    """
    law = NFSMCLaw(nominal, decoupling, inputs=inputs, singletons=singletons, tau_max=tau_max, **gains)
    return controller_block(law, name, dt, midpoint, backend)
