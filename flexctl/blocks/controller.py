"""Shared machinery that turns a batched control law into a python-control block.

A control law (`ControlLaw`) works on arrays with a leading batch axis and
returns, for controller states ``z`` and measured signals, the torque, the
sliding variable and ``dz/dt``. `controller_block` wraps one law as a
`ControllerBlock`, a `control.NonlinearIOSystem` that holds its own copy of
the law (``.law``) and its options through copies:

- inputs (wired by name to `flexctl.arm_plant` and `flexctl.reference`):
  ``theta[0..n-1], dtheta[0..n-1], delta[*], ddelta[*], theta_d[0..n-1],
  dtheta_d[0..n-1], ddtheta_d[0..n-1]`` for the n joints of the nominal arm;
- outputs ``tau[0..n-1]`` and ``s[0..n-1]`` (the sliding variables);
- params ``f"{name}_{gain}"`` (per-joint gains are arrays of shape (n,); a
  scalar given to a factory is used for every joint);
- ``dt = 0``: the law's states are ODE states (``z' = rate``);
  ``dt = Ts > 0``: a sampled-data controller, ``z_{k+1} = z_k + Ts rate_k``
  (explicit Euler, as real SMC implementations update their integrators),
  output held by the discrete plant over the period (zero-order hold).

Mid-sample prediction. Under a zero-order hold the torque computed at t_k
is applied until t_k + Ts while the elastic state moves on. The reduced
joint-2 inertia is ~2e-4 kg m^2, so the stale cancellation of the elastic
forces ``h_r(q_k)`` acts on joint 2 with a gain ~4e3 and, being a delay,
removes damping: with linear reaching gains (K = 10 1/s) the 0.44 Hz mode of
link 1 becomes unstable at Ts = 1 ms (growth +0.04 1/s against structural
decay -0.028 1/s). Evaluating the equivalent control at ``q + (Ts/2) q'``
(the mid-sample configuration, velocity held) cancels the first-order hold
error and restores the structural damping (-0.025 1/s), at no extra cost.
Sampled-data blocks do this by default (``midpoint=True``).

``outfcn`` is a pure function of ``(x, u, params)``; repeated calls with the
same arguments (python-control evaluates outputs several times per step) are
served from a one-entry cache keyed by those arguments.
"""

from __future__ import annotations

import copy
import dataclasses
import warnings
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
import control as ct

from .plant import plant_signals
from ..signals.reference import per_joint
from ..laws.equivalent_control import EquivalentControl
from ..laws.sliding_surface import SurfaceState, sliding_surface
from ..model.arm import FlexibleArm

# python-control evaluates each block's output 2-3 times per step with
# different trial inputs (zero first); a few entries cover one step.
_CACHE_SIZE = 4

__all__ = ["Signals", "ControlLaw", "HardSwitchWarning", "DEFAULT_TAU_MAX", "default_tau_max", "controller_block",
           "ControllerBlock",
           "controller_inputs", "check_dt"]


def controller_inputs(n_modes: int | tuple[int, ...] = 2, n_links: int = 2) -> list[str]:
    """Input names of every controller block, in order.

    The plant's state outputs (`flexctl.plant.plant_signals`) followed by the
    reference's outputs (`flexctl.reference.reference`).

    Parameters
    ----------
    n_modes : int or tuple of int
        Modes per link: one count for every link, or one per link.
    n_links : int
        Number of joints.

    Examples
    --------
    >>> from flexctl.controllers.block import controller_inputs
    >>> names = controller_inputs(2)
    >>> names[:2], names[-1], len(names)
    (['theta[0]', 'theta[1]'], 'ddtheta_d[1]', 18)
    >>> len(controller_inputs((1, 2, 3), n_links=3))
    27
    """
    plant = plant_signals(tuple(n_modes) if isinstance(n_modes, list) else n_modes, n_links)
    vec = lambda b: [f"{b}[{i}]" for i in range(n_links)]  # noqa: E731
    return plant.names("outputs")[:len(plant.states)] + vec("theta_d") + vec("dtheta_d") + vec("ddtheta_d")


