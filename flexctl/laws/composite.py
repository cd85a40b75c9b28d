"""Composite (two-time-scale) sliding-mode control: a slow joint STA plus a fast modal-damping loop.

Singular perturbation (Siciliano & Book 1988) splits the arm into a slow,
rigid subsystem (the joints) and a fast, elastic one (the modal coordinates),
and adds a fast control that damps the elastic subsystem to a slow one that
tracks the joint reference. Here both act at acceleration level through the
reduced-inertia equivalent control, which imposes ``theta'' = a`` exactly.

The fast loop, derived from the model. With ``theta'' = a`` imposed, the
linearized elastic rows at rest at ``theta[1] = theta2`` read
``B_dd delta'' + D delta' + K delta = -B_dt a``. In the mass-normalized
locked-joint modes ``delta = Phi eta`` (``Phi^T B_dd Phi = I``,
``Phi^T K Phi = Omega^2``)::

    eta_i'' + 2 zeta_i omega_i eta_i' + omega_i^2 eta_i = -b_i^T a,   b_i = B_td phi_i.

A joint acceleration ``a_f = G delta'`` with ``G = sum_i k_i b_i (B_dd
phi_i)^T`` gives ``-b_i^T a_f = -k_i |b_i|^2 eta_i' - sum_{j != i} k_j b_i^T
b_j eta_j'``: mode ``i`` gains the damping ``k_i |b_i|^2``. `fast_gain`
chooses ``k_i = 2 (zeta_f - zeta_i) omega_i / |b_i|^2`` so that each damped
mode reaches the damping ratio ``zeta_f`` (default ``1/sqrt(2)``), neglecting
the cross terms. It needs the modal coordinates' rates (and, below, the
coordinates): the same measurement as the reduced equivalent control, i.e.
strain gauges along the links (two modes per link need two gauge stations per
link) with a differentiating observer, or a modal observer.

The slow loop cannot simply add ``a_f`` to its command: the joint STA would
reject it as a matched perturbation and hold ``theta = theta_d``. So the fast
action moves the joint *reference*: the STA tracks ``theta_d + theta_f`` with
``theta_f' = G delta`` (one controller state per joint, ``thf[0..n-1]``), so that on the
sliding surface ``theta'' = theta_d'' + G delta'`` exactly. ``theta_f`` comes
back to zero by itself: integrating the elastic rows over a move from rest to
rest gives ``K int(delta) dt = 0``, hence ``int(G delta) dt = 0`` (to first
order; the centrifugal terms leave a small remainder). The surface and law::

    e_f = theta - theta_d - theta_f,   e_f' = theta' - theta_d' - G delta
    s = e_f' + lambda e_f (- kappa w/l),   a_r = theta_d'' + G delta' - lambda e_f' (+ kappa w'/l)
    v = -k1 |s|^(1/2) sw(s) + z (- K s),   z' = -k2 sw(s),   theta_f' = G delta
    tau = M_r (a_r + v) + h_r

Gains: ``lam``, ``k1``, ``k2``, ``phi``, ``kappa`` as in the STA, the
columns ``G0 .. G{n_delta-1}`` of ``G`` (column ``j`` multiplies
``delta[j]``; row ``i`` acts on joint ``i``) [rad/s per unit of modal
coordinate], and ``K`` [1/s], a linear reaching term ``v = -K s - k1
|s|^(1/2) sw(s) + z`` (0 by default: the law above). Inside a boundary layer
the STA's ``|s|^(1/2)`` term has zero slope, so the slow loop has no linear
stiffness, and a stiffness error in the reduced decoupling turns a softer
link into a negative spring that grows at up to ~80 1/s (docs/controllers.md,
"Why the tuned laws break on a stiffness error"); a joint loop much faster
than that (e.g. ``lam = 100``, ``K = 1000``) holds the joints against it. The time scales are *not* separated on this arm: the slowest
mode (2.75 rad/s) is slower than the joint loop (lambda = 5 1/s), so the
design is checked by simulation, not by Tikhonov's theorem.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np
import control as ct
import scipy.linalg as sla

from ..model.arm import FlexibleArm
from ..model.modes import damping_ratios
from ..model.params import check_angle, elbow_angles
from ..model.params import ArmParameters
from ..blocks.controller import DEFAULT_TAU_MAX, ControlLaw, Signals, controller_block
from ..native.codes import gain_layout
from .gains import check_gain
from .sliding_surface import SurfaceState, switch

__all__ = ["composite_smc", "CompositeLaw", "fast_gain", "FastDesign", "kinetic_energy_gradient"]


class FastDesign(dict):
    """The fast-loop design of `fast_gain`: ``G`` (n, n_delta) and what it was derived from.

    Keys: ``G``, ``omega`` [rad/s] and ``zeta`` of the locked-joint modes,
    ``b`` (n_delta, n) the joint-acceleration input vectors, ``k`` the modal
    gains, ``modes`` the damped modes, ``zeta_f`` the target damping ratio,
    ``theta2`` the design configuration (the elbow angles ``theta[1..n-1]``:
    a float for two joints, else an array of n - 1 angles).
    """


def _design_configuration(arm, theta2: Any) -> tuple[np.ndarray, Any]:
    """``q0`` at rest with the elbow angles ``theta[1..n-1] = theta2`` (a scalar: every elbow)."""
    n = arm.n_links
    q0 = np.zeros(arm.n_q)
    if n == 2 or np.ndim(theta2) == 0:
        angle = check_angle(theta2)
        q0[1:n] = angle
        return q0, (float(angle) if n == 2 else np.full(n - 1, float(angle)))
    angles = np.asarray(theta2, dtype=float)
    if angles.shape != (n - 1,) or not np.all(np.isfinite(angles)):
        raise ValueError(f"theta2 must be a finite angle or {n - 1} elbow angles, got {theta2!r}")
    q0[1:n] = angles
    return q0, angles.copy()


def fast_gain(nominal: ArmParameters | None = None, theta2: Any = 0.0, zeta_f: float = 2 ** -0.5,
              modes: Sequence[int] | None = None, *, theta: Any = None) -> FastDesign:
    """Derive the fast modal-damping gain ``G`` (n, n_delta) from the nominal model.

    Parameters
    ----------
    nominal : ArmParameters or FlexibleArm, optional
        The controller's model (the default arm if None), n joints, either
        kinetic energy.
    theta2 : float or sequence of float
        Elbow angle of the design configuration [rad]: ``theta[1]`` of the
        two-joint arm; for n joints a scalar sets every elbow
        ``theta[1..n-1]``, or give n - 1 angles.
    theta : array_like, shape (n,), optional
        The design configuration as joint angles counting from 0, like the
        signals (`flexctl.model.params.elbow_angles`): ``theta=[0, a]`` is
        ``theta2=a``. Give it or `theta2`, not both.
    zeta_f : float
        Damping ratio targeted for each damped mode, in (0, 1].
    modes : sequence of int, optional
        Locked-joint modes to damp (the n_delta modes of the elastic block,
        ascending). Default: those the joint loop can reach at 1 kHz with
        margin, ``omega_i Ts < 0.05`` (below 8 Hz on this arm: the 0.44, 1.97
        and 2.67 Hz modes; the 16 Hz mode keeps its structural damping).

    Returns
    -------
    FastDesign
        ``design["G"]`` is the gain; the other keys say where it came from.

    Examples
    --------
    >>> from flexctl.controllers.composite import fast_gain
    >>> d = fast_gain()
    >>> d["G"].shape, d["modes"], [round(float(w), 3) for w in d["omega"][:2]]
    ((2, 4), [0, 1, 2], [2.753, 12.396])
    >>> fast_gain(ArmParameters(n_links=3))["G"].shape
    (3, 6)
    """
    p = ArmParameters() if nominal is None else nominal
    if not isinstance(p, (ArmParameters, FlexibleArm)):
        raise ValueError(f"nominal must be ArmParameters, FlexibleArm or None, got {type(nominal).__name__}")
    if not np.isfinite(zeta_f) or not 0 < zeta_f <= 1:
        raise ValueError(f"zeta_f must be in (0, 1], got {zeta_f!r}")
    arm = p if isinstance(p, FlexibleArm) else FlexibleArm(p)
    n = arm.n_links
    if theta is not None:
        theta2 = elbow_angles(theta, n, theta2)
    q0, theta2 = _design_configuration(arm, theta2)
    M, K = arm.mass_matrix(q0), arm.K
    Bdd, Btd = M[n:, n:], M[:n, n:]
    lam, Phi = sla.eigh(K[n:, n:], Bdd)              # mass-normalized: Phi^T B_dd Phi = I
    omega = np.sqrt(lam)
    # the locked-joint modes' damping ratios (as flexctl.modal.modal_analysis(joints="locked"))
    zeta = damping_ratios(Bdd, arm.D[n:, n:], K[n:, n:], omega)
    b = (Btd @ Phi).T                               # (n_delta, n): b_i = B_td phi_i
    if modes is None:
        modes = [i for i, w in enumerate(omega) if w * 1e-3 < 0.05]
    modes = list(modes)
    if any(isinstance(m, bool) or not isinstance(m, (int, np.integer)) or not 0 <= m < len(omega) for m in modes):
        raise ValueError(f"modes must be indices in [0, {len(omega) - 1}], got {modes!r}")
    k = np.zeros(len(omega))
    G = np.zeros((n, arm.n_delta))
    for i in modes:
        k[i] = 2 * max(zeta_f - zeta[i], 0.0) * omega[i] / (b[i] @ b[i])
        G += k[i] * np.outer(b[i], Bdd @ Phi[:, i])
    return FastDesign(G=G, omega=omega, zeta=zeta, b=b, k=k, modes=modes, zeta_f=float(zeta_f),
                      theta2=theta2)


class CompositeLaw(ControlLaw):
    """Composite SMC: slow simplified STA on ``theta_d + theta_f``, fast ``theta_f' = G delta``.

    Gains: lam, k1, k2, phi, kappa (as `STALaw`), G0..G{n_delta-1} (the
    columns of the fast gain, per joint) and K [1/s] (linear reaching term,
    0 by default). States: z[0..n-1] (STA),
    thf[0..n-1] (the fast loop's joint offset theta_f [rad]).
    """

    state_vectors = ("z", "thf")
    #: Defaults of the gains other than the fast gain G0..G{n_delta-1} (which `fast_gain` derives).
    default_gains = {"lam": 5.0, "k1": 15.0, "k2": 110.0, "phi": 0.0, "kappa": 0.0, "K": 0.0}

    def __init__(self, nominal: ArmParameters | Any = None, decoupling: str = "reduced", tau_max: Any = None,
                 **gains: Any) -> None:
        if nominal is not None and not isinstance(nominal, (ArmParameters, FlexibleArm)):
            raise ValueError(f"nominal must be ArmParameters, FlexibleArm or None, got {type(nominal).__name__}")
        n_delta = (ArmParameters() if nominal is None else nominal).n_delta
        self.gain_names = gain_layout("CompositeLaw", n_delta)     # the STA's, G0..G{n_delta-1}, K
        self._n_delta = n_delta
        self._nominal = nominal
        super().__init__(nominal, decoupling, tau_max, **gains)
        arm = self.model
        # the first-order model's B = A0 + c2 A1 + s2 sum_k delta_k G_k gives dB/d delta_k = s2 G_k
        self._quad = np.ascontiguousarray(arm.G) if arm.model == "first_order" else None

    def validate(self, gains: dict[str, Any]) -> dict[str, Any]:
        g = {**self.default_gains, **gains}
        missing = [f"G{j}" for j in range(self._n_delta) if f"G{j}" not in g]
        if len(missing) == self._n_delta:           # none given: the model-derived default
            G = fast_gain(self._nominal)["G"]
            g.update({f"G{j}": G[:, j] for j in range(self._n_delta)})
        elif missing:
            raise ValueError(f"fast gain columns {missing} missing: give all of G0..G{self._n_delta - 1} or none")
        n = self.n_links
        out = {k: check_gain(k, g[k], positive=(k == "lam"), n=n) for k in ("lam", "k1", "k2", "phi", "kappa")}
        for j in range(self._n_delta):          # fast gains may have either sign
            out[f"G{j}"] = _signed_gain(f"G{j}", g[f"G{j}"], n)
        out["K"] = check_gain("K", g["K"], n=n)
        return out

    def fast_terms(self, sig: Signals, g: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
        """``G (delta - delta_c)`` and ``G delta'`` (nb, n), summed over delta[j] in order.

        ``delta_c[k] = (dT/d delta_k) / K_k`` is the part of the
        deflection whose time integral the centrifugal forces leave non-zero
        (see `centrifugal_deflection`); subtracting it makes ``theta_f``
        return exactly to zero after a rest-to-rest move on the nominal model.
        """
        n = self.n_links
        d = sig.q[:, n:] - self.centrifugal_deflection(sig.q, sig.dq)
        dd = sig.dq[:, n:]
        gd = g["G0"] * d[:, 0:1]
        gdd = g["G0"] * dd[:, 0:1]
        for j in range(1, self._n_delta):
            gd = gd + g[f"G{j}"] * d[:, j:j + 1]
            gdd = gdd + g[f"G{j}"] * dd[:, j:j + 1]
        return gd, gdd

    def centrifugal_deflection(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """``delta_c = (dT/d delta_k) / K_k`` (nb, n_delta) of the nominal model.

        ``dT/d delta_k = q'^T (dB/d delta_k) q' / 2`` is the generalized
        centrifugal force on delta_k. The elastic rows are Lagrange's
        ``d/dt(dT/d delta') - dT/d delta + D delta' + K delta = 0``; over a move
        from rest to rest the first and third terms integrate to zero, which
        leaves ``K int(delta) dt = int(dT/d delta) dt``, so ``int(delta -
        delta_c) dt = 0`` exactly, for either kinetic energy. The first-order
        model has ``dB/d delta_k = sin(theta[1]) G_k``; the exact one is
        evaluated by `kinetic_energy_gradient`. With the exact curvature
        (`flexctl.bending`) its elastic force ``dV4/d delta`` integrates
        beside ``K delta``, so ``delta_c = (dT/d delta - dV4/d delta) / K``.
        """
        n = self.n_links
        K = self.model.K.diagonal()[n:]
        if self._quad is None:
            g = kinetic_energy_gradient(self.model, q, dq, first=n)
            if self.model.curvature is not None:        # the nonlinear elastic force integrates too
                g = g - self.model.curvature.force(q)[:, n:]
            return g / K
        Gk = self._quad
        half_s2 = 0.5 * np.sin(q[:, 1])
        out = np.empty((q.shape[0], self._n_delta))
        for k in range(self._n_delta):
            acc = None
            for i in range(self.model.n_q):
                row = Gk[k, i, 0] * dq[:, 0]
                for j in range(1, self.model.n_q):
                    row = row + Gk[k, i, j] * dq[:, j]
                acc = dq[:, i] * row if acc is None else acc + dq[:, i] * row
            out[:, k] = half_s2 * acc / K[k]
        return out

    def composite_surface(self, z: np.ndarray, sig: Signals, g: dict[str, Any], st: SurfaceState
                          ) -> tuple[SurfaceState, np.ndarray]:
        """The surface on ``theta_d + theta_f`` from the joint surface `st`; also ``G delta``."""
        gd, gdd = self.fast_terms(sig, g)
        n = self.n_links
        thf = z[:, n:2 * n]
        s = st.s - gd - g["lam"] * thf
        a_r = st.a_r + gdd + g["lam"] * gd
        return SurfaceState(st.e - thf, st.de - gd, s, a_r, st.rest), gd

    def hard_switch(self, g: dict[str, Any]) -> bool:
        return bool(np.any(g["phi"] <= 0))

    def law(self, z, st: SurfaceState, sig, g):
        raise NotImplementedError("CompositeLaw evaluates through evaluate(), which needs the states")

    def evaluate(self, z: np.ndarray, sig: Signals, g: dict[str, Any],
                 st: SurfaceState | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Torque (nb, n), sliding variable (nb, n) and state rate (nb, 2n).

        `st` may pass the joint surface of `sig` (as `ControlLaw.evaluate`).
        """
        st = self.surface(sig, g) if st is None else st
        cs, gd = self.composite_surface(z, sig, g, st)
        sw = switch(cs.s, g["phi"])
        v = -g["k1"] * np.sqrt(np.abs(cs.s)) * sw + z[:, 0:self.n_links] - g["K"] * cs.s
        rate = np.concatenate((-g["k2"] * sw, gd), axis=1)
        q = sig.q if self.prediction == 0 else sig.q + self.prediction * sig.dq
        tau = self.ec.torque(q, sig.dq, cs.a_r + v, rest=st.rest)
        if np.isfinite(self.tau_max).any():
            tau = np.clip(tau, -self.tau_max, self.tau_max)
        return tau, cs.s, rate


def _signed_gain(name: str, value: Any, n: int = 2) -> np.ndarray:
    from ..signals.reference import per_joint

    return per_joint(name, value, n=n)


def kinetic_energy_gradient(arm: Any, q: np.ndarray, dq: np.ndarray, first: int = 0) -> np.ndarray:
    """``dT/dq_k = q'^T (dB/dq_k) q' / 2`` for ``k >= first`` (nb, n_q - first), from `arm`'s bias forces alone.

    `arm` is a `FlexibleArm`; ``first = arm.n_links`` gives the derivatives
    with respect to the modal coordinates only.

    The bias forces are ``h_i = C_ijk q'_j q'_k`` with the Christoffel symbols
    ``C_ijk = (d_k B_ij + d_j B_ik - d_i B_jk) / 2``, and ``d_k B_ij = C_ijk +
    C_jik``, so ``dT/dq_k = q'_i C_ijk q'_j = q' . H(q', e_k)`` with ``H``
    the symmetric bilinear form of ``h`` in the velocities. Polarization gives
    it exactly from two evaluations of ``h`` (quadratic in ``q'``)::

        dT/dq_k = q' . (h(q, q' + c e_k) - h(q, q' - c e_k)) / (4 c),

    ``c`` any scale (here ``max |q'|``, which balances the rounding). This
    holds for any kinetic energy ``T = q'^T B(q) q' / 2``; it needs no
    derivative of ``B`` (2 n_q bias evaluations per state).

    Examples
    --------
    >>> import numpy as np
    >>> from flexctl import ArmParameters, FlexibleArm
    >>> from flexctl.controllers.composite import kinetic_energy_gradient
    >>> arm = FlexibleArm(ArmParameters(n_links=3))
    >>> q, dq = np.full((1, 9), 0.01), np.full((1, 9), 0.3)
    >>> g = kinetic_energy_gradient(arm, q, dq)
    >>> g.shape, bool(abs(g[0, 0]) < 1e-15)     # T does not depend on theta[0]
    ((1, 9), True)
    """
    q, dq = np.atleast_2d(q), np.atleast_2d(dq)
    out = np.zeros((q.shape[0], q.shape[1] - first))
    for b, (qb, v) in enumerate(zip(q, dq)):
        c = float(np.max(np.abs(v)))
        if c == 0.0:
            continue                            # T = 0 and its gradient too
        for k in range(first, q.shape[1]):
            vp, vm = v.copy(), v.copy()
            vp[k] += c
            vm[k] -= c
            out[b, k - first] = v @ (arm.bias_forces(qb, vp, check=False) - arm.bias_forces(qb, vm, check=False)) / (4.0 * c)
    return out


def composite_smc(nominal: ArmParameters | None = None, *, dt: float = 1e-3, theta2: float = 0.0,
                  zeta_f: float = 2 ** -0.5, modes: Sequence[int] | None = None, decoupling: str = "reduced",
                  midpoint: bool = True, name: str = "comp", tau_max: Any = DEFAULT_TAU_MAX, backend: str = "python",
                  theta: Any = None, **gains: Any) -> ct.NonlinearIOSystem:
    """Composite SMC: slow joint STA plus the fast modal-damping loop of `fast_gain`.

    Parameters
    ----------
    nominal : ArmParameters, optional
        The controller's model of the arm (equivalent control and fast gain).
    dt : float
        Sample time Ts [s] (0 = continuous).
    theta2, zeta_f, modes, theta
        The fast-loop design (`fast_gain`): configuration [rad] (``theta2`` is
        ``theta[1]``; or ``theta``, the joint angles counting from 0), target
        damping ratio, damped modes.
    decoupling : {"reduced", "rigid", "collocated"}
        Equivalent control; the fast loop needs the modal state either way.
    midpoint : bool
        Mid-sample prediction of the equivalent control (sampled data).
    name : str
        Block name and param prefix (``comp_lam``, ``comp_G0``, ...).
    tau_max : float or array_like, shape (n,), optional
        Per-joint torque limit [N m]; default `DEFAULT_TAU_MAX` = (2.0, 0.8) N m
        for two joints (`flexctl.controllers.block.default_tau_max` for n), as
        the other factories; None = no limit.
    backend : {"python", "c"}
        The Python law (the specification) or its C twin.
    **gains
        ``lam`` [1/s] (5), ``k1`` (15), ``k2`` [rad/s^3] (110), ``phi`` [rad/s]
        (0), ``kappa`` (0), ``G0 .. G{n_delta-1}`` (default: `fast_gain`)
        and ``K`` [1/s] (0, the linear reaching term).

    Returns
    -------
    control.NonlinearIOSystem
        States ``z[0..n-1]``, ``thf[0..n-1]``; outputs ``tau[0..n-1]``, ``s[0..n-1]``
        for the n joints of `nominal`.

    Raises
    ------
    ValueError
        For a bad gain (named), dt < 0, or a bad design argument.

    Examples
    --------
    >>> from flexctl.controllers import composite_smc
    >>> c = composite_smc()
    >>> c.state_labels, c.dt
    (['z[0]', 'z[1]', 'thf[0]', 'thf[1]'], 0.001)
    >>> sorted(c.params)[:3]
    ['comp_G0', 'comp_G1', 'comp_G2']
    """
    if not any(k.startswith("G") for k in gains):
        G = fast_gain(nominal, theta2, zeta_f, modes, theta=theta)["G"]
        gains.update({f"G{j}": G[:, j] for j in range(G.shape[1])})
    law = CompositeLaw(nominal, decoupling, tau_max=tau_max, **gains)
    return controller_block(law, name, dt, midpoint, backend)
