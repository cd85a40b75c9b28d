"""Modal analysis and linearization of the flexible arm.

At rest (``q' = 0``, ``delta = 0``) the arm's small motions obey::

    B(q0) q'' + C q' + K q = Q (tau + d),

with ``C = D`` plus the slope of the joint friction at zero velocity. The
natural frequencies are those of the undamped pencil ``(K, B(q0))``; the
damping ratios come from the eigenvalues of the damped state-space model.
With the joints free the n rigid-body modes (0 Hz) of an n-link arm are set
aside; with the joints locked only the elastic coordinates remain.

Every function takes an arm of any number of links and either kinetic
energy (``ArmParameters.model``). The configuration is the elbow angle
``theta2`` (``theta[1]``, the paper's two-link argument) or, for any number of
links, the joint angles ``theta`` (n,), which take precedence.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg as sla
import control as ct

from ..model.arm import FlexibleArm
from ..model.modes import damping_ratios
from ..model.params import ArmParameters, check_angle, elbow_angles
from ..blocks.plant import param_names

__all__ = [
    "elbow_angles",
    "ModalResult",
    "modal_analysis",
    "linear_matrices",
    "linearize_arm",
    "arm_from_block",
    "rest_state",
    "resonances_hz",
    "antiresonances_hz",
    "frequency_map",
]

_JOINTS = ("free", "locked")


def as_arm(arm: FlexibleArm | ArmParameters | ct.NonlinearIOSystem | None) -> FlexibleArm:
    if arm is None:
        return FlexibleArm()
    if isinstance(arm, ArmParameters):
        return FlexibleArm(arm)
    if isinstance(arm, FlexibleArm):
        return arm
    if isinstance(arm, ct.NonlinearIOSystem):
        return arm_from_block(arm)
    raise ValueError(f"arm must be FlexibleArm, ArmParameters, an arm_plant block or None, "
                     f"got {type(arm).__name__}")


def _joint_angles(arm: FlexibleArm, theta2: float = 0.0, theta1: float = 0.0,
                  theta: Any = None) -> np.ndarray:
    """The joint angles (n,): `theta` if given, else ``theta[0] = theta1``, ``theta[1] = theta2``, others 0."""
    n = arm.n_links
    if theta is not None:
        try:
            th = np.asarray(theta, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"theta must be {n} joint angles, got {theta!r}") from None
        if th.shape != (n,) or not np.all(np.isfinite(th)):
            raise ValueError(f"theta must be {n} finite joint angles (shape ({n},)), got {theta!r}")
        return th
    th = np.zeros(n)
    th[0] = check_angle(theta1, "theta1")
    if n > 1:
        th[1] = check_angle(theta2)
    elif check_angle(theta2) != 0.0:
        raise ValueError(f"theta2 must be 0 for a one-link arm, got {theta2!r}")
    return th


def rest_state(arm: FlexibleArm, theta2: float = 0.0, theta1: float = 0.0, theta: Any = None) -> np.ndarray:
    """Plant state vector of the undeformed arm at rest at ``(theta1, theta2)`` (or at joint angles `theta`)."""
    x = np.zeros(2 * arm.n_q)
    x[:arm.n_links] = _joint_angles(arm, theta2, theta1, theta)
    return x


def linear_matrices(arm: FlexibleArm, theta2: float = 0.0, theta: Any = None
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mass, damping and stiffness matrices ``(M, C, K)`` of the arm at rest.

    At elbow angle `theta2` or, for any number of links, at joint angles `theta` (n,).

    Examples
    --------
    >>> from flexctl import FlexibleArm
    >>> from flexctl.modal import linear_matrices
    >>> M, C, K = linear_matrices(FlexibleArm(), 0.0)
    >>> M.shape, bool((M == M.T).all())
    ((6, 6), True)
    """
    q0 = np.zeros(arm.n_q)
    n = arm.n_links
    q0[:n] = _joint_angles(arm, theta2, 0.0, theta)
    q0[0] = 0.0                     # the shoulder angle does not enter B
    C = arm.D.copy()
    slope = arm._viscous + arm._coulomb / arm.params.coulomb_velocity
    C[np.arange(n), np.arange(n)] += slope
    return arm.mass_matrix(q0), C, arm.K.copy()


@dataclass(frozen=True)
class ModalResult:
    """Natural frequencies, damping ratios and mode shapes of the arm.

    Attributes
    ----------
    theta2 : float
        Elbow angle of the configuration analysed [rad].
    joints : {"free", "locked"}
        Whether the joints were free (zero torque) or locked.
    frequencies_hz : ndarray
        Undamped natural frequencies of the elastic modes [Hz], ascending.
    damping_ratios : ndarray
        Damping ratio of each mode, from the damped state-space eigenvalues.
    shapes : ndarray, shape (n_modes, n_q)
        Mode vectors in generalized coordinates ``[theta, delta]``, scaled so
        that the largest tip deflection of each mode is 1 (joint entries are
        zero when the joints are locked).
    arm : FlexibleArm
        The model analysed.
    theta : ndarray, shape (n_links,)
        Joint angles of the configuration analysed [rad] (``theta[1] == theta2``).
    """

    theta2: float
    joints: str
    frequencies_hz: np.ndarray
    damping_ratios: np.ndarray
    shapes: np.ndarray
    arm: FlexibleArm
    theta: np.ndarray = None

    def __repr__(self) -> str:
        f = ", ".join(f"{x:.4g}" for x in self.frequencies_hz)
        return (f"ModalResult(joints={self.joints!r}, theta2={self.theta2:g} rad, frequencies_hz=[{f}], "
                f"{self.shapes.shape[0]} shapes over {self.shapes.shape[1]} coordinates)")

    def _repr_html_(self) -> str:
        rows = "".join(f"<tr><td>{k}</td><td>{f:.4f}</td><td>{z:.4g}</td></tr>"
                       for k, (f, z) in enumerate(zip(self.frequencies_hz, self.damping_ratios)))
        return (f"<table><caption><b>ModalResult</b>: joints {self.joints}, theta[1] = {self.theta2:g} rad"
                f"</caption><tr><th>mode</th><th>frequency [Hz]</th><th>damping ratio</th></tr>{rows}</table>")

    def deflected_shape(self, mode: int, amplitude: float = 0.1, n_points: int = 41,
                        theta1: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Planar points of every link displaced by one mode.

        The displacement field is the linearization of the kinematics along the
        mode vector (what a small vibration looks like), scaled so that the
        largest displacement of any point of the arm equals `amplitude`.

        Parameters
        ----------
        mode : int
            Index into `frequencies_hz`.
        amplitude : float
            Largest displacement of any point of the arm [m].
        n_points : int
            Points per link.
        theta1 : float
            Shoulder angle at which to draw the arm [rad].

        Returns
        -------
        tuple of ndarray, shape (n_points, 2)
            ``(x, y)`` of points along each link [m], link 0 first (two links: ``link1, link2``).
        """
        if not 0 <= mode < len(self.frequencies_hz):
            raise ValueError(f"mode must be in [0, {len(self.frequencies_hz) - 1}], got {mode!r}")
        rest = self._rest(theta1)
        eps = 1e-6
        plus = link_points(self.arm, rest + eps * self.shapes[mode], n_points)
        minus = link_points(self.arm, rest - eps * self.shapes[mode], n_points)
        base = link_points(self.arm, rest, n_points)
        disp = [(p - m) / (2 * eps) for p, m in zip(plus, minus)]
        scale = amplitude / max(np.abs(d).max() for d in disp)
        return tuple(b + scale * d for b, d in zip(base, disp))

    def _rest(self, theta1: float = 0.0) -> np.ndarray:
        """Coordinates q of the undeformed configuration analysed, with shoulder angle `theta1`."""
        arm = self.arm
        th = np.array(self.theta if self.theta is not None else [0.0, self.theta2], dtype=float)
        th[0] = theta1
        return np.r_[th, np.zeros(arm.n_delta)]

    def plot(self, amplitude: float = 0.15, axes=None):
        """Plot every mode's deflected shape over the undeformed arm; returns the figure.

        Modes are numbered from 0, like `frequencies_hz` and the signals
        (``theta[0]``); the axes are the plane's x and y [m].

        Examples
        --------
        >>> from flexctl import modal_analysis
        >>> fig = modal_analysis().plot()
        >>> fig.axes[-1].get_xlabel(), fig.axes[0].get_ylabel()
        ('$x$ [m]', '$y$ [m]')
        """
        import matplotlib.pyplot as plt

        n = len(self.frequencies_hz)
        if axes is None:
            fig, axes = plt.subplots(n, 1, figsize=(7, 2.3 * n), squeeze=False, sharex=True)
            axes = axes[:, 0]
        fig = axes[0].figure
        base = link_points(self.arm, self._rest(), 2)
        for k, ax in enumerate(axes):
            links = self.deflected_shape(k, amplitude)
            for b in base:
                ax.plot(b[:, 0], b[:, 1], color="0.7", lw=1, ls="--")
            for i, pts in enumerate(links):
                ax.plot(pts[:, 0], pts[:, 1], f"C{i}-", lw=2, label=f"link {i}")
            ax.plot([0], [0], "ko")
            ax.set_title(f"mode {k}: {self.frequencies_hz[k]:.3f} Hz, "
                         f"$\\zeta$ = {self.damping_ratios[k]:.3g}", fontsize=9)
            ax.set_ylabel("$y$ [m]")
            ax.set_aspect("equal", adjustable="datalim")
            ax.grid(True, alpha=0.3)
        axes[-1].set_xlabel("$x$ [m]")
        axes[0].legend(fontsize=8, loc="best")
        fig.suptitle(f"Mode shapes, joints {self.joints}, $\\theta_1$ = {self.theta2:.3g} rad "
                     f"\n(largest displacement drawn as {amplitude} m; modes and links numbered from 0)", fontsize=10)
        fig.tight_layout()
        return fig


def link_points(arm: FlexibleArm, q: np.ndarray, n_points: int) -> tuple[np.ndarray, ...]:
    """Points (n_points, 2) along every link for configuration `q`, link 0 first.

    The kinematics of the arm's model: for ``"exact"`` each frame turned by its
    predecessor's tip slope (`flexctl.kinetics`), for ``"first_order"`` the
    paper's linearized rotation E1.
    """
    if arm.model == "exact":
        return _exact_link_points(arm, q, n_points)
    p = arm.params
    x1 = np.linspace(0.0, p.l1, n_points)
    x2 = np.linspace(0.0, p.l2, n_points)
    w1 = q[arm.i1] @ arm.link1.shape(x1)
    w2 = q[arm.i2] @ arm.link2.shape(x2)
    e1 = np.exp(1j * q[0])
    link1 = e1 * (x1 + 1j * w1)
    r2 = link1[-1]
    rot2 = e1 * (1.0 + 1j * (arm.dphi1 @ q[arm.i1])) * np.exp(1j * q[1])
    link2 = r2 + rot2 * (x2 + 1j * w2)
    return np.column_stack([link1.real, link1.imag]), np.column_stack([link2.real, link2.imag])


def _exact_link_points(arm: FlexibleArm, q: np.ndarray, n_points: int) -> tuple[np.ndarray, ...]:
    return arm.kinetics.centre_lines(q, n_points)


def modal_analysis(arm: FlexibleArm | ArmParameters | None = None, theta2: float = 0.0,
                   joints: str = "free", theta: Any = None) -> ModalResult:
    """Natural frequencies, damping ratios and mode shapes at elbow angle `theta2`.

    Parameters
    ----------
    arm : FlexibleArm, ArmParameters or control.NonlinearIOSystem, optional
        The model (De Luca & Siciliano arm by default), or an `arm_plant`
        block (its params are used).
    theta2 : float
        Elbow angle ``theta[1]`` [rad]. The shoulder angle does not matter.
    joints : {"free", "locked"}
        ``"free"``: zero joint torque (the n rigid-body modes are dropped);
        ``"locked"``: every joint clamped, elastic coordinates only.
    theta : array_like, shape (n_links,), optional
        All joint angles [rad] (any number of links); overrides `theta2`.

    Returns
    -------
    ModalResult

    Examples
    --------
    >>> from flexctl import modal_analysis
    >>> modal_analysis(theta2=0.0, joints="free")
    ModalResult(joints='free', theta2=0 rad, frequencies_hz=[1.42, 2.647, 16.12, 29.29], 4 shapes over 6 coordinates)
    >>> modal_analysis(theta2=0.0, joints="free").frequencies_hz.round(4)
    array([ 1.4199,  2.6474, 16.1187, 29.2922])
    >>> modal_analysis(theta2=0.0, joints="locked").frequencies_hz.round(4)
    array([ 0.4381,  1.9728,  2.6689, 16.119 ])
    >>> from flexctl import arm_plant
    >>> modal_analysis(arm_plant(mp=0.2)).frequencies_hz.round(2)
    array([ 1.4 ,  2.22, 16.1 , 29.31])
    >>> from flexctl import ArmParameters
    >>> modal_analysis(ArmParameters.uniform(3, model="exact"), joints="locked").frequencies_hz[:3].round(3)
    array([0.194, 0.832, 2.05 ])
    """
    arm = as_arm(arm)
    if joints not in _JOINTS:
        raise ValueError(f"joints must be 'free' or 'locked', got {joints!r}")
    angles = _joint_angles(arm, theta2, 0.0, theta)
    M, C, K = linear_matrices(arm, theta=angles)
    idx = np.arange(arm.n_q) if joints == "free" else np.arange(arm.n_links, arm.n_q)
    Ms, Cs, Ks = (X[np.ix_(idx, idx)] for X in (M, C, K))
    lam, vecs = sla.eigh(Ks, Ms)
    n_rigid = len(idx) - arm.n_delta                    # n_links when free, 0 when locked
    lam, vecs = lam[n_rigid:], vecs[:, n_rigid:]
    omega = np.sqrt(lam)
    shapes = np.zeros((len(omega), arm.n_q))
    shapes[:, idx] = vecs.T
    tip = np.abs(shapes @ arm._tip_phi.T).max(axis=1)
    shapes /= tip[:, None]
    big = np.argmax(np.abs(shapes @ arm._tip_phi.T), axis=1)
    signs = np.sign((shapes @ arm._tip_phi.T)[np.arange(len(omega)), big])
    shapes *= signs[:, None]
    zeta = damping_ratios(Ms, Cs, Ks, omega)
    return ModalResult(float(angles[1]) if arm.n_links > 1 else 0.0, joints, omega / (2 * np.pi), zeta, shapes,
                       arm, angles)


def linearize_arm(plant: ct.NonlinearIOSystem | FlexibleArm | ArmParameters | None = None, theta2: float = 0.0,
                  theta1: float = 0.0, params: dict | None = None, name: str | None = None,
                  theta: Any = None) -> ct.StateSpace:
    """Exact linearization of an `arm_plant` block at rest, with its signal names.

    The arm at rest (undeformed, zero velocity) linearizes to
    ``M q'' + C q' + K q = Q (tau + d)`` with ``M = B(q0)`` (see
    `linear_matrices`); the output matrix is assembled from the tip
    Jacobians. This is what ``ct.linearize(plant, x0, 0, copy_names=True)``
    approximates by forward differences. Away from ``theta2 = 0`` the
    first-order coupling ``sin(theta2) delta G`` makes that approximation
    err by about ``eps * 2e4`` in the position columns of A (0.02 with the
    default ``eps = 1e-6``); this function has no such error.

    Parameters
    ----------
    plant : control.NonlinearIOSystem, FlexibleArm or ArmParameters, optional
        A block made by `flexctl.arm_plant`, or the arm it is made from
        (``arm_plant(plant)``; the De Luca & Siciliano arm by default), as
        `modal_analysis` takes it.
    theta2, theta1 : float
        Joint angles of the operating point [rad].
    params : dict, optional
        Param overrides, e.g. ``{"arm_mp": 0.2}``; the block's params are
        left unchanged.
    name : str, optional
        Name of the result; ``"<plant>_linearized"`` by default. (Not
        ``ct.linearize``'s ``"<plant>$linearized"``: matplotlib reads a pair
        of ``$`` in a plot title as mathematics.)
    theta : array_like, shape (n_links,), optional
        All joint angles of the operating point [rad] (any number of links);
        overrides `theta1` and `theta2`.

    Returns
    -------
    control.StateSpace
        With the plant's state, input and output names.

    Examples
    --------
    >>> import control as ct
    >>> from flexctl import arm_plant, linearize_arm
    >>> lin = linearize_arm(arm_plant(), theta2=0.0)
    >>> lin.input_labels[:2], lin.name
    (['tau[0]', 'tau[1]'], 'arm_linearized')
    >>> from flexctl.modal import resonances_hz
    >>> resonances_hz(lin).round(2)                 # joints free, theta2 = 0 [Hz]
    array([ 1.42,  2.65, 16.12, 29.29])
    """
    from ..blocks.plant import arm_plant

    if plant is None or isinstance(plant, (FlexibleArm, ArmParameters)):
        plant = arm_plant(plant)
    elif not isinstance(plant, ct.NonlinearIOSystem):
        raise ValueError(f"plant must be an arm_plant block, FlexibleArm, ArmParameters or None, "
                         f"got {type(plant).__name__}")
    arm = arm_from_block(plant, params)
    n, nl = arm.n_q, arm.n_links
    angles = _joint_angles(arm, theta2, theta1, theta)
    M, C, K = linear_matrices(arm, theta=angles)
    A = np.block([[np.zeros((n, n)), np.eye(n)],
                  [-np.linalg.solve(M, K), -np.linalg.solve(M, C)]])
    Q = np.zeros((n, nl))
    Q[:nl, :nl] = np.eye(nl)
    Bu = np.vstack([np.zeros((n, 2 * nl)), np.linalg.solve(M, np.hstack([Q, Q]))])
    q0 = np.zeros(n)
    q0[:nl] = angles
    Cy = _output_matrix(arm, q0)
    return ct.ss(A, Bu, Cy, np.zeros((Cy.shape[0], 2 * nl)), name=name or f"{plant.name}_linearized",
                 states=plant.state_labels, inputs=plant.input_labels, outputs=plant.output_labels)


def _output_matrix(arm: FlexibleArm, q0: np.ndarray) -> np.ndarray:
    """Output matrix of the plant at rest, rows in `plant_signals` order."""
    n, nl = arm.n_q, arm.n_links
    eye = np.eye(2 * n)
    theta, dtheta = eye[0:nl], eye[n:n + nl]
    delta, ddelta = eye[nl:n], eye[n + nl:]
    Jt, Jd = arm.jacobians(q0)
    tip = np.hstack([Jt, Jd, np.zeros((2, n))])
    w = np.hstack([arm._tip_phi, np.zeros((nl, n))])
    angle = theta + w / arm._lengths[:, None]
    return np.vstack([theta, dtheta, delta, ddelta, tip, angle, w])


def arm_from_block(plant: ct.NonlinearIOSystem, params: dict | None = None) -> FlexibleArm:
    """The `FlexibleArm` an `arm_plant` block simulates with the given param overrides.

    The number of links is that of the block's ``theta[i]`` states. The
    block's params give every flat field; the modes per link and the model
    (which are not params) are those of the arm the block was built from,
    or, for a block that does not say, ``n_delta / n_links`` modes per link
    and `ArmParameters`' default model.

    Examples
    --------
    >>> from flexctl import ArmParameters, arm_plant
    >>> from flexctl.modal import arm_from_block
    >>> a = arm_from_block(arm_plant(ArmParameters(n_modes=(2, 3), model="exact")), {"arm_EI2": 2.0})
    >>> a.modes_per_link, a.model, a.params.EI2
    ((2, 3), 'exact', 2.0)
    """
    labels = list(getattr(plant, "state_labels", []))
    nl = sum(1 for s in labels if s.startswith("theta["))
    if nl < 1 or labels[:nl] != [f"theta[{i}]" for i in range(nl)] or not hasattr(plant, "params"):
        raise ValueError(f"plant must be an arm_plant block, got states {labels[:3]}")
    values = {**plant.params, **(params or {})}
    fields_ = {k: f for k, f in param_names(plant.name, nl).items() if k in values}
    if not fields_:
        raise ValueError(f"plant {plant.name!r} has no '{plant.name}_*' arm params")
    built = _block_arm(plant)
    changes = {f: values[k] for k, f in fields_.items()}
    try:
        if built is not None and built.n_links == nl and built.n_q == plant.nstates // 2:
            p = built.params.replace(**changes)
        else:
            nd = plant.nstates // 2 - nl
            counts = [nd // nl + (1 if i < nd % nl else 0) for i in range(nl)]
            p = ArmParameters(n_links=nl, n_modes=counts, **changes)
    except ValueError as exc:
        raise ValueError(f"params of {plant.name!r}: {exc}") from None
    return FlexibleArm(p)


def _block_arm(plant: ct.NonlinearIOSystem) -> FlexibleArm | None:
    """The `FlexibleArm` an `arm_plant` block (or its `zoh_plant`) was built from, if it can be found.

    ``plant.arm`` when the block carries it; otherwise the default arm of the
    block's param resolver (`flexctl.plant`), found in its update function.
    """
    arm = getattr(plant, "arm", None)
    if isinstance(arm, FlexibleArm):
        return arm
    from ..blocks.plant import ArmResolver

    todo, seen = [getattr(plant, "updfcn", None), getattr(plant, "outfcn", None)], set()
    while todo:
        f = todo.pop()
        if f is None or id(f) in seen:
            continue
        seen.add(id(f))
        for cell in getattr(f, "__closure__", None) or ():
            try:
                v = cell.cell_contents
            except ValueError:
                continue
            if isinstance(v, ArmResolver):
                return v.default
            if callable(v) and len(seen) < 16:
                todo.append(v)
    return None


def resonances_hz(sys: ct.StateSpace) -> np.ndarray:
    """Natural frequencies of the oscillatory poles of `sys` [Hz], ascending."""
    p = np.asarray(sys.poles())
    p = p[p.imag > 0]
    return np.sort(np.abs(p)) / (2 * np.pi)


def antiresonances_hz(sys: ct.StateSpace, output: str, input: str) -> np.ndarray:
    """Anti-resonances of one channel: natural frequencies of its complex zeros [Hz].

    Parameters
    ----------
    sys : control.StateSpace
        A named linear system (e.g. from `linearize_arm`).
    output, input : str
        Signal names, e.g. ``"tip_deflection[0]"`` and ``"tau[0]"``.
    """
    try:
        iy, iu = sys.output_labels.index(output), sys.input_labels.index(input)
    except ValueError:
        raise ValueError(f"no channel {input!r} -> {output!r} in {sys.name}") from None
    siso = ct.ss(sys.A, sys.B[:, [iu]], sys.C[[iy], :], sys.D[[iy], [iu]])
    z = np.asarray(ct.zeros(siso))
    z = z[np.isfinite(z)]
    z = z[z.imag > 1e-9 * max(1.0, np.abs(z).max(initial=1.0))]
    return np.sort(np.abs(z)) / (2 * np.pi)


def frequency_map(arm: FlexibleArm | ArmParameters | None = None, theta2: np.ndarray | None = None,
                  joints: str = "free") -> tuple[np.ndarray, np.ndarray]:
    """Natural frequencies [Hz] over a grid of elbow angles ``theta[1]`` (the other joints at 0).

    Examples
    --------
    >>> from flexctl import ArmParameters
    >>> from flexctl.modal import frequency_map
    >>> grid, f = frequency_map(ArmParameters.uniform(3, model="exact"), [0.0, 1.0])
    >>> f.shape
    (2, 6)

    Returns
    -------
    theta2 : ndarray, shape (m,)
    frequencies_hz : ndarray, shape (m, n_modes)
    """
    arm = as_arm(arm)
    grid = np.linspace(-np.pi, np.pi, 73) if theta2 is None else np.asarray(theta2, dtype=float)
    freqs = np.array([modal_analysis(arm, t, joints).frequencies_hz for t in grid])
    return grid, freqs
