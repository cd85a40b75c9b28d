"""Stability margins of the sampled-data loop at the end of the move, by python-control.

At the end of the eq. 41 move the reference is constant (``theta_d =
theta_F``, rates zero) and the arm is at rest, undeformed: a planar arm
without gravity has its equilibrium at ``q = [theta_F, 0]``, ``q' = 0``, with
zero torque. Around that point the discrete closed loop of a sampled-data
controller (its own ``dt = Ts``) and the zero-order-hold plant of the *true*
arm (`flexctl.loops.zoh_plant`) is linear::

    x_{k+1} - x_eq = A (x_k - x_eq),      x = [plant states, controller states]

and the end point is asymptotically stable iff the spectral radius ``rho =
max |eig(A)|`` is below 1; a perturbation grows or decays like
``exp(sigma t)`` with ``sigma = ln(rho) / Ts``. The controller keeps its
*nominal* model, so mismatch (payload, stiffness) shows in ``rho``.

- `sampled_loop`: the interconnect (controller + ZOH plant of the true arm);
- `end_equilibrium`: the equilibrium, controller states found by
  `control.find_operating_point` and checked by one update step;
- `linearized_loop`: ``control.linearize(..., copy_names=True)`` at it (the
  mean of the forward and the backward difference, i.e. a central difference;
  python-control's forward difference alone errs by ``eps`` times the
  curvature of the update, which is of the order of the margins here);
- `loop_eigen` / `spectral_radius`: the leading eigenvalue, its growth rate,
  frequency and the elastic mode it belongs to;
- `margin_map`: ``rho`` over a grid of payload and EI factors, with `.plot()`.

Any controller block with the flexctl controller interface (inputs of
`flexctl.controllers.block.controller_inputs`, outputs ``tau[0..1]``, a
sample time) can be analysed, a user's own included. The laws must be smooth
at the equilibrium: a hard sign (``phi = 0``) has no linearization (use the
boundary-layer form, inside its layer), nor have the NF-SMC's triangular
memberships at ``s = 0``.

An eigenvalue at exactly 1 whose eigenvector is itself an equilibrium
(``A v = v``) belongs to a family of end points, not to an instability (the
composite SMC's ``theta_f`` offset: any ``theta = theta_F + c``, ``theta_f =
c`` is at rest). Those directions are set aside and counted (`LoopEigen.n_neutral`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np
import control as ct

from ..model.arm import FlexibleArm
from ..model.params import ArmParameters

__all__ = ["sampled_loop", "end_equilibrium", "linearized_loop", "LoopEigen", "loop_eigen", "spectral_radius",
           "MarginMap", "margin_map", "REFERENCE_INPUTS"]

#: Inputs of `sampled_loop`: the reference the controller sees and the joint disturbance.
REFERENCE_INPUTS = tuple(f"{b}[{i}]" for b in ("theta_d", "dtheta_d", "ddtheta_d", "d") for i in range(2))

#: Tolerance on ``|x_{k+1} - x_k|`` (one update step) of an equilibrium.
EQUILIBRIUM_TOL = 1e-10


def _check_controller(controller: Any) -> ct.NonlinearIOSystem:
    if not isinstance(controller, ct.NonlinearIOSystem):
        raise ValueError(f"controller must be a control.NonlinearIOSystem block, got {type(controller).__name__}")
    if not controller.isdtime(strict=True):
        raise ValueError(f"controller must be sampled-data (dt = Ts > 0), got dt = {controller.dt!r}")
    missing = [n for n in ("tau[0]", "tau[1]") if n not in controller.output_labels]
    if missing:
        raise ValueError(f"controller outputs must include tau[0], tau[1]; missing {missing}")
    return controller


def _nominal(controller: ct.NonlinearIOSystem) -> ArmParameters:
    law = getattr(controller, "law", None)
    model = getattr(law, "model", None)
    return model.params if model is not None else ArmParameters()


def _true_params(arm: Any, controller: ct.NonlinearIOSystem) -> ArmParameters:
    if arm is None:
        return _nominal(controller)
    if isinstance(arm, FlexibleArm):
        return arm.params
    if isinstance(arm, ArmParameters):
        return arm
    raise ValueError(f"arm must be ArmParameters, FlexibleArm or None, got {type(arm).__name__}")


def _check_theta(thetaF: Any) -> np.ndarray:
    from ..signals.reference import per_joint

    return per_joint("thetaF", thetaF)


def sampled_loop(controller: ct.NonlinearIOSystem, arm: ArmParameters | FlexibleArm | None = None,
                 substeps: int = 1) -> ct.InterconnectedSystem:
    """The discrete closed loop: `controller` on the ZOH plant of the true `arm`.

    Parameters
    ----------
    controller : control.NonlinearIOSystem
        A sampled-data controller block (flexctl's or a user's own with the
        same signal names); it keeps its own nominal model.
    arm : ArmParameters or FlexibleArm, optional
        The true plant (default: the controller's nominal model, or the
        default arm for a block without a flexctl law).
    substeps : int
        RK4 substeps of the ZOH plant per sample.

    Returns
    -------
    control.InterconnectedSystem
        ``dt = Ts``; inputs `REFERENCE_INPUTS` (the reference is an input,
        held constant at the end of the move); outputs the plant outputs and
        ``tau[0..1]``; states the controller's (``<name>_z[0]``, ...), then
        the plant's (``arm_theta[0]``, ...).

    Examples
    --------
    >>> from flexctl.controllers import computed_torque
    >>> from flexctl.margins import sampled_loop
    >>> loop = sampled_loop(computed_torque())
    >>> loop.dt, loop.nstates, loop.input_labels[:2]
    (0.001, 12, ['theta_d[0]', 'theta_d[1]'])
    """
    from ..sim.loops import zoh_plant
    from ..blocks.plant import arm_plant

    controller = _check_controller(controller)
    true = _true_params(arm, controller)
    plant = zoh_plant(arm_plant(true), controller.dt, substeps)
    missing = [n for n in controller.input_labels
               if n not in plant.output_labels and n not in REFERENCE_INPUTS]
    if missing:
        raise ValueError(f"controller inputs {missing} are neither plant outputs nor reference inputs")
    outputs = list(plant.output_labels) + ["tau[0]", "tau[1]"]
    return ct.interconnect([controller, plant], inputs=list(REFERENCE_INPUTS), outputs=outputs,
                           name="sampled_loop", check_unused=False)


def end_equilibrium(loop: ct.InterconnectedSystem, thetaF: Any = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """Equilibrium of `sampled_loop` at the end of the move, checked by one update step.

    The plant is at rest at ``theta_F`` (deflections and rates zero); the
    controller states start from zero and are solved for by
    `control.find_operating_point` with the plant states and the inputs
    (``theta_d = theta_F``, rates and disturbance zero) held.

    Returns
    -------
    x_eq, u_eq : ndarray
        State and input of the equilibrium.

    Raises
    ------
    ValueError
        If no equilibrium is found there (``|x_{k+1} - x_k| > EQUILIBRIUM_TOL``).

    Examples
    --------
    >>> from flexctl.controllers import super_twisting
    >>> from flexctl.margins import sampled_loop, end_equilibrium
    >>> loop = sampled_loop(super_twisting(phi=0.01))
    >>> x, u = end_equilibrium(loop, 0.5)
    >>> dict(zip(loop.state_labels, x.tolist()))["arm_theta[1]"], loop.state_labels[:2], x[:2].tolist()
    (0.5, ['sta_z[0]', 'sta_z[1]'], [0.0, 0.0])
    """
    th = _check_theta(thetaF)
    labels = loop.state_labels
    plant_idx = [i for i, n in enumerate(labels) if n.startswith("arm_")]
    x0 = np.zeros(loop.nstates)
    for j in range(2):
        x0[labels.index(f"arm_theta[{j}]")] = th[j]
    u0 = np.zeros(loop.ninputs)
    u0[:2] = th
    x = x0
    if len(plant_idx) < loop.nstates and _step_error(loop, x0, u0) > EQUILIBRIUM_TOL:
        x = np.asarray(ct.find_operating_point(loop, x0, u0, state_indices=plant_idx).states, dtype=float)
    err = _step_error(loop, x, u0)
    if not err <= EQUILIBRIUM_TOL:
        raise ValueError(f"no equilibrium at theta_F = {th.tolist()}: one update step moves the state by {err:.3g}")
    return x, u0


def _step_error(loop: ct.InterconnectedSystem, x: np.ndarray, u: np.ndarray) -> float:
    return float(np.abs(loop.dynamics(0.0, x, u) - x).max())


def linearized_loop(controller: ct.NonlinearIOSystem, arm: ArmParameters | FlexibleArm | None = None,
                    thetaF: Any = 0.5, eps: float = 1e-6, substeps: int = 1) -> ct.StateSpace:
    """The sampled-data loop linearized at the end of the move, with its signal names.

    ``control.linearize(loop, x_eq, u_eq, copy_names=True)`` with steps
    ``+eps`` and ``-eps``, averaged (a central difference).

    Parameters
    ----------
    controller : control.NonlinearIOSystem
        Sampled-data controller block (smooth at the equilibrium).
    arm : ArmParameters or FlexibleArm, optional
        The true plant (default: the controller's nominal model).
    thetaF : float or array_like, shape (2,)
        End point of the move [rad].
    eps : float
        Difference step, > 0.
    substeps : int
        RK4 substeps of the ZOH plant.

    Returns
    -------
    control.StateSpace
        Discrete (``dt = Ts``), states/inputs/outputs named as `sampled_loop`'s.

    Examples
    --------
    >>> from flexctl.controllers import computed_torque
    >>> from flexctl.margins import linearized_loop
    >>> lin = linearized_loop(computed_torque())
    >>> lin.dt, lin.state_labels[:2], lin.nstates
    (0.001, ['arm_theta[0]', 'arm_theta[1]'], 12)
    """
    if isinstance(eps, bool) or not isinstance(eps, (int, float)) or not np.isfinite(eps) or eps <= 0:
        raise ValueError(f"eps must be a finite step > 0, got {eps!r}")
    loop = sampled_loop(controller, arm, substeps)
    x, u = end_equilibrium(loop, thetaF)
    fwd = ct.linearize(loop, x, u, eps=eps, copy_names=True)
    bwd = ct.linearize(loop, x, u, eps=-eps)
    return ct.ss((fwd.A + bwd.A) / 2, (fwd.B + bwd.B) / 2, (fwd.C + bwd.C) / 2, (fwd.D + bwd.D) / 2, fwd.dt,
                 states=fwd.state_labels, inputs=fwd.input_labels, outputs=fwd.output_labels,
                 name=f"{controller.name}_loop_linearized")


@dataclass(frozen=True)
class LoopEigen:
    """The leading eigenvalue of a linearized loop and what it belongs to.

    Attributes
    ----------
    rho : float
        Spectral radius (neutral equilibrium directions set aside).
    eigenvalue : complex
        The eigenvalue of largest modulus (upper half plane of a pair).
    growth : float
        ``ln(rho) / Ts`` [1/s]: > 0 grows, < 0 decays.
    frequency_hz : float
        ``|arg(eigenvalue)| / (2 pi Ts)`` [Hz].
    mode : int
        Locked-joint mode of the true arm (at ``theta_F[1]``, index from 0)
        carrying the largest share of the eigenvector's elastic energy; -1 if
        the eigenvector has no elastic part (joints or controller states).
    mode_hz : float
        Its natural frequency [Hz] (NaN if ``mode == -1``).
    mode_share : float
        Its share of the elastic energy of the eigenvector, in [0, 1].
    n_neutral : int
        Equilibrium directions (``A v = v``) set aside.
    eigenvalues : ndarray
        All the other eigenvalues, by decreasing modulus.
    """

    rho: float
    eigenvalue: complex
    growth: float
    frequency_hz: float
    mode: int
    mode_hz: float
    mode_share: float
    n_neutral: int
    eigenvalues: np.ndarray = field(repr=False)

    def describe(self) -> str:
        """One line: rho, growth, frequency and mode."""
        where = "no elastic part" if self.mode < 0 else (
            f"locked-joint mode {self.mode} ({self.mode_hz:.3g} Hz, {100 * self.mode_share:.0f} %)")
        return (f"rho = {self.rho:.7f} (growth {self.growth:+.4g} 1/s), eigenvalue at {self.frequency_hz:.3g} Hz, "
                f"{where}")


def _neutral_basis(A: np.ndarray, tol: float) -> np.ndarray:
    """Orthonormal basis of the equilibrium directions ``(A - I) v = 0`` (columns)."""
    _, sv, vh = np.linalg.svd(A - np.eye(A.shape[0]))
    return vh[sv <= tol].conj().T


def loop_eigen(lin: ct.StateSpace, arm: ArmParameters | FlexibleArm | None = None, thetaF: Any = 0.5,
               neutral_tol: float = 1e-7) -> LoopEigen:
    """Leading eigenvalue of a `linearized_loop` and the elastic mode it belongs to.

    Parameters
    ----------
    lin : control.StateSpace
        From `linearized_loop` (discrete; states named ``arm_theta[0]`` ...).
    arm : ArmParameters or FlexibleArm, optional
        The true plant of `lin`, for the locked-joint modes (default arm).
    thetaF : float or array_like, shape (2,)
        End point [rad] (the elbow angle of the modes).
    neutral_tol : float
        Singular values of ``A - I`` below it mark equilibrium directions.

    Examples
    --------
    >>> from flexctl.controllers import computed_torque
    >>> from flexctl.margins import linearized_loop, loop_eigen
    >>> e = loop_eigen(linearized_loop(computed_torque()))
    >>> bool(e.rho < 1), e.mode, round(e.mode_hz, 2)
    (True, 0, 0.44)
    """
    from .modal import linear_matrices

    if not isinstance(lin, ct.StateSpace) or not lin.isdtime(strict=True):
        raise ValueError(f"lin must be a discrete control.StateSpace (from linearized_loop), got {lin!r}")
    A, Ts = np.asarray(lin.A), float(lin.dt)
    T = _neutral_basis(A, neutral_tol)
    if T.shape[1]:
        _, _, vh = np.linalg.svd(T.conj().T)
        W = vh[T.shape[1]:].conj().T                   # orthonormal complement of the neutral directions
        Ar = W.conj().T @ A @ W
    else:
        W, Ar = np.eye(A.shape[0]), A
    ev, vec = np.linalg.eig(Ar)
    order = np.argsort(-np.abs(ev) - 1e-12 * np.sign(ev.imag))   # a pair: the upper half plane first
    ev, vec = ev[order], vec[:, order]
    lead, v = complex(ev[0]), W @ vec[:, 0]
    rho = float(abs(lead))
    mode, mode_hz, share = _elastic_mode(v, lin.state_labels, arm, _check_theta(thetaF), linear_matrices)
    return LoopEigen(rho, lead, float(np.log(rho) / Ts), float(abs(np.angle(lead)) / (2 * np.pi * Ts)), mode,
                     mode_hz, share, T.shape[1], ev[1:])


def _elastic_mode(v: np.ndarray, labels: Sequence[str], arm: Any, th: np.ndarray, linear_matrices: Any
                  ) -> tuple[int, float, float]:
    """Locked-joint mode with the largest share of the eigenvector's elastic potential energy."""
    import scipy.linalg as sla

    a = arm if isinstance(arm, FlexibleArm) else FlexibleArm(arm if arm is not None else ArmParameters())
    nd = a.n_delta
    idx = [labels.index(f"arm_delta[{j}]") for j in range(nd)]
    M, _, K = linear_matrices(a, float(th[1]))
    Bdd, Kdd = M[2:, 2:], K[2:, 2:]
    lam, Phi = sla.eigh(Kdd, Bdd)                       # mass-normalized locked-joint modes
    eta = Phi.T @ Bdd @ v[idx]
    energy = lam * np.abs(eta) ** 2
    jdx = [labels.index(f"arm_theta[{j}]") for j in range(2)]
    scale = np.abs(v[jdx]).max() * np.sqrt(np.abs(K).max()) + np.sqrt(energy.sum())
    if energy.sum() <= (1e-6 * scale) ** 2 or scale == 0:
        return -1, float("nan"), 0.0
    i = int(np.argmax(energy))
    return i, float(np.sqrt(lam[i]) / (2 * np.pi)), float(energy[i] / energy.sum())


def spectral_radius(controller: ct.NonlinearIOSystem, arm: ArmParameters | FlexibleArm | None = None,
                    thetaF: Any = 0.5, eps: float = 1e-6) -> float:
    """Spectral radius of the linearized sampled-data loop at the end of the move.

    Examples
    --------
    >>> from flexctl import ArmParameters
    >>> from flexctl.controllers import computed_torque
    >>> from flexctl.margins import spectral_radius
    >>> pd = computed_torque(lam=5.0, K=10.0)
    >>> bool(spectral_radius(pd) < 1), bool(spectral_radius(pd, ArmParameters(EI1=0.95, EI2=0.95)) > 1)
    (True, True)
    """
    true = _true_params(arm, controller)
    return loop_eigen(linearized_loop(controller, true, thetaF, eps), true, thetaF).rho


@dataclass(frozen=True)
class MarginMap:
    """Spectral radius of the end-of-move loop over payload and EI factors.

    Arrays are (n_payload, n_ei): row ``i`` is ``payload_factors[i]``, column
    ``j`` is ``ei_factors[j]``.

    Attributes
    ----------
    controller : str
        The controller block's name.
    Ts : float
        Sample time [s].
    payload_factors, ei_factors : ndarray
        True payload mass and EI (both links) over the base plant's [-].
    rho : ndarray
        Spectral radius.
    growth : ndarray
        ``ln(rho) / Ts`` [1/s].
    eigenvalue : ndarray (complex)
        The eigenvalue of largest modulus.
    frequency_hz : ndarray
        Its frequency [Hz].
    mode, mode_hz : ndarray
        The locked-joint mode of its eigenvector (-1: none) and that mode's frequency [Hz].
    base : ArmParameters
        The plant the factors scale (payload ``mp`` and ``EI1``, ``EI2``).
    """

    controller: str
    Ts: float
    payload_factors: np.ndarray
    ei_factors: np.ndarray
    rho: np.ndarray
    growth: np.ndarray
    eigenvalue: np.ndarray
    frequency_hz: np.ndarray
    mode: np.ndarray
    mode_hz: np.ndarray
    base: ArmParameters = field(repr=False)

    @property
    def stable(self) -> np.ndarray:
        """Boolean grid: ``rho < 1``."""
        return self.rho < 1.0

    def worst(self) -> tuple[float, float, float]:
        """``(payload factor, EI factor, rho)`` of the largest rho on the grid."""
        i, j = np.unravel_index(np.argmax(self.rho), self.rho.shape)
        return float(self.payload_factors[i]), float(self.ei_factors[j]), float(self.rho[i, j])

    def plot(self, ax: Any = None, title: str | None = None) -> Any:
        """Heat map of rho with the rho = 1 line; returns the figure.

        Examples
        --------
        >>> from flexctl.controllers import computed_torque
        >>> from flexctl.margins import margin_map
        >>> m = margin_map(computed_torque(), [0.5, 1.5], [0.9, 1.1])
        >>> fig = m.plot()
        >>> fig.axes[0].get_xlabel()
        'EI factor, both links (EI / EI$_{nom}$) [-]'
        """
        import matplotlib.pyplot as plt
        from matplotlib.colors import TwoSlopeNorm

        fig = ax.figure if ax is not None else plt.figure(figsize=(6.4, 4.2))
        ax = ax if ax is not None else fig.add_subplot(111)
        lo, hi = float(self.rho.min()), float(self.rho.max())
        span = max(1.0 - lo, hi - 1.0, 1e-6)
        norm = TwoSlopeNorm(vcenter=1.0, vmin=min(lo, 1.0 - 1e-9 * span) if lo < 1 else 1.0 - span,
                            vmax=max(hi, 1.0 + 1e-9 * span) if hi > 1 else 1.0 + span)
        mesh = ax.pcolormesh(self.ei_factors, self.payload_factors, self.rho, cmap="RdBu_r", norm=norm,
                             shading="nearest")
        if lo < 1.0 < hi and min(self.rho.shape) >= 2:
            ax.contour(self.ei_factors, self.payload_factors, self.rho, levels=[1.0], colors="k", linewidths=2)
        bar = fig.colorbar(mesh, ax=ax)
        bar.formatter.set_useOffset(False)
        bar.update_ticks()
        bar.set_label(r"spectral radius $\rho$ [-] (1 = stability limit)")
        pw, ew, rw = self.worst()
        i, j = np.unravel_index(np.argmax(self.rho), self.rho.shape)
        what = "no elastic part" if self.mode[i, j] < 0 else f"mode {self.mode[i, j]} ({self.mode_hz[i, j]:.2g} Hz)"
        ax.plot([ew], [pw], "kx")
        low = pw <= float(np.median(self.payload_factors))
        right = ew > float(np.median(self.ei_factors))
        ax.annotate(f"max: {self.growth[i, j]:+.3g} 1/s at {self.frequency_hz[i, j]:.2g} Hz,\n{what}",
                    (ew, pw), textcoords="offset points", xytext=(-6 if right else 6, 8 if low else -22),
                    ha="right" if right else "left", fontsize=7,
                    bbox={"boxstyle": "round", "fc": "white", "alpha": 0.7, "lw": 0})
        ax.set_xlabel("EI factor, both links (EI / EI$_{nom}$) [-]")
        ax.set_ylabel("payload factor (m$_p$ / m$_{p,nom}$) [-]")
        ax.set_title(title or f"{self.controller}: end-of-move loop, Ts = {1e3 * self.Ts:g} ms "
                     f"(black line: $\\rho$ = 1)", fontsize=9)
        fig.tight_layout()
        return fig


def _factors(name: str, values: Any) -> np.ndarray:
    try:
        arr = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a sequence of positive numbers, got {values!r}") from None
    if arr.ndim != 1 or arr.size == 0:
        raise ValueError(f"{name} must be a non-empty 1-D sequence, got shape {arr.shape}")
    bad = ~np.isfinite(arr) | (arr <= 0)
    if bad.any():
        raise ValueError(f"{name} must be finite and > 0, got {float(arr[bad][0])!r}")
    return arr


def margin_map(controller: ct.NonlinearIOSystem, payload_factors: Sequence[float], ei_factors: Sequence[float],
               base: ArmParameters | None = None, thetaF: Any = 0.5, eps: float = 1e-6) -> MarginMap:
    """Spectral radius of the end-of-move loop over true payload and EI factors.

    For each pair the true plant is `base` with ``mp`` times the payload
    factor and ``EI1``, ``EI2`` times the EI factor; the controller keeps its
    own nominal model. Each point is one `linearized_loop` (about 50 ms).

    Parameters
    ----------
    controller : control.NonlinearIOSystem
        A sampled-data controller block, flexctl's or a user's own.
    payload_factors, ei_factors : sequence of float
        Factors (> 0) on the base payload mass and on both links' EI.
    base : ArmParameters, optional
        The plant being scaled (default: the controller's nominal model).
        Change it to map around, e.g., other hub inertias or friction.
    thetaF : float or array_like, shape (2,)
        End point of the move [rad].
    eps : float
        Difference step of the linearization.

    Returns
    -------
    MarginMap

    Raises
    ------
    ValueError
        For empty, non-finite or non-positive factors (naming them), or a
        controller that is not a sampled-data block.

    Examples
    --------
    >>> from flexctl.controllers import computed_torque
    >>> from flexctl.margins import margin_map
    >>> m = margin_map(computed_torque(lam=5.0, K=10.0), [1.0], [0.95, 1.0, 1.05])
    >>> m.rho.shape, m.stable.tolist()
    ((1, 3), [[False, True, True]])
    >>> margin_map(computed_torque(), [1.0], [0.0])
    Traceback (most recent call last):
    ...
    ValueError: ei_factors must be finite and > 0, got 0.0
    """
    controller = _check_controller(controller)
    pf, ef = _factors("payload_factors", payload_factors), _factors("ei_factors", ei_factors)
    base = _true_params(base, controller)
    shape = (pf.size, ef.size)
    out = {k: np.empty(shape) for k in ("rho", "growth", "frequency_hz", "mode_hz")}
    ev, mode = np.empty(shape, dtype=complex), np.empty(shape, dtype=int)
    for i, p in enumerate(pf):
        for j, e in enumerate(ef):
            true = base.replace(mp=base.mp * p, EI1=base.EI1 * e, EI2=base.EI2 * e)
            res = loop_eigen(linearized_loop(controller, true, thetaF, eps), true, thetaF)
            out["rho"][i, j], out["growth"][i, j] = res.rho, res.growth
            out["frequency_hz"][i, j], out["mode_hz"][i, j] = res.frequency_hz, res.mode_hz
            ev[i, j], mode[i, j] = res.eigenvalue, res.mode
    return MarginMap(controller.name, float(controller.dt), pf, ef, out["rho"], out["growth"], ev,
                     out["frequency_hz"], mode, out["mode_hz"], base)