def check_dt(dt: float) -> float:
    """Validate a controller timebase: 0 (continuous) or Ts > 0 [s].

    Examples
    --------
    >>> from flexctl.controllers.block import check_dt
    >>> check_dt(1e-3)
    0.001
    >>> check_dt(-1.0)
    Traceback (most recent call last):
    ...
    ValueError: dt must be 0 (continuous) or a sample time Ts > 0, got -1.0
    """
    if isinstance(dt, bool) or not isinstance(dt, (int, float)) or not np.isfinite(dt) or dt < 0:
        raise ValueError(f"dt must be 0 (continuous) or a sample time Ts > 0, got {dt!r}")
    return float(dt)


@dataclass(frozen=True)
class Signals:
    """Measured signals for a batch (each array has a leading batch axis)."""

    q: np.ndarray
    dq: np.ndarray
    theta_d: np.ndarray
    dtheta_d: np.ndarray
    ddtheta_d: np.ndarray

    @classmethod
    def from_inputs(cls, u: np.ndarray, n_delta: int, n_links: int = 2) -> "Signals":
        """Split the block input vector(s) ``u`` (nb, n_in) into signals (`n_links` joints)."""
        u = np.atleast_2d(u)
        n = n_links
        iq, idq, r = _input_index(n_delta, n)
        return cls(u[:, iq], u[:, idq], u[:, r:r + n], u[:, r + n:r + 2 * n], u[:, r + 2 * n:r + 3 * n])


@lru_cache(maxsize=8)
def _input_index(n_delta: int, n_links: int = 2) -> tuple[np.ndarray, np.ndarray, int]:
    """Positions of q and q' in the controller input vector, and of the reference."""
    nd, n = n_delta, n_links
    iq = np.r_[0:n, 2 * n:2 * n + nd]
    idq = np.r_[n:2 * n, 2 * n + nd:2 * n + 2 * nd]
    return iq, idq, 2 * n + 2 * nd


#: Default per-joint torque limit of the controller factories [N m]. The paper's move
#: (0 -> 0.5 rad in 3 s, sigma = 0) peaks at 0.78 N m on joint 1 and 0.31 N m on joint 2
#: with every controller here (the paper's torque figure shows 0.6-0.8 N m); the limit is
#: about 2.5 times that, leaving room to reject disturbances while excluding the tens of
#: N m that high-gain laws command under noise. docs/controllers.md argues the numbers.
DEFAULT_TAU_MAX = (2.0, 0.8)


def default_tau_max(n_links: int) -> np.ndarray:
    """The factories' default torque limit for `n_links` joints [N m], shape (n_links,).

    `DEFAULT_TAU_MAX` for the paper's two joints; for another number of joints,
    joint 0 keeps the paper's joint-1 value (2.0 N m) and every joint i >= 1
    takes the paper's joint-2 value (0.8 N m): the limits of the paper's
    actuators, placed along the chain. They are not scaled with the load: on
    three paper links the rigid-body torque of the eq. 41 move 0 -> 0.5 rad
    in 3 s on every joint peaks at (1.11, 0.61, 0.18) N m, against (0.28,
    0.11) N m on two, so a large move of a longer chain may saturate; give
    `tau_max` explicitly there (None: no limit).

    Examples
    --------
    >>> from flexctl.controllers.block import default_tau_max
    >>> default_tau_max(2).tolist(), default_tau_max(3).tolist()
    ([2.0, 0.8], [2.0, 0.8, 0.8])
    """
    if isinstance(n_links, bool) or not isinstance(n_links, (int, np.integer)) or n_links < 1:
        raise ValueError(f"n_links must be a positive int, got {n_links!r}")
    if n_links == 2:
        return np.array(DEFAULT_TAU_MAX)
    return np.array([DEFAULT_TAU_MAX[0]] + [DEFAULT_TAU_MAX[1]] * (int(n_links) - 1))


class HardSwitchWarning(UserWarning):
    """A continuous-time block with a discontinuous (hard-sign) law was built."""


