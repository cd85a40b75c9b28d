"""What the C twin reads: the flat arrays and ctypes structs of the engine, packed from Python objects.

See ``fmu/arm_engine.h``. An ``ArmData`` is the concatenation of
`flexctl.native.codegen.arm_data_parts`; the tunable parameters are those of
`flexctl.native.variables.tunable` (``n_links``) in order; the gains of a law
are its ``gain_names`` in order, each as ``n`` per-joint entries for an arm of
``n`` links (``arm.n_links``, ``ARM_NL`` of the C build); the eq. 41
reference is ``theta0[n], thetaF[n], tf[n]``. The controller FMUs
(`flexctl.fmi.controller`) bake the same packed law into their header.
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

from .codes import kinds, law_code
from ..model.arm import FlexibleArm, arm_of, arm_params
from ..model.params import ArmParameters
from ..signals.reference import per_joint
from .codegen import arm_data_parts
from .variables import tunable

__all__ = ["KINDS", "EngineSensors", "engine_law_type", "pack_arm", "pack_params",
           "LawSpec", "law_spec", "pack_gains", "reference_vector"]

#: Law class name -> C kind (CtrlKind of the generated arm_control_kinds.h), a view of `flexctl.native.codes.LAWS`.
KINDS = kinds()
_DECOUPLING = {"reduced": 0, "rigid": 1, "collocated": 2}
_INPUTS = {"s": 0, "e": 1, "de": 2}


class EngineSensors(ctypes.Structure):
    """The ctypes twin of ``EngineSensors`` (fmu/arm_engine.h): encoder quantum and one-sample delay."""

    _fields_ = [("quantum", ctypes.c_double), ("delay", ctypes.c_int)]


@lru_cache(maxsize=None)
def engine_law_type(n_joints: int) -> type:
    """The ctypes twin of ``EngineLaw`` (fmu/arm_engine.h) for `n_joints` joints."""
    return type(f"_EngineLaw{n_joints}", (ctypes.Structure,), {"_fields_": [
        ("kind", ctypes.c_int), ("decoupling", ctypes.c_int), ("inputs", ctypes.c_int),
        ("prediction", ctypes.c_double), ("tau_max", ctypes.c_double * n_joints),
        ("singletons", ctypes.c_double * 5)]})


@lru_cache(maxsize=64)
def _packed_arm(p: ArmParameters) -> np.ndarray:
    return np.concatenate(arm_data_parts(arm_of(p)))


def pack_arm(arm: FlexibleArm | ArmParameters | None) -> np.ndarray:
    """The C ``ArmData`` of a parameter set, as one flat array.

    Examples
    --------
    >>> from flexctl.native.packing import pack_arm
    >>> pack_arm(None).shape
    (480,)
    """
    return _packed_arm(arm_params(arm))


def pack_params(arm: FlexibleArm | ArmParameters | None) -> np.ndarray:
    """The tunable parameters (`flexctl.native.variables.tunable` (``n_links``) order) of a parameter set.

    Examples
    --------
    >>> from flexctl.native.packing import pack_params
    >>> pack_params(None).tolist()
    [0.01, 0.01, 0.0, 0.0, 0.0, 0.0, 0.01]
    """
    p = arm_params(arm)
    return np.array([getattr(p, f) for f in tunable(p.n_links)], dtype=float)


@dataclass(frozen=True)
class LawSpec:
    """What the engine needs of a control law: kind, options and the nominal model.

    ``n_joints`` is the number of joints of the nominal model (``arm.n_links``):
    every gain takes ``n_joints`` entries of the flat gain array.
    """

    kind: int
    n_gains: int
    n_states: int
    law: Any            # the _EngineLaw struct
    model_data: np.ndarray
    model_p: np.ndarray
    gain_names: tuple
    n_joints: int = 2


def law_spec(law: Any) -> LawSpec:
    """The engine's description of a `flexctl.controllers.block.ControlLaw`.

    Examples
    --------
    >>> from flexctl.controllers.super_twisting import STALaw
    >>> from flexctl.native.packing import law_spec
    >>> s = law_spec(STALaw())
    >>> s.kind, s.n_gains, s.n_states, s.n_joints
    (1, 10, 2, 2)
    """
    kind = law_code(law).kind
    p = law.model.params
    n = p.n_links
    st = engine_law_type(n)()
    st.kind, st.decoupling = kind, _DECOUPLING[law.decoupling]
    st.inputs = _INPUTS[getattr(law, "inputs", "s")]
    st.prediction = float(law.prediction)
    tau_max = np.broadcast_to(np.asarray(getattr(law, "tau_max", np.inf), dtype=float), (n,))
    for i in range(n):
        st.tau_max[i] = float(tau_max[i])
    sing = np.asarray(getattr(law, "singletons", np.zeros(5)), dtype=float)
    for i in range(5):
        st.singletons[i] = float(sing[i])
    n_gains = n * len(law.gain_names)
    return LawSpec(kind, n_gains, len(law.state_names), st, pack_arm(p), pack_params(p), tuple(law.gain_names), n)


def pack_gains(spec: LawSpec, gains: dict[str, Any]) -> np.ndarray:
    """Validated gains of a law as the engine's flat array (``spec.n_joints`` entries per gain).

    A scalar gain is repeated for every joint; a per-joint gain must have
    ``spec.n_joints`` entries.

    Examples
    --------
    >>> from flexctl.controllers.smc import SMCLaw
    >>> from flexctl.native.packing import law_spec, pack_gains
    >>> law = SMCLaw(kc=2.0)
    >>> pack_gains(law_spec(law), law.defaults).tolist()
    [5.0, 5.0, 0.0, 0.0, 2.0, 2.0, 0.0, 0.0, 0.0, 0.0]
    """
    n = spec.n_joints
    out = []
    for g in spec.gain_names:
        v = np.asarray(gains[g], dtype=float)
        if v.ndim > 1 or (v.ndim == 1 and v.shape != (n,)):
            raise ValueError(f"gain {g!r} must be a scalar or have shape ({n},) for {n} joints, got shape {v.shape}")
        out.append(np.broadcast_to(v, (n,)))
    return np.concatenate(out)


def reference_vector(theta0: Any = 0.0, thetaF: Any = 0.5, tf: Any = 3.0, n_joints: int = 2) -> np.ndarray:
    """The engine's eq. 41 argument ``[theta0[0..n-1], thetaF[0..n-1], tf[0..n-1]]``, validated.

    Each of `theta0`, `thetaF`, `tf` is a scalar (every joint) or has
    `n_joints` entries; `tf` must be > 0.

    Examples
    --------
    >>> from flexctl.native.packing import reference_vector
    >>> reference_vector(0.0, [0.5, 0.4, 0.3], 2.0, n_joints=3).tolist()
    [0.0, 0.0, 0.0, 0.5, 0.4, 0.3, 2.0, 2.0, 2.0]
    """
    n = int(n_joints)
    return np.concatenate((per_joint("theta0", theta0, n=n), per_joint("thetaF", thetaF, n=n),
                           per_joint("tf", tf, positive=True, n=n)))
