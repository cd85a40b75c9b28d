"""The flexible arm as a python-control `NonlinearIOSystem` block.

The signal names defined here are a public interface, shared by the Python
block and the FMU's model description:

- states: ``theta[0..1]``, ``delta[0..2n-1]``, ``dtheta[0..1]``, ``ddelta[0..2n-1]``
- inputs: ``tau[0..1]`` (joint torques) and ``d[0..1]`` (joint disturbance torques)
- outputs: ``theta``, ``dtheta``, ``delta``, ``ddelta``, ``tip[0..1]``,
  ``tip_angle[0..1]``, ``tip_deflection[0..1]``

``delta`` is ordered link by link: with two modes per link,
``delta[0], delta[1], delta[2], delta[3]`` are delta_11, delta_12, delta_21,
delta_22.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
import control as ct

from ..model.arm import FlexibleArm, arm_of
from ..model.params import MAX_LINKS, ArmParameters
from ..model.signal_table import PlantSignals, Signal, plant_signals  # noqa: F401 - Signal: public here too

__all__ = ["arm_plant", "PlantBlock", "PlantSignals", "plant_signals", "param_names"]


class PlantBlock(ct.NonlinearIOSystem):
    """A flexctl plant: a `control.NonlinearIOSystem` that keeps the arm it was built from and its backend.

    Built by `arm_plant` (continuous) and `flexctl.loops.zoh_plant`
    (sampled). Besides what python-control knows, the block keeps `arm`
    (the `FlexibleArm` of its default params; None for a `zoh_plant` of a
    foreign block), `backend` and `c_plant` (params -> `flexctl.engine.CPlant`
    for ``backend="c"``, else None). They are read-only and survive
    `copy.copy`, `copy.deepcopy` and python-control's `copy` (used by
    `control.interconnect` for a repeated name).

    Examples
    --------
    >>> import copy
    >>> from flexctl import arm_plant
    >>> plant = arm_plant()
    >>> type(plant).__name__, plant.backend, plant.c_plant is None, plant.arm.n_links
    ('PlantBlock', 'python', True, 2)
    >>> copy.deepcopy(plant).arm.params == plant.arm.params
    True
    """

    def __init__(self, updfcn: Any, outfcn: Any, *, arm: FlexibleArm | None, backend: str, c_plant: Any,
                 **kwargs: Any) -> None:
        self._arm, self._backend, self._c_plant = arm, backend, c_plant
        super().__init__(updfcn, outfcn, **kwargs)

    @property
    def arm(self) -> FlexibleArm | None:
        """The arm of the block's default params (params given at simulation time may select another)."""
        return self._arm

    @property
    def backend(self) -> str:
        """``"python"`` (`FlexibleArm`) or ``"c"`` (the C model)."""
        return self._backend

    @property
    def c_plant(self) -> Any:
        """params -> `flexctl.engine.CPlant` (``backend="c"``; `zoh_plant` steps with it), else None."""
        return self._c_plant


def param_names(name: str = "arm", n_links: int = 2) -> dict[str, str]:
    """Map block param keys (``"<name>_<field>"``) to `ArmParameters` flat names.

    ``n_modes``, ``n_links`` and ``model`` are not params: they fix the states and the equations.
    """
    return {f"{name}_{f}": f for f in ArmParameters.flat_names(n_links)}


class ArmResolver:
    """Maps a params dict to a (cached) `FlexibleArm`; cheap when nothing changed."""

    def __init__(self, arm: FlexibleArm, name: str) -> None:
        self.default = arm
        names = param_names(name, arm.n_links)
        self.keys = tuple(names)
        self.fields = tuple(names.values())
        self._last_vals: tuple = tuple(getattr(arm.params, f) for f in self.fields)
        self._last_arm = arm
        self.name, self._checked = name, None

    def __call__(self, params: dict[str, Any]) -> FlexibleArm:
        if params is not self._checked:     # python-control passes one dict per simulation
            self._checked = params
            _warn_unprefixed(params, self.name)
        vals = tuple(map(params.get, self.keys))
        if vals == self._last_vals:
            return self._last_arm
        arm = self._build(vals)
        self._last_vals, self._last_arm = vals, arm
        return arm

    def _build(self, vals: tuple) -> FlexibleArm:
        changes = {f: v for f, v, k in zip(self.fields, vals, self.keys) if v is not None}
        try:
            p = self.default.params.replace(**changes)
        except ValueError as exc:
            field = str(exc).split(" ")[0].split(".")[-1]
            key = next((k for k, f in zip(self.keys, self.fields) if f == field), None)
            raise ValueError(f"param {key!r}: {exc}") from None
        return arm_of(p)


_FIELDS = frozenset(ArmParameters.flat_names(MAX_LINKS) + ["n_modes", "n_links", "links", "model"])


def _warn_unprefixed(params: dict[str, Any], name: str) -> None:
    """Warn about params no flexctl block reads: an `ArmParameters` field or a gain without a block prefix."""
    odd = sorted(k for k in params if isinstance(k, str) and (k in _FIELDS or "_" not in k))
    if odd:
        warnings.warn(f"params {odd} are ignored: flexctl blocks read only params prefixed by the block name, "
                      f"e.g. {name + '_' + odd[0] if odd[0] in _FIELDS else name + '_mp'!r} for plant {name!r}, "
                      f"'sta_lam' for a controller named 'sta'", UserWarning, stacklevel=4)