class ControlLaw:
    """Base class of the batched control laws.

    Subclasses set `gain_names`, `state_vectors` (per-joint state vectors,
    e.g. ``("z",)`` gives the states ``z[0..n-1]``; or override
    `make_state_names`) and implement `law`. Common
    gains: ``lam`` (surface slope, 1/s), ``kappa`` (elastic surface weight,
    dimensionless, 0 = joint surface). Per-joint gains and ``tau_max`` have
    shape ``(n_links,)``, the nominal arm's number of joints (a scalar is used
    for every joint); ``tau_max=DEFAULT_TAU_MAX`` means `default_tau_max`.
    """

    gain_names: tuple[str, ...] = ()
    #: The value of each gain a law is not given (`validate` fills them in).
    default_gains: dict[str, Any] = {}
    #: Per-joint state vectors of the law, in order.
    state_vectors: tuple[str, ...] = ()
    #: The law's state names (set from `make_state_names` for the nominal arm's joints).
    state_names: tuple[str, ...] = ()
    #: Look-ahead [s] of the equivalent control: evaluated at ``q + prediction q'``.
    #: `controller_block` sets Ts/2 for a sampled-data block (mid-sample
    #: prediction, see the module docstring), 0 in continuous time.
    prediction: float = 0.0

    def __init__(self, nominal: Any = None, decoupling: str = "reduced", tau_max: Any = None,
                 **gains: Any) -> None:
        self.ec = EquivalentControl(nominal, decoupling)
        self.model: FlexibleArm = self.ec.model
        #: Number of joints of the nominal arm (the shape of every per-joint gain).
        self.n_links: int = self.model.n_links
        self.decoupling = decoupling
        n = self.n_links
        self.state_names = self.make_state_names(n)
        if tau_max is DEFAULT_TAU_MAX:
            tau_max = default_tau_max(n)
        #: Per-joint torque limit [N m] (actuator saturation), inf = none.
        self.tau_max = (np.full(n, np.inf) if tau_max is None
                        else per_joint("tau_max", tau_max, positive=True, n=n))
        self._neg_tau_max = -self.tau_max
        self._limited = bool(np.isfinite(self.tau_max).any())
        unknown = set(gains) - set(self.gain_names)
        if unknown:
            raise ValueError(f"{type(self).__name__}: unknown gain(s) {sorted(unknown)}; "
                             f"known: {list(self.gain_names)}")
        self.defaults = self.validate(gains)

    # -- to be provided by subclasses ------------------------------------
    def make_state_names(self, n_links: int) -> tuple[str, ...]:
        """State names for `n_links` joints: each of `state_vectors` over the joints."""
        return tuple(f"{b}[{i}]" for b in self.state_vectors for i in range(n_links))

    def validate(self, gains: dict[str, Any]) -> dict[str, Any]:
        """Return validated gains (defaults filled in); raise ValueError naming the gain."""
        raise NotImplementedError

    def law(self, z: np.ndarray, st: SurfaceState, sig: Signals, g: dict[str, Any]
            ) -> tuple[np.ndarray, np.ndarray]:
        """Return ``(v, dz/dt)``: the commanded acceleration correction and state rate."""
        raise NotImplementedError

    def hard_switch(self, g: dict[str, Any]) -> bool:
        """Whether the law switches discontinuously (a hard sign) with gains `g`."""
        return False

    def initial_state(self) -> np.ndarray:
        """Initial controller state (zeros)."""
        return np.zeros(len(self.state_names))

    # -- shared ---------------------------------------------------------
    def surface(self, sig: Signals, g: dict[str, Any]) -> SurfaceState:
        """Sliding surface of this law for the batch `sig`."""
        n = self.n_links
        th, dth = sig.q[:, :n], sig.dq[:, :n]
        kappa = g["kappa"]
        if not any(kappa.tolist()):
            return sliding_surface(th, dth, sig.theta_d, sig.dtheta_d, sig.ddtheta_d, g["lam"])
        arm = self.model
        return sliding_surface(th, dth, sig.theta_d, sig.dtheta_d, sig.ddtheta_d, g["lam"],
                               g["kappa"], arm.tip_deflections(sig.q), arm.tip_deflections(sig.dq), arm.lengths)

    def evaluate(self, z: np.ndarray, sig: Signals, g: dict[str, Any],
                 st: SurfaceState | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Torque (nb, n), sliding variable (nb, n) and state rate (nb, nz).

        `st` may pass the precomputed surface of `sig` (it depends on `sig` and `g` only).
        """
        st = self.surface(sig, g) if st is None else st
        v, rate = self.law(z, st, sig, g)
        q = sig.q if self.prediction == 0 else sig.q + self.prediction * sig.dq
        tau = self.ec.torque(q, sig.dq, st.a_r + v, rest=st.rest)
        if self._limited:           # np.minimum/np.maximum: the same as np.clip, without its dispatch cost
            tau = np.minimum(np.maximum(tau, self._neg_tau_max), self.tau_max)
        return tau, st.s, rate


class _Evaluator:
    """Resolves block params into gains and caches the last evaluation."""

    def __init__(self, law: ControlLaw, name: str, backend: str = "python") -> None:
        self.law, self.block, self.backend = law, name, backend
        self.c = None
        if backend == "c":      # the law's C twin (flexctl.engine), one point at a time
            from ..native.engine import CController

            self.c = CController(law)
            self._index = _input_index(law.model.n_delta, law.n_links)
        self.keys = tuple(f"{name}_{g}" for g in law.gain_names)
        self.names = law.gain_names
        self._vals: tuple = tuple(law.defaults[g] for g in law.gain_names)
        self._gains = law.defaults
        self._cache: dict[tuple, tuple] = {}
        self._params: dict | None = None
        self._rest_for: dict | None = None
        self._n_inputs = 2 * (law.n_links + law.model.n_delta) + 3 * law.n_links
        self._zero_key = np.zeros(self._n_inputs).tobytes()
        self._rest_signals: tuple = ()

    def __deepcopy__(self, memo: dict) -> "_Evaluator":
        # A fresh evaluator of the copied law (its caches and C twin are not shared, nor copied).
        return _Evaluator(copy.deepcopy(self.law, memo), self.block, self.backend)

    def gains(self, params: dict[str, Any]) -> dict[str, Any]:
        if params is self._params:      # python-control passes one dict per simulation
            return self._gains
        vals = tuple(params.get(k, self.law.defaults[n]) for k, n in zip(self.keys, self.names))
        if any(a is not b for a, b in zip(vals, self._vals)):
            try:
                self._gains = self.law.validate(dict(zip(self.names, vals)))
            except ValueError as exc:
                raise ValueError(f"block {self.block!r} params: {exc}") from None
            self._vals = vals
            self._cache.clear()
        self._params = params
        return self._gains

    def _rest(self, u: np.ndarray, g: dict[str, Any]) -> tuple[Signals, SurfaceState]:
        if self._rest_for is not g:
            sig = Signals.from_inputs(np.zeros_like(u), self.law.model.n_delta, self.law.n_links)
            st = dataclasses.replace(self.law.surface(sig, g), rest=True)
            self._rest_signals, self._rest_for = (sig, st), g
        return self._rest_signals

    def _evaluate(self, x: np.ndarray, u: np.ndarray, g: dict[str, Any], ukey: bytes) -> tuple:
        """(outputs, state rate) at one point, by the C twin or by the batched law."""
        if self.c is not None:
            iq, idq, r = self._index
            tau, s, rate = self.c.evaluate(x, u[iq], u[idq], u[r:r + 3 * self.law.n_links], g)
            return np.concatenate((tau, s)), rate
        if ukey != self._zero_key and u.any():             # (-0.0 entries are zero too)
            sig, st = Signals.from_inputs(u, self.law.model.n_delta, self.law.n_links), None
        else:               # all-zero trial inputs (every step's first pass): constant signals
            sig, st = self._rest(u, g)
        tau, s, rate = self.law.evaluate(x[None], sig, g, st)
        return np.concatenate((tau[0], s[0])), rate[0]

    def __call__(self, x: np.ndarray, u: np.ndarray, params: dict[str, Any]) -> tuple:
        g = self._gains if params is self._params else self.gains(params)
        key = (x.tobytes(), u.tobytes())
        hit = self._cache.get(key)
        if hit is None:
            hit = self._evaluate(x, u, g, key[1])
            if len(self._cache) >= _CACHE_SIZE:
                self._cache.pop(next(iter(self._cache)))
            self._cache[key] = hit
        return hit


class ControllerBlock(ct.NonlinearIOSystem):
    """A flexctl controller: a `control.NonlinearIOSystem` that keeps its law and options.

    Built by `controller_block` (and the factories of `flexctl.controllers`).
    Besides what python-control knows, the block keeps

    - `law`: its own copy of the `ControlLaw` it was built from (the fast path
      `flexctl.loops.simulate_batch`, the engine and the FMUs read it);
    - `midpoint`, `backend`: the options it was built with.

    These survive `copy.copy` (the copy shares the law, as it shares the
    block's functions), `copy.deepcopy` and python-control's `copy` (used by
    `control.interconnect` for a repeated name): a deep copy evaluates its
    own deep copy of the law, which is the one its `law` returns. `law` is
    read-only: build another block to change it.
    """

    def __init__(self, law: ControlLaw, name: str, dt: float, midpoint: bool, backend: str) -> None:
        self._law, self._midpoint, self._backend = law, bool(midpoint), backend
        self._ev = _Evaluator(law, name, backend)
        n = law.n_links
        extra = {"states": list(law.state_names)} if law.state_names else {}
        super().__init__(self._update if law.state_names else None, self._output, name=name, **extra,
                         inputs=controller_inputs(law.model.modes_per_link, n),
                         outputs=[f"tau[{i}]" for i in range(n)] + [f"s[{i}]" for i in range(n)],
                         params={f"{name}_{g}": v for g, v in law.defaults.items()}, dt=dt)

    @property
    def law(self) -> "ControlLaw":
        """The batched law behind the block (its own copy; read by `flexctl.loops.simulate_batch`)."""
        return self._law

    @property
    def midpoint(self) -> bool:
        """Whether a sampled-data block evaluates the equivalent control mid-sample."""
        return self._midpoint

    @property
    def backend(self) -> str:
        """``"python"`` (the batched law) or ``"c"`` (its C twin)."""
        return self._backend

    def _output(self, t: float, x: Any, u: Any, params: dict[str, Any]) -> np.ndarray:
        return self._ev(x if type(x) is np.ndarray else np.asarray(x, dtype=float),
                        u if type(u) is np.ndarray else np.asarray(u, dtype=float), params)[0]

    def _update(self, t: float, x: Any, u: Any, params: dict[str, Any]) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        rate = self._ev(x, np.asarray(u, dtype=float), params)[1]
        if self.dt == 0:            # continuous time: z' = rate
            return rate
        return x + self.dt * rate   # sampled data: explicit Euler over one period


def controller_block(law: ControlLaw, name: str, dt: float = 0.0,
                     midpoint: bool = True, backend: str = "python") -> ControllerBlock:
    """Wrap a `ControlLaw` as a continuous (dt = 0) or sampled-data (dt = Ts) block.

    The block holds its own copy of `law` (`ControllerBlock.law`, a shallow
    copy with the block's ``prediction``), so two blocks built from one law
    do not interfere and `law` itself is left unchanged. With ``dt > 0`` and
    `midpoint`, the equivalent control is evaluated at the mid-sample
    predicted configuration ``q + (Ts/2) q'`` (see module docstring).
    ``backend="c"`` evaluates the law by its C twin (``fmu/arm_control.c``
    through `flexctl.engine`); ``"python"`` (default) by the batched numpy
    law, the specification.

    Examples
    --------
    >>> from flexctl.controllers.block import controller_block
    >>> from flexctl.controllers.smc import SMCLaw
    >>> law = SMCLaw(kc=2.0)
    >>> blk = controller_block(law, "mysmc", dt=1e-3)
    >>> blk.name, blk.params["mysmc_kc"].tolist(), blk.law.prediction, law.prediction
    ('mysmc', [2.0, 2.0], 0.0005, 0.0)
    >>> import copy
    >>> twin = copy.deepcopy(blk)
    >>> twin.law is blk.law, twin.law.prediction, twin.midpoint
    (False, 0.0005, True)
    """
    if not isinstance(name, str) or not name.isidentifier():
        raise ValueError(f"name must be an identifier string, got {name!r}")
    dt = check_dt(dt)
    if backend not in ("python", "c"):
        raise ValueError(f"backend must be 'python' or 'c', got {backend!r}")
    if not isinstance(law, ControlLaw):
        raise ValueError(f"law must be a ControlLaw, got {type(law).__name__}")
    law = copy.copy(law)            # the block's own law: setting its prediction leaves the caller's alone
    law.prediction = dt / 2 if (dt > 0 and midpoint) else 0.0
    if dt == 0 and law.hard_switch(law.defaults):
        warnings.warn(f"{name}: a continuous-time block (dt=0) with a hard sign (phi=0) makes adaptive "
                      "solvers stall (Filippov sliding); use the sampled-data block (dt=1e-3, the default) "
                      "or a boundary layer phi > 0", HardSwitchWarning, stacklevel=3)
    return ControllerBlock(law, name, dt, midpoint, backend)
