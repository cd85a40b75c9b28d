"""Input shapers (ZV, ZVD, EI) for the arm's flexible modes, and shaped references.

An input shaper is a short sequence of impulses ``(A_i, t_i)`` with ``sum A_i
= 1``; convolving a command with it cancels the residual vibration of a
lightly damped mode (Singer & Seering 1990). For one mode of natural frequency
``omega`` and damping ``zeta``, with ``omega_d = omega sqrt(1 - zeta^2)`` and
``K = exp(-zeta pi / sqrt(1 - zeta^2))``:

- **ZV**: amplitudes ``[1, K] / (1 + K)`` at ``[0, pi/omega_d]``;
- **ZVD**: ``[1, 2K, K^2] / (1 + K)^2`` at ``[0, pi/omega_d, 2 pi/omega_d]``;
- **EI** (extra-insensitive, tolerable vibration ``V``; Singhose, Seering &
  Singer 1994): undamped, ``[(1 + V)/4, (1 - V)/2, (1 + V)/4]`` at
  ``[0, T/2, T]``, ``T = 2 pi/omega``. With damping the amplitudes and times
  are solved here from the EI conditions themselves (unit sum, residual ``V``
  at the design frequency with a stationary point there, zero residual at two
  frequencies either side) rather than taken from the published curve fits;
  for ``zeta = 0`` they are the closed form.

Several modes: convolve the shapers (`convolve`; times add, amplitudes
multiply). The residual vibration of a shaper at a frequency ``omega'``
(percentage of the unshaped vibration of an impulse; Singer & Seering 1990)::

    V(omega') = exp(-zeta omega' t_n) sqrt(C^2 + S^2),
    C = sum A_i exp(zeta omega' t_i) cos(omega'_d t_i),
    S = sum A_i exp(zeta omega' t_i) sin(omega'_d t_i).

On this arm the joint controllers impose the joint accelerations (exact
partial feedback linearization), so the flexible dynamics they leave are the
*locked-joint* modes of `flexctl.modal.modal_analysis` (0.438 Hz for link 0's
mode at theta[1] = 0); `modal_shaper` designs from them, at one elbow angle or
averaged over the angles the move passes (`theta2="move"`). The shaped
command is the eq. 41 profile convolved with the shaper:
``theta_d(t) = sum_i A_i theta_41(t - t_i)`` (and the same for its
derivatives), which reaches theta_F at ``t_f + t_n``. `shaped_reference` is
the python-control block (the outputs of `flexctl.reference.reference`),
`simulate_shaped` runs it on the compiled engine, which reads the shaped
reference per sample (``arm_engine_run_sampled`` in ``fmu/arm_engine.c``).

Arms of n joints: the same shaper shapes every joint's eq. 41 move; the design
configuration is the elbow angles ``theta[1..n-1]``, the modes those of the
whole chain (``modes`` indexes them in ascending frequency, link by link as
they come), and the per-joint values (``theta0``, ``thetaF``, ``tf``) have
shape (n,).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np
import control as ct
import scipy.linalg as sla
import scipy.optimize as so

from ..model.params import elbow_angles
from ..signals.reference import joint_count, per_joint, profile

__all__ = ["Shaper", "zv", "zvd", "ei", "convolve", "residual_vibration", "modal_shaper", "shaped_trajectory",
           "shaped_reference", "simulate_shaped", "plot_sensitivity", "KINDS"]

#: Shaper kinds accepted by `modal_shaper`.
KINDS = ("ZV", "ZVD", "EI")


@dataclass(frozen=True)
class Shaper:
    """A sequence of impulses: ``amplitudes`` (sum 1) at ``times`` [s] (ascending, first 0).

    Examples
    --------
    >>> from flexctl.shaping import zv
    >>> s = zv(2 * 3.141592653589793, 0.0)       # 1 Hz, undamped
    >>> s.amplitudes.tolist(), s.times.tolist(), s.duration
    ([0.5, 0.5], [0.0, 0.5], 0.5)
    """

    amplitudes: np.ndarray
    times: np.ndarray
    label: str = ""

    def __post_init__(self) -> None:
        a = np.asarray(self.amplitudes, dtype=float).ravel()
        t = np.asarray(self.times, dtype=float).ravel()
        if a.size == 0 or a.shape != t.shape:
            raise ValueError(f"amplitudes and times must be non-empty and of one length, got {a.size} and {t.size}")
        if not (np.all(np.isfinite(a)) and np.all(np.isfinite(t))):
            raise ValueError(f"amplitudes and times must be finite, got {a} and {t}")
        if not math.isclose(float(a.sum()), 1.0, rel_tol=0, abs_tol=1e-9):
            raise ValueError(f"amplitudes must sum to 1, got sum {a.sum()!r}")
        if t[0] != 0 or np.any(np.diff(t) < 0):
            raise ValueError(f"times must start at 0 and not decrease, got {t}")
        object.__setattr__(self, "amplitudes", a)
        object.__setattr__(self, "times", t)

    @property
    def duration(self) -> float:
        """Length of the shaper, the time of its last impulse [s] (the delay it adds to a move)."""
        return float(self.times[-1])

    def __mul__(self, other: "Shaper") -> "Shaper":
        """Convolution with another shaper (`convolve`)."""
        return convolve(self, other)

    def residual(self, omega: Any, zeta: float = 0.0) -> np.ndarray:
        """`residual_vibration` of this shaper at frequencies `omega` [rad/s] with damping `zeta`."""
        return residual_vibration(self, omega, zeta)


def _check_mode(omega: float, zeta: float) -> tuple[float, float]:
    if isinstance(omega, bool) or not np.isfinite(omega) or omega <= 0:
        raise ValueError(f"omega must be a finite frequency > 0 [rad/s], got {omega!r}")
    if not np.isfinite(zeta) or not 0 <= zeta < 1:
        raise ValueError(f"zeta must be in [0, 1), got {zeta!r}")
    return float(omega), float(zeta)


def _k(zeta: float) -> float:
    return math.exp(-zeta * math.pi / math.sqrt(1 - zeta * zeta))


def zv(omega: float, zeta: float = 0.0) -> Shaper:
    """Zero-vibration shaper: ``[1, K]/(1 + K)`` at ``[0, pi/omega_d]``.

    Parameters
    ----------
    omega : float
        Natural frequency of the mode [rad/s], > 0.
    zeta : float
        Damping ratio, in [0, 1).

    Examples
    --------
    >>> from flexctl.shaping import zv
    >>> s = zv(2.0, 0.1)
    >>> [round(float(v), 6) for v in s.amplitudes], round(s.duration, 6)
    ([0.578286, 0.421714], 1.57871)
    """
    omega, zeta = _check_mode(omega, zeta)
    K, wd = _k(zeta), omega * math.sqrt(1 - zeta * zeta)
    return Shaper(np.array([1.0, K]) / (1 + K), np.array([0.0, math.pi / wd]), "ZV")


def zvd(omega: float, zeta: float = 0.0) -> Shaper:
    """Zero-vibration-derivative shaper: ``[1, 2K, K^2]/(1 + K)^2`` at ``[0, pi/omega_d, 2 pi/omega_d]``.

    Examples
    --------
    >>> import math
    >>> from flexctl.shaping import zvd
    >>> s = zvd(2 * math.pi, 0.0)
    >>> s.amplitudes.tolist(), s.times.tolist()
    ([0.25, 0.5, 0.25], [0.0, 0.5, 1.0])
    """
    omega, zeta = _check_mode(omega, zeta)
    K, wd = _k(zeta), omega * math.sqrt(1 - zeta * zeta)
    return Shaper(np.array([1.0, 2 * K, K * K]) / (1 + K) ** 2, np.array([0.0, 1.0, 2.0]) * math.pi / wd, "ZVD")


def ei(omega: float, zeta: float = 0.0, V: float = 0.05) -> Shaper:
    """Extra-insensitive shaper (three impulses, one period long) with tolerable vibration `V`.

    Undamped: ``[(1 + V)/4, (1 - V)/2, (1 + V)/4]`` at ``[0, T/2, T]``. For
    ``zeta > 0`` the two free amplitudes and the times ``t_2, t_3`` solve the
    EI conditions (Singhose, Seering & Singer 1994): unit sum, residual ``V``
    at `omega` with ``dV/domega = 0`` there (the hump), and zero residual at
    two frequencies either side of it (the undamped solution is the start).
    At ``zeta = 0.01, V = 0.05`` this gives ``A_1 = 0.27105``, ``t_2 =
    0.50021 T``; the curve fit of Singhose et al. (1997) gives ``0.27084`` and
    ``0.50024 T`` (tests: within 1e-3 for zeta <= 0.1).

    Parameters
    ----------
    omega : float
        Natural frequency [rad/s].
    zeta : float
        Damping ratio, in [0, 1).
    V : float
        Tolerable residual vibration at the design frequency, in [0, 1).

    Examples
    --------
    >>> import math
    >>> from flexctl.shaping import ei
    >>> s = ei(2 * math.pi, 0.0, V=0.05)
    >>> [round(float(a), 6) for a in s.amplitudes], [round(float(t), 6) for t in s.times]
    ([0.2625, 0.475, 0.2625], [0.0, 0.5, 1.0])
    """
    omega, zeta = _check_mode(omega, zeta)
    if not np.isfinite(V) or not 0 <= V < 1:
        raise ValueError(f"V must be in [0, 1), got {V!r}")
    T = 2 * math.pi / omega
    a0 = np.array([(1 + V) / 4, (1 - V) / 2, (1 + V) / 4])
    if zeta == 0:
        return Shaper(a0, np.array([0.0, T / 2, T]), "EI")
    def solve(zeta: float, start: list) -> np.ndarray:
        c = math.sqrt(1 - zeta * zeta)

        def cs(a: np.ndarray, t: np.ndarray, w: float) -> tuple:
            e, ph = np.exp(zeta * w * (t - t[-1])), w * c * t
            return np.sum(a * e * np.cos(ph)), np.sum(a * e * np.sin(ph)), e, ph

        def eqs(x: np.ndarray) -> list:
            a1, a2, t2, t3, r_lo, r_hi = x
            a, t = np.array([a1, a2, 1 - a1 - a2]), np.array([0.0, t2, t3]) * T
            C, S, e, ph = cs(a, t, omega)
            dC = np.sum(a * e * (zeta * (t - t[-1]) * np.cos(ph) - c * t * np.sin(ph)))
            dS = np.sum(a * e * (zeta * (t - t[-1]) * np.sin(ph) + c * t * np.cos(ph)))
            lo, hi = cs(a, t, r_lo * omega), cs(a, t, r_hi * omega)
            return [C * C + S * S - V * V, (C * dC + S * dS) * omega / T, lo[0], lo[1], hi[0], hi[1]]

        x, _, _, msg = so.fsolve(eqs, start, full_output=True, xtol=1e-13)
        if np.max(np.abs(eqs(x))) > 1e-10:
            raise ValueError(f"EI shaper: no solution for zeta = {zeta!r}, V = {V!r}: {msg}")
        return x

    # start: the undamped solution (zeros at cos(x/2) = -(1 - V)/(1 + V), x = omega' T),
    # then continuation in steps of at most 0.05 in zeta
    x_lo = math.acos(-(1 - V) / (1 + V)) / math.pi
    x = [a0[0], a0[1], 0.5, 1.0, x_lo, 2 - x_lo]
    for z in np.linspace(0.0, zeta, int(math.ceil(zeta / 0.05)) + 1)[1:]:
        x = solve(float(z), list(x))
    return Shaper(np.array([x[0], x[1], 1 - x[0] - x[1]]), np.array([0.0, x[2], x[3]]) * T, "EI")


def convolve(*shapers: Shaper) -> Shaper:
    """The convolution of shapers (several modes): times add, amplitudes multiply.

    Impulses that fall at the same time (to 1e-12 s) are merged.

    Examples
    --------
    >>> import math
    >>> from flexctl.shaping import convolve, zv
    >>> s = convolve(zv(2 * math.pi), zv(4 * math.pi))
    >>> s.amplitudes.tolist(), s.times.tolist(), s.label
    ([0.25, 0.25, 0.25, 0.25], [0.0, 0.25, 0.5, 0.75], 'ZV*ZV')
    """
    if not shapers or not all(isinstance(s, Shaper) for s in shapers):
        raise ValueError("convolve needs one or more Shaper objects")
    a, t = shapers[0].amplitudes, shapers[0].times
    for s in shapers[1:]:
        a = np.outer(a, s.amplitudes).ravel()
        t = np.add.outer(t, s.times).ravel()
    order = np.argsort(t, kind="stable")
    a, t = a[order], t[order]
    keep_t, keep_a = [t[0]], [a[0]]
    for ti, ai in zip(t[1:], a[1:]):
        if ti - keep_t[-1] <= 1e-12:
            keep_a[-1] += ai
        else:
            keep_t.append(ti)
            keep_a.append(ai)
    amps = np.array(keep_a)
    return Shaper(amps / amps.sum(), np.array(keep_t), "*".join(s.label for s in shapers))


def residual_vibration(shaper: Shaper, omega: Any, zeta: float = 0.0) -> np.ndarray:
    """Residual vibration ratio ``V(omega')`` of `shaper` on a mode at `omega` [rad/s] with damping `zeta`.

    1 means the vibration of the unshaped impulse, 0 none.

    Examples
    --------
    >>> import math
    >>> from flexctl.shaping import residual_vibration, zv
    >>> s = zv(2 * math.pi, 0.0)
    >>> float(residual_vibration(s, 2 * math.pi)) < 1e-15, round(float(residual_vibration(s, 2.2 * math.pi)), 6)
    (True, 0.156434)
    """
    w = np.asarray(omega, dtype=float)
    if not np.all(np.isfinite(w)) or np.any(w <= 0):
        raise ValueError(f"omega must be finite and > 0, got {omega!r}")
    if not np.isfinite(zeta) or not 0 <= zeta < 1:
        raise ValueError(f"zeta must be in [0, 1), got {zeta!r}")
    a, t = shaper.amplitudes, shaper.times
    wx = w[..., None]
    wd = wx * math.sqrt(1 - zeta * zeta)
    decay = np.exp(zeta * wx * (t - t[-1]))
    C = np.sum(a * decay * np.cos(wd * t), axis=-1)
    S = np.sum(a * decay * np.sin(wd * t), axis=-1)
    return np.sqrt(C * C + S * S)


def _move_frequencies(arm: Any, theta2: Any, joints: str, theta0: Any, thetaF: Any,
                      theta: Any = None) -> tuple[np.ndarray, np.ndarray]:
    from .modal import as_arm, modal_analysis

    arm = as_arm(arm)
    n = arm.n_links
    if theta is not None:
        theta2 = elbow_angles(theta, n, theta2)
    if isinstance(theta2, str):
        if theta2 != "move":
            raise ValueError(f"theta2 must be an angle [rad], a sequence of angles or 'move', got {theta2!r}")
        th0, thF = per_joint("theta0", theta0, n=n), per_joint("thetaF", thetaF, n=n)
        one = np.ones(1)                      # eq. 41 from 0 to 1 in 1 s at nine equally spaced times
        path = profile(np.linspace(0.0, 1.0, 9), np.zeros(1), one, one)[0][0]
        angles = th0[1] + (thF[1] - th0[1]) * path if n == 2 else th0[1:] + np.outer(path, thF[1:] - th0[1:])
    else:
        angles = np.atleast_1d(np.asarray(theta2, dtype=float))
        if n != 2 and angles.ndim == 1:
            angles = np.repeat(angles[:, None], n - 1, axis=1)      # each angle: every elbow at it
        shape_ok = angles.ndim == 1 if n == 2 else (angles.ndim == 2 and angles.shape[1] == n - 1)
        if not shape_ok or angles.size == 0 or not np.all(np.isfinite(angles)):
            raise ValueError(f"theta2 must be a finite angle or a 1-D sequence of angles"
                             f"{'' if n == 2 else f' (or an (m, {n - 1}) array of elbow angles)'}, got {theta2!r}")
    if n == 2:
        res = [(r.frequencies_hz, r.damping_ratios) for r in (modal_analysis(arm, float(a), joints) for a in angles)]
    else:
        res = [_chain_modes(arm, a, joints) for a in angles]
    return (np.mean([f for f, _ in res], axis=0) * 2 * np.pi, np.mean([z for _, z in res], axis=0))


def _chain_modes(arm: Any, elbows: np.ndarray, joints: str) -> tuple[np.ndarray, np.ndarray]:
    """Frequencies [Hz] and damping ratios of an n-link arm at rest at elbow angles ``theta[1..n-1]``.

    The computation of `flexctl.modal.modal_analysis` (two links) for a chain:
    ``K`` and ``B(q0)`` over the elastic block (``"locked"``) or over all
    coordinates with the n rigid-body modes dropped (``"free"``; the joints'
    linearized friction in the damping).
    """
    from ..model.modes import damping_ratios

    if joints not in ("free", "locked"):
        raise ValueError(f"joints must be 'free' or 'locked', got {joints!r}")
    n = arm.n_links
    q0 = np.zeros(arm.n_q)
    q0[1:n] = elbows
    M, C, K = arm.mass_matrix(q0), arm.D.copy(), arm.K.copy()
    p = arm.params
    C[np.arange(n), np.arange(n)] += arm._viscous + arm._coulomb / p.coulomb_velocity
    idx = np.arange(arm.n_q) if joints == "free" else np.arange(n, arm.n_q)
    Ms, Cs, Ks = (X[np.ix_(idx, idx)] for X in (M, C, K))
    lam = sla.eigh(Ks, Ms, eigvals_only=True)[len(idx) - arm.n_delta:]       # drop the n rigid modes if free
    omega = np.sqrt(lam)
    return omega / (2 * np.pi), damping_ratios(Ms, Cs, Ks, omega)


def modal_shaper(kind: str = "ZV", arm: Any = None, theta2: Any = 0.0, modes: Sequence[int] = (0,),
                 joints: str = "locked", V: float = 0.05, theta0: Any = 0.0, thetaF: Any = 0.5,
                 theta: Any = None) -> Shaper:
    """A shaper for the arm's modes, designed from `flexctl.modal.modal_analysis`.

    Parameters
    ----------
    kind : {"ZV", "ZVD", "EI"}
        Shaper of each mode; the modes' shapers are convolved.
    arm : FlexibleArm, ArmParameters or arm_plant block, optional
        The model (the default arm if None).
    theta2 : float, sequence of float, array or "move"
        Elbow angle [rad] of the design configuration; a sequence of angles,
        or ``"move"`` (the elbow angles the eq. 41 move ``theta0 -> thetaF``
        passes at nine equally spaced times), schedules the design over
        theta[1]: each mode's frequency and damping are averaged over them.
        For n joints an angle sets every elbow ``theta[1..n-1]``; an (m, n-1)
        array gives m configurations of the elbows.
    modes : sequence of int
        Indices of the modes to cancel (0 = the fundamental).
    joints : {"locked", "free"}
        Which modes: with a stiff joint loop (the controllers here impose the
        joint accelerations) the flexible modes are the locked-joint ones.
    V : float
        Tolerable vibration of the EI shaper.
    theta0, thetaF : float or array_like, shape (n,)
        The move, for ``theta2="move"``.
    theta : array_like, shape (n,) or (m, n), optional
        The design configuration(s) as joint angles counting from 0, like the
        signals (`flexctl.model.params.elbow_angles`): ``theta=[0, a]`` is
        ``theta2=a`` (``theta2`` is ``theta[1]``). Give it or `theta2`, not both.

    Returns
    -------
    Shaper
        Labelled like ``"ZV(0.438 Hz)"``.

    Examples
    --------
    >>> from flexctl.shaping import modal_shaper
    >>> s = modal_shaper("ZV", theta2=0.0)
    >>> s.label, round(s.duration, 4)
    ('ZV(0.438 Hz)', 1.1413)
    >>> modal_shaper("ZVD", modes=(0, 1)).label
    'ZVD(0.438 Hz)*ZVD(1.97 Hz)'
    >>> modal_shaper("ZV", theta=[0.0, 0.5]).label == modal_shaper("ZV", theta2=0.5).label
    True
    >>> from flexctl import ArmParameters
    >>> modal_shaper("ZV", ArmParameters(n_links=3)).label
    'ZV(0.194 Hz)'
    """
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {KINDS}, got {kind!r}")
    omegas, zetas = _move_frequencies(arm, theta2, joints, theta0, thetaF, theta)
    modes = list(modes)
    if not modes or any(isinstance(m, bool) or not isinstance(m, (int, np.integer)) or not 0 <= m < len(omegas)
                        for m in modes):
        raise ValueError(f"modes must be indices in [0, {len(omegas) - 1}], got {modes!r}")
    parts = []
    for m in modes:
        w, z = float(omegas[m]), float(zetas[m])
        s = {"ZV": zv, "ZVD": zvd}[kind](w, z) if kind != "EI" else ei(w, z, V)
        parts.append(Shaper(s.amplitudes, s.times, f"{kind}({w / (2 * np.pi):.3g} Hz)"))
    return convolve(*parts) if len(parts) > 1 else parts[0]


def shaped_trajectory(t: Any, shaper: Shaper, theta0: Any = 0.0, thetaF: Any = 0.5, tf: Any = 3.0,
                      n_links: int | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The eq. 41 move convolved with `shaper`: position, velocity and acceleration.

    ``theta_d(t) = sum_i A_i theta_41(t - t_i)``; it reaches `thetaF` at
    ``tf + shaper.duration``. `theta0`, `thetaF`, `tf` and `n_links` as in
    `flexctl.reference.trajectory` (n joints).

    Returns
    -------
    theta_d, dtheta_d, ddtheta_d : ndarray, shape (n,) + shape(t)
        [rad], [rad/s], [rad/s^2].

    Examples
    --------
    >>> import numpy as np
    >>> from flexctl.shaping import shaped_trajectory, zv
    >>> pos, vel, acc = shaped_trajectory(np.array([0.0, 10.0]), zv(2.75, 0.01))
    >>> pos[0].tolist(), vel[0].tolist()
    ([0.0, 0.5], [0.0, 0.0])
    """
    if not isinstance(shaper, Shaper):
        raise ValueError(f"shaper must be a Shaper, got {type(shaper).__name__}")
    n = joint_count(n_links)
    th0, thF = per_joint("theta0", theta0, n=n), per_joint("thetaF", thetaF, n=n)
    T = per_joint("tf", tf, positive=True, n=n)
    t = np.asarray(t, dtype=float)
    out = [np.zeros((n,) + t.shape) for _ in range(3)]
    zero = np.zeros(n)
    for a, ti in zip(shaper.amplitudes, shaper.times):
        parts = profile(t - ti, zero, thF - th0, T)
        for o, p in zip(out, parts):
            o += a * p
    out[0] += th0.reshape((n,) + (1,) * t.ndim)
    return out[0], out[1], out[2]


def shaped_reference(shaper: Shaper, theta0: Any = 0.0, thetaF: Any = 0.5, tf: Any = 3.0, name: str = "ref",
                     dt: float | None = None, n_links: int | None = None) -> ct.NonlinearIOSystem:
    """The input-shaped eq. 41 move as a python-control block.

    Same outputs as `flexctl.reference.reference` (``theta_d[0..n-1]``,
    ``dtheta_d[0..n-1]``, ``ddtheta_d[0..n-1]``), so ``closed_loop(controller,
    reference=shaped_reference(...))`` takes it.

    Parameters
    ----------
    shaper : Shaper
        E.g. from `modal_shaper`.
    theta0, thetaF : float or array_like, shape (n,)
        Initial and final joint angles [rad].
    tf : float or array_like, shape (n,)
        Duration of the unshaped move [s]; the shaped one ends at ``tf + shaper.duration``.
    name : str
        Block name.
    dt : float or None
        Timebase (None joins continuous and discrete interconnects).
    n_links : int, optional
        Number of joints n (default 2).

    Examples
    --------
    >>> import numpy as np, control as ct
    >>> from flexctl.shaping import shaped_reference, modal_shaper
    >>> ref = shaped_reference(modal_shaper("ZV"))
    >>> r = ct.input_output_response(ref, np.array([0.0, 2.0, 5.0]))
    >>> np.round(r.outputs["theta_d[0]"], 4).tolist()
    [0.0, 0.2363, 0.5]
    """
    if not isinstance(shaper, Shaper):
        raise ValueError(f"shaper must be a Shaper, got {type(shaper).__name__}")
    n = joint_count(n_links)
    th0, thF = per_joint("theta0", theta0, n=n), per_joint("thetaF", thetaF, n=n)
    T = per_joint("tf", tf, positive=True, n=n)
    last: dict[str, Any] = {"t": None}

    def outfcn(t, x, u, params):
        if t != last["t"]:
            pos, vel, acc = shaped_trajectory(float(t), shaper, th0, thF, T)
            last["t"], last["y"] = t, np.concatenate((pos, vel, acc))
        return last["y"]

    outputs = [f"{b}[{i}]" for b in ("theta_d", "dtheta_d", "ddtheta_d") for i in range(n)]
    block = ct.nlsys(None, outfcn, name=name, inputs=0, outputs=outputs, dt=dt)
    block.shaper = shaper
    return block


def simulate_shaped(controller: ct.NonlinearIOSystem, shaper: Shaper, T: np.ndarray, d: np.ndarray,
                    arm: Any = None, theta0: Any = 0.0, thetaF: Any = 0.5, tf: Any = 3.0, params: Any = None,
                    substeps: int = 1, backend: str = "c", threads: int | None = None) -> Any:
    """`flexctl.loops.simulate_batch` with the input-shaped reference instead of eq. 41.

    The loop is ``closed_loop(controller, arm_plant(arm),
    shaped_reference(shaper, theta0, thetaF, tf))`` sampled at ``T[1] - T[0]``.
    ``backend="c"`` runs the compiled engine, which reads the shaped reference
    at each sample (``arm_engine_run_sampled``); ``"python"`` the batched
    Python law, as `simulate_batch` does.

    Returns
    -------
    flexctl.loops.BatchResult
        ``theta_d`` and ``dtheta_d`` are the shaped reference.

    Examples
    --------
    >>> import numpy as np
    >>> from flexctl.controllers import super_twisting
    >>> from flexctl.shaping import modal_shaper, simulate_shaped
    >>> T = np.arange(0, 0.2, 1e-3)
    >>> r = simulate_shaped(super_twisting(), modal_shaper("ZV"), T, np.zeros((2, 2, T.size)))
    >>> r.theta.shape, r.diverged.tolist()
    ((2, 200, 2), [False, False])
    """
    from ..sim.loops import simulate_batch

    if not isinstance(shaper, Shaper):
        raise ValueError(f"shaper must be a Shaper, got {type(shaper).__name__}")
    T = np.asarray(T, dtype=float)
    if T.ndim != 1 or T.size < 2 or T[0] != 0 or not T[1] > 0 or not np.allclose(np.diff(T), T[1]):
        raise ValueError("T must be a uniform 1-D grid starting at 0 with at least 2 points")
    law = getattr(controller, "law", None)
    ref = shaped_trajectory(T, shaper, theta0, thetaF, tf, n_links=getattr(law, "n_links", None))
    return simulate_batch(controller, T, d, arm, params=params, substeps=substeps, backend=backend,
                          threads=threads, reference=ref)


def plot_sensitivity(shapers: dict[str, Shaper] | Sequence[Shaper], omega: float, zeta: float = 0.0,
                     ratio: tuple[float, float] = (0.5, 1.5), ax: Any = None) -> Any:
    """Residual vibration against the frequency error ``omega'/omega`` for each shaper.

    Parameters
    ----------
    shapers : dict of label -> Shaper, or sequence of Shaper
        Shapers designed for `omega`.
    omega : float
        Design frequency [rad/s].
    zeta : float
        Damping of the mode.
    ratio : (float, float)
        Range of ``omega'/omega``.
    ax : matplotlib Axes, optional

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> from flexctl.shaping import plot_sensitivity, zv, zvd, ei
    >>> fig = plot_sensitivity([zv(2.75, 0.01), zvd(2.75, 0.01), ei(2.75, 0.01)], 2.75, 0.01)
    >>> fig.axes[0].get_ylabel(), len(fig.axes[0].lines)
    ('residual vibration $V$ [%]', 4)
    """
    import matplotlib.pyplot as plt

    items = list(shapers.items()) if isinstance(shapers, dict) else [(s.label, s) for s in shapers]
    if not items or not all(isinstance(s, Shaper) for _, s in items):
        raise ValueError("shapers must be a non-empty dict or sequence of Shaper")
    omega, zeta = _check_mode(omega, zeta)
    if not (0 < ratio[0] < ratio[1]):
        raise ValueError(f"ratio must be (low, high) with 0 < low < high, got {ratio!r}")
    if ax is None:
        fig, ax = plt.subplots(figsize=(6.5, 4))
    fig = ax.figure
    r = np.linspace(ratio[0], ratio[1], 501)
    styles = ["-", "--", "-.", ":"]
    for k, (label, s) in enumerate(items):
        ax.plot(r, 100 * residual_vibration(s, r * omega, zeta), ls=styles[k % 4], lw=2.2 - 0.3 * (k % 4),
                label=f"{label} ({s.duration:.2f} s)")
    ax.axhline(5, color="0.5", lw=0.8, ls=":")
    ax.set_xlabel(r"frequency ratio $\omega'/\omega$ [-]")
    ax.set_ylabel("residual vibration $V$ [%]")
    ax.set_title(f"Shaper sensitivity, $\\omega$ = {omega:.3g} rad/s, $\\zeta$ = {zeta:.3g}", fontsize=10)
    ax.set_ylim(0, 100)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig
