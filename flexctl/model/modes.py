"""Clamped-mass assumed modes of a flexible link.

Each link is an Euler-Bernoulli beam, clamped to its hub at x = 0 and
carrying a tip mass M and a tip inertia J at x = l::

    EI phi'''' = rho omega^2 phi,
    phi(0) = phi'(0) = 0,
    EI phi''(l) = J omega^2 phi'(l),   EI phi'''(l) = -M omega^2 phi(l).

With lambda = beta l, mu = M/(rho l) and j = J/(rho l^3) the frequency
equation is::

    1 + cos(lam) cosh(lam) + mu lam (cos(lam) sinh(lam) - sin(lam) cosh(lam))
      - j lam^3 (cos(lam) sinh(lam) + sin(lam) cosh(lam))
      + mu j lam^4 (1 - cos(lam) cosh(lam)) = 0,

and omega = beta^2 sqrt(EI/rho). The modes are normalized as De Luca &
Siciliano do, so that the "mass" of every mode is the link mass::

    int rho phi_j phi_k dx + M phi_j(l) phi_k(l) + J phi'_j(l) phi'_k(l) = rho l delta_jk,

and signed so that v = int rho phi dx > 0.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.optimize import brentq

from .params import ArmParameters

__all__ = ["damping_ratios", 
    "LinkModes",
    "gauss_points",
    "frequency_equation",
    "frequency_roots",
    "clamped_mass_modes",
    "arm_modes",
    "tip_loads",
]

# Gauss-Legendre rule used for the modal integrals: exact to machine
# precision for the smooth, at most 4-mode shape functions used here.
_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(64)


def frequency_equation(lam: float | np.ndarray, mu: float, j: float) -> float | np.ndarray:
    """Left-hand side of the clamped-mass frequency equation, divided by cosh(lam).

    Dividing by ``cosh`` keeps the function bounded; its roots are unchanged.

    Parameters
    ----------
    lam : float or array
        Dimensionless frequency ``beta * l``.
    mu, j : float
        Tip mass ratio ``M / (rho l)`` and tip inertia ratio ``J / (rho l^3)``.

    Examples
    --------
    >>> from flexctl.modes import frequency_equation
    >>> bool(abs(frequency_equation(1.875104069, 0.0, 0.0)) < 1e-8)   # clamped-free
    True
    """
    lam = np.asarray(lam, dtype=float)
    c, s = np.cos(lam), np.sin(lam)
    th = np.tanh(lam)
    sech = 1.0 / np.cosh(lam)
    return (sech + c
            + mu * lam * (c * th - s)
            - j * lam**3 * (c * th + s)
            + mu * j * lam**4 * (sech - c))


def frequency_roots(mu: float, j: float, n: int) -> np.ndarray:
    """First `n` positive roots ``lam = beta l`` of the frequency equation.

    Roots are bracketed by a sign-change scan and refined with Brent's method
    to ``1e-14``.

    Examples
    --------
    >>> from flexctl.modes import frequency_roots
    >>> frequency_roots(0.0, 0.0, 2).round(6)
    array([1.875104, 4.694091])
    """
    if mu < 0 or j < 0 or not np.isfinite(mu) or not np.isfinite(j):
        raise ValueError(f"frequency_roots: mu and j must be finite and >= 0, got mu={mu!r}, j={j!r}")
    step = 0.01
    roots: list[float] = []
    lo = 1e-6
    f_lo = float(frequency_equation(lo, mu, j))
    while len(roots) < n:
        grid = lo + step * np.arange(1, 2001)
        vals = frequency_equation(grid, mu, j)
        prev_x, prev_f = lo, f_lo
        for x, fx in zip(grid, vals):
            if prev_f == 0.0:
                roots.append(prev_x)
            elif np.sign(fx) != np.sign(prev_f):
                roots.append(brentq(frequency_equation, prev_x, x, args=(mu, j), xtol=1e-14, rtol=1e-15))
            if len(roots) == n:
                break
            prev_x, prev_f = x, fx
        lo, f_lo = float(grid[-1]), float(vals[-1])
        if lo > 200.0:  # pragma: no cover - would need absurd parameters
            raise RuntimeError(f"frequency_roots: fewer than {n} roots below lam = 200")
    return np.array(roots[:n])


@dataclass(frozen=True)
class LinkModes:
    """Assumed modes of one link, with the modal data the dynamics need.

    Attributes
    ----------
    length, rho, EI : float
        The link's length [m], density [kg/m] and rigidity [N m^2].
    tip_mass, tip_inertia : float
        The tip load used in the boundary conditions [kg], [kg m^2].
    lam : ndarray
        Roots ``beta l`` of the frequency equation.
    coeffs : ndarray, shape (n, 2)
        ``(C1, C2)`` of ``phi = C1 (cos bx - cosh bx) + C2 (sin bx - sinh bx)``.
    """

    length: float
    rho: float
    EI: float
    tip_mass: float
    tip_inertia: float
    lam: np.ndarray
    coeffs: np.ndarray

    @property
    def n(self) -> int:
        """Number of modes."""
        return len(self.lam)

    @property
    def beta(self) -> np.ndarray:
        """Wavenumbers ``beta = lam / l`` [1/m]."""
        return self.lam / self.length

    @property
    def omega(self) -> np.ndarray:
        """Clamped-mass natural frequencies [rad/s]."""
        return self.beta**2 * np.sqrt(self.EI / self.rho)

    @property
    def frequency_hz(self) -> np.ndarray:
        """Clamped-mass natural frequencies [Hz]."""
        return self.omega / (2 * np.pi)

    def derivative(self, x: float | np.ndarray, order: int = 0) -> np.ndarray:
        """Shape functions or their x-derivatives at `x`; shape ``(n,) + x.shape``.

        Parameters
        ----------
        x : float or array
            Positions along the link, ``0 <= x <= l`` [m].
        order : int
            0 for phi, 1 for phi', 2 for phi'', 3 for phi'''.
        """
        x = np.asarray(x, dtype=float)
        b = self.beta.reshape((-1,) + (1,) * x.ndim)
        bx = b * x
        trig = [np.cos(bx), -np.sin(bx), -np.cos(bx), np.sin(bx)]
        hyp = [np.cosh(bx), np.sinh(bx), np.cosh(bx), np.sinh(bx)]
        # d^k/dx^k of (cos - cosh) and (sin - sinh)
        f1 = trig[order % 4] - hyp[order % 4]
        f2 = -trig[(order + 1) % 4] - hyp[(order + 1) % 4]
        c1 = self.coeffs[:, 0].reshape(b.shape)
        c2 = self.coeffs[:, 1].reshape(b.shape)
        return b**order * (c1 * f1 + c2 * f2)

    def shape(self, x: float | np.ndarray) -> np.ndarray:
        """Mode shapes phi_j(x), shape ``(n,) + x.shape``, for plots."""
        return self.derivative(x, 0)

    @property
    def phi_e(self) -> np.ndarray:
        """Tip values phi_j(l)."""
        return self.derivative(self.length, 0)

    @property
    def dphi_e(self) -> np.ndarray:
        """Tip slopes phi'_j(l) [1/m]."""
        return self.derivative(self.length, 1)

    def integral(self, weight_power: int) -> np.ndarray:
        """``int_0^l rho x^p phi_j(x) dx`` for ``p = weight_power``."""
        x, w = self._quadrature()
        return self.rho * (self.shape(x) * x**weight_power) @ w

    @property
    def v(self) -> np.ndarray:
        """Modal first integrals ``int rho phi dx`` [kg]."""
        return self.integral(0)

    @property
    def w(self) -> np.ndarray:
        """Modal moment integrals ``int rho x phi dx`` [kg m]."""
        return self.integral(1)

    def mass_matrix(self) -> np.ndarray:
        """The normalization inner product of the modes (``rho l I`` by construction)."""
        x, w = self._quadrature()
        phi = self.shape(x)
        return (self.rho * (phi * w) @ phi.T
                + self.tip_mass * np.outer(self.phi_e, self.phi_e)
                + self.tip_inertia * np.outer(self.dphi_e, self.dphi_e))

    def stiffness_matrix(self) -> np.ndarray:
        """``int EI phi_j'' phi_k'' dx``; equals ``rho l diag(omega^2)``."""
        x, w = self._quadrature()
        curv = self.derivative(x, 2)
        return self.EI * (curv * w) @ curv.T

    def _quadrature(self) -> tuple[np.ndarray, np.ndarray]:
        half = 0.5 * self.length
        return half * (_GL_NODES + 1.0), half * _GL_WEIGHTS

    def gauss(self, points: int) -> tuple[np.ndarray, np.ndarray]:
        """A `points`-point Gauss-Legendre rule on ``[0, l]``: nodes [m] and weights [m].

        The second-order terms of the field (foreshortening in
        `flexctl.kinetics`, the curvature energy in `flexctl.bending`) are
        summed over such a rule, with `gauss_points` nodes per link.

        Examples
        --------
        >>> from flexctl import ArmParameters
        >>> from flexctl.modes import arm_modes
        >>> x, w = arm_modes(ArmParameters())[0].gauss(4)
        >>> round(float(w.sum()), 12), bool(0 < x.min() and x.max() < 0.5)
        (0.5, True)
        """
        if isinstance(points, bool) or not isinstance(points, (int, np.integer)) or points < 1:
            raise ValueError(f"LinkModes.gauss: points must be an int >= 1, got {points!r}")
        nodes, weights = np.polynomial.legendre.leggauss(int(points))
        half = 0.5 * self.length
        return half * (nodes + 1.0), half * weights


def gauss_points(max_modes: int) -> int:
    """Gauss points per link of the second-order terms for an arm of at most `max_modes` modes per link.

    ``8 + 4 * max_modes``: the integrands are products of four mode-shape
    factors, so the rule grows with the highest wavenumber. With it the
    foreshortened B(q) and h, and the curvature energy, differ from a
    40-point rule by <= 1e-13 relative (2 modes) and <= 1e-11 (4 modes)
    (tests/test_bending.py, tests/test_kinetics.py).

    Examples
    --------
    >>> from flexctl.modes import gauss_points
    >>> gauss_points(2), gauss_points(4)
    (16, 24)
    """
    return 8 + 4 * int(max_modes)


def _null_vector(lam: float, mu: float, j: float) -> np.ndarray:
    """(C1, C2) solving the tip boundary conditions at a root (unit l, rho, EI).

    With l = rho = EI = 1, omega^2 = lam^4, M = mu and J = j.
    """
    c, s, ch, sh = np.cos(lam), np.sin(lam), np.cosh(lam), np.sinh(lam)
    w2 = lam**4
    moment = lam**2 * np.array([-(c + ch), -(s + sh)]) - j * w2 * lam * np.array([-(s + sh), c - ch])
    shear = lam**3 * np.array([s - sh, -(c + ch)]) + mu * w2 * np.array([c - ch, s - sh])
    row = moment if np.linalg.norm(moment) >= np.linalg.norm(shear) else shear
    vec = np.array([row[1], -row[0]])
    return vec / np.linalg.norm(vec)


def clamped_mass_modes(length: float, rho: float, EI: float, tip_mass: float,
                       tip_inertia: float, n_modes: int) -> LinkModes:
    """Compute the first `n_modes` clamped-mass modes of a link.

    Examples
    --------
    >>> from flexctl.modes import clamped_mass_modes
    >>> m = clamped_mass_modes(0.5, 0.2, 1.0, 0.1, 5e-4, 2)
    >>> m.frequency_hz.round(2)
    array([ 2.18, 15.91])
    """
    mu = tip_mass / (rho * length)
    j = tip_inertia / (rho * length**3)
    lam = frequency_roots(mu, j, n_modes)
    raw = np.array([_null_vector(x, mu, j) for x in lam])
    modes = LinkModes(length, rho, EI, tip_mass, tip_inertia, lam, raw)
    # Normalize to link mass and fix the sign so that v > 0.
    scale = np.sqrt(rho * length / np.diag(modes.mass_matrix()))
    scale *= np.sign(modes.v)
    return LinkModes(length, rho, EI, tip_mass, tip_inertia, lam, raw * scale[:, None])


def tip_loads(p: ArmParameters) -> tuple[tuple[float, float], ...]:
    """Tip mass and inertia of each link in the nominal (straight) configuration.

    Link i carries everything beyond joint i+1: the hubs, links and payload
    outboard of it, as mass ``M_i`` and as inertia ``J_i`` about joint i+1
    with the outboard links straight. The last link carries the payload,
    ``(mp, Jp)``. For the two-link arm, ``M_1 = mh2 + m2 + mp`` and
    ``J_1 = Jh2 + rho2 l2^3 / 3 + Jp + mp l2^2``.

    Examples
    --------
    >>> from flexctl import ArmParameters
    >>> from flexctl.modes import tip_loads
    >>> [tuple(round(v, 6) for v in load) for load in tip_loads(ArmParameters())]
    [(1.2, 0.133833), (0.1, 0.0005)]
    """
    loads = []
    for i in range(p.n_links):
        M, J, s = 0.0, 0.0, 0.0          # s: distance of the current joint from joint i+1
        for link in p.links[i + 1:]:
            M += link.hub_mass + link.mass
            J += link.hub_inertia + link.hub_mass * s**2
            J += link.rho * ((s + link.length)**3 - s**3) / 3.0
            s += link.length
        loads.append((M + p.mp, J + p.Jp + p.mp * s**2))
    return tuple(loads)


@lru_cache(maxsize=64)
def arm_modes(p: ArmParameters) -> tuple[LinkModes, ...]:
    """Assumed modes of every link of the arm described by `p`, link 0 first.

    Examples
    --------
    >>> from flexctl import ArmParameters
    >>> from flexctl.modes import arm_modes
    >>> link1, link2 = arm_modes(ArmParameters())
    >>> link1.frequency_hz.round(2), link2.frequency_hz.round(2)
    (array([0.48, 1.8 ]), array([ 2.18, 15.91]))
    """
    return tuple(clamped_mass_modes(link.length, link.rho, link.EI, M, J, link.n_modes)
                 for link, (M, J) in zip(p.links, tip_loads(p)))


def damping_ratios(M: np.ndarray, C: np.ndarray, K: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """Damping ratio of the damped eigenvalue nearest to each natural frequency.

    `M`, `C`, `K` are the mass, damping and stiffness matrices of ``M x'' + C x' + K x = 0`` and
    `omega` the undamped natural frequencies [rad/s] whose damped eigenvalues are wanted.

    Examples
    --------
    >>> import numpy as np
    >>> from flexctl.model.modes import damping_ratios
    >>> damping_ratios(np.eye(1), 0.2 * np.eye(1), np.eye(1), np.array([1.0])).round(12).tolist()
    [0.1]
    """
    n = len(M)
    A = np.block([[np.zeros((n, n)), np.eye(n)],
                  [-np.linalg.solve(M, K), -np.linalg.solve(M, C)]])
    ev = np.linalg.eigvals(A)
    ev = ev[ev.imag > 0]
    zeta = np.empty(len(omega))
    for k, w in enumerate(omega):
        nearest = ev[np.argmin(np.abs(np.abs(ev) - w))]
        zeta[k] = -nearest.real / abs(nearest)
    return zeta