def _outputs(a: FlexibleArm, x: np.ndarray, n: int) -> np.ndarray:
    """Plant outputs from the state: joint angles and rates, modal coordinates and rates, then the
    tip kinematics of `FlexibleArm` (`FlexibleArm.tip_position`, `tip_angles`, `tip_deflections`)."""
    q = x[:n]
    nl = a.n_links
    w = a.tip_deflections(q)
    return np.concatenate((x[:nl], x[n:n + nl], x[nl:n], x[n + nl:], a.tip_position(q, check=False),
                           x[:nl] + w / a.lengths, w))


def arm_plant(arm: FlexibleArm | ArmParameters | None = None, name: str = "arm",
              backend: str = "python", **overrides: Any) -> PlantBlock:
    """Planar flexible arm as a continuous-time `control.NonlinearIOSystem`.

    Parameters
    ----------
    arm : FlexibleArm or ArmParameters, optional
        The arm model; the De Luca & Siciliano arm by default.
    name : str
        System name. It also prefixes the params: ``f"{name}_mp"``,
        ``f"{name}_EI1"``, ... (every `ArmParameters` field but ``n_modes``),
        so that `control.interconnect` can merge params of several blocks.
        Params without a block prefix (``{"mp": 0.2}``) are read by no block;
        the plant warns when it is simulated with one.
    backend : {"python", "c"}
        ``"python"``: `FlexibleArm` (the specification). ``"c"``: the same
        equations through the C model of `flexctl.engine` (``fmu/arm_model.c``,
        compiled on first use); `flexctl.loops.zoh_plant` then also runs its
        RK4 hold step in C. Both give the same signals to ~1e-15.
    **overrides
        `ArmParameters` fields to change, e.g. ``arm_plant(mp=0.3)``; applied
        to `arm` (unknown fields raise `ValueError`).

    Returns
    -------
    PlantBlock
        States ``theta[0..n-1], delta[*], dtheta[0..n-1], ddelta[*]`` for an
        arm of n links; inputs ``tau[0..n-1], d[0..n-1]``; outputs ``theta,
        dtheta, delta, ddelta, tip, tip_angle, tip_deflection`` (see
        `plant_signals`). The outputs depend on the state only.

    Raises
    ------
    flexctl.ModelValidityError
        During simulation, when the state leaves the model's range of
        validity (see `FlexibleArm.check_validity`).

    Examples
    --------
    >>> import numpy as np, control as ct
    >>> from flexctl import ArmParameters, arm_plant
    >>> plant = arm_plant()
    >>> plant.ninputs, plant.nstates, plant.noutputs
    (4, 12, 18)
    >>> T = np.linspace(0, 1, 101)
    >>> U = np.zeros((4, T.size)); U[0] = 0.1          # 0.1 N m on joint 1
    >>> r = ct.input_output_response(plant, T, U, params={"arm_mp": 0.2})
    >>> bool(r.outputs["theta[0]"][-1] > 0)
    True
    >>> arm_plant(mp=0.3).params["arm_mp"]
    0.3
    >>> three = arm_plant(ArmParameters(n_links=3))   # the exact model, three links
    >>> three.ninputs, three.nstates
    (6, 18)
    """
    if arm is None or isinstance(arm, ArmParameters):
        arm = arm_of(arm if arm is not None else ArmParameters())
    if not isinstance(arm, FlexibleArm):
        raise ValueError(f"arm_plant: arm must be FlexibleArm, ArmParameters or None, got {type(arm).__name__}")
    if overrides:
        try:
            arm = arm_of(arm.params.replace(**overrides))
        except ValueError as exc:
            raise ValueError(f"arm_plant: {exc}") from None
    if not isinstance(name, str) or not name.isidentifier():
        raise ValueError(f"arm_plant: name must be an identifier string, got {name!r}")
    if backend not in ("python", "c"):
        raise ValueError(f"arm_plant: backend must be 'python' or 'c', got {backend!r}")
    resolve = ArmResolver(arm, name)
    n = arm.n_q
    if backend == "c":
        c_plant = _c_plant_resolver(resolve)

        def updfcn(t, x, u, params):
            return c_plant(params).rhs(x, u)

        def outfcn(t, x, u, params):
            return c_plant(params).outputs(x)
    else:
        c_plant = None

        nl = arm.n_links

        def updfcn(t, x, u, params):
            a = resolve(params)
            dq = x[n:]
            return np.concatenate((dq, a._accel(x[:n], dq, u[:nl] + u[nl:2 * nl])))

        def outfcn(t, x, u, params):
            a = resolve(params)
            return _outputs(a, x, n)

    sig = plant_signals(arm.n_modes, arm.n_links)
    params = {k: getattr(arm.params, f) for k, f in param_names(name, arm.n_links).items()}
    return PlantBlock(updfcn, outfcn, arm=resolve.default, backend=backend, c_plant=c_plant, name=name,
                      params=params, states=sig.names("states"), inputs=sig.names("inputs"),
                      outputs=sig.names("outputs"))


def _c_plant_resolver(resolve: ArmResolver):
    """params -> `flexctl.engine.CPlant` of the resolved arm (the last one kept)."""
    from ..native.engine import CPlant

    last = [resolve.default, CPlant(resolve.default)]    # a missing compiler shows at construction

    def c_plant(params: dict[str, Any]):
        a = resolve(params)
        if a is not last[0]:
            last[0], last[1] = a, CPlant(a)
        return last[1]

    return c_plant

