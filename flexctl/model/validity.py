"""The model's range of validity: the one rule, its status codes and its message.

`ArmValidity` is the validity half of `flexctl.FlexibleArm` (which inherits
it): the state is valid while every tip deflection stays within
``MAX_TIP_DEFLECTION_RATIO`` of its link length and ``B(q)`` is positive
definite. `FlexibleArm.forward_dynamics`, the plant block, the numpy batch
loop (`flexctl.loops.simulate_batch`) and the engine's messages
(`flexctl.engine.failure_message`) all apply it through these methods;
``fmu/arm_model.c`` (``arm_forward_dynamics``, the codes of
``fmu/arm_model.h``) is its C twin, held equal by tests/test_engine.py.
"""

from __future__ import annotations

import numpy as np

__all__ = ["ArmValidity", "ModelValidityError", "FAILURES", "MAX_TIP_DEFLECTION_RATIO"]

# Relative deflection |w_e| / l above which the first-order closed form is
# no longer trusted. Chosen well below the ~0.3 where B was seen to lose
# positive definiteness; see docs/model.rst ("Range of validity").
MAX_TIP_DEFLECTION_RATIO = 0.2

#: Why the model fails at a state, by the status code of ``fmu/arm_model.h`` (`FlexibleArm.failure`).
FAILURES = {1: "tip deflection beyond the model's range", 2: "B(q) is not positive definite",
            3: "non-finite state, input or result"}


class ModelValidityError(ValueError):
    """The state is outside the range in which the model is valid."""


class ArmValidity:
    """The validity rule of a `flexctl.FlexibleArm` (a mixin: it reads the arm's tip mode values).

    The arm provides ``n_links``, ``model``, ``tip_deflections``, ``_mass``
    (one state or a batch), the link lengths ``_lengths`` and the limits
    ``_w_max = MAX_TIP_DEFLECTION_RATIO * _lengths``.

    Examples
    --------
    >>> import numpy as np
    >>> from flexctl import FlexibleArm
    >>> arm = FlexibleArm(); q = np.zeros(6); q[2] = 1.0
    >>> arm.beyond_range(q), arm.failure(q[None]).tolist()
    (True, [1])
    """

    def beyond_range(self, q: np.ndarray) -> bool | np.ndarray:
        """Whether a tip deflection exceeds ``MAX_TIP_DEFLECTION_RATIO`` of its link length.

        The one validity rule of the model (``fmu/arm_model.c`` is its C
        twin): the assumed modes are small-slope Euler-Bernoulli beams.
        A bool for one state, a boolean (nb,) mask for a batch (False for a
        non-finite deflection: `failure` tells those apart).
        """
        return bool(np.any(np.abs(self.tip_deflections(q)) > self._w_max)) if np.ndim(q) == 1 else \
            (np.abs(self.tip_deflections(q)) > self._w_max).any(axis=-1)

    def failure(self, q: np.ndarray) -> np.ndarray:
        """Per state of a batch (nb, n_q), why the model fails there: a `FAILURES` code, 0 if it does not.

        1: a tip deflection beyond the model's range (`beyond_range`), 2:
        ``B(q)`` not positive definite, 3: a non-finite state (the codes of
        ``fmu/arm_model.h``).

        Examples
        --------
        >>> import numpy as np
        >>> from flexctl import FlexibleArm
        >>> arm = FlexibleArm(); q = np.zeros((3, 6)); q[1, 2] = 1.0; q[2, 0] = np.nan
        >>> arm.failure(q).tolist()
        [0, 1, 3]
        """
        q = np.asarray(q, dtype=float)
        w = self.tip_deflections(q)
        code = np.zeros(q.shape[0], dtype=int)
        code[~np.isfinite(w).all(axis=1) | ~np.isfinite(q).all(axis=1)] = 3
        code[(code == 0) & self.beyond_range(q)] = 1
        ok = np.flatnonzero(code == 0)
        if ok.size:
            B = self._mass(q[ok])
            try:
                np.linalg.cholesky(B)
            except np.linalg.LinAlgError:       # find which (rare: only when one fails)
                for i, Bi in zip(ok, B):
                    try:
                        np.linalg.cholesky(Bi)
                    except np.linalg.LinAlgError:
                        code[i] = 2
        return code

    def check_validity(self, q: np.ndarray) -> None:
        """Raise `ModelValidityError` if the state ``q`` (n_q,) is outside the model's valid range.

        The range accepted is ``|w_ie| <= MAX_TIP_DEFLECTION_RATIO * l_i`` for
        every link (`beyond_range`).
        """
        if self.beyond_range(q):
            raise ModelValidityError(self.failure_message(1, q))

    def failure_message(self, code: int, q: np.ndarray) -> str:
        """The `ModelValidityError` message of a `FAILURES` `code` at the state ``q`` (n_q,).

        Examples
        --------
        >>> import numpy as np
        >>> from flexctl import FlexibleArm
        >>> FlexibleArm().failure_message(2, np.zeros(6)).split(":")[:2]
        ['FlexibleArm', ' B(q) is not positive definite']
        """
        why = FAILURES.get(code, f"engine status {code}")
        q = np.asarray(q, dtype=float)
        if not np.all(np.isfinite(q)):
            return f"FlexibleArm: {why}: state q = {q}"
        w = self.tip_deflections(q)
        parts = ", ".join(f"tip_deflection[{i}] = {w[i]:.4g} m ({abs(w[i]) / self._lengths[i]:.1%} of link {i})"
                          for i in range(self.n_links))
        model = "first-order" if self.model == "first_order" else "exact"
        return (f"FlexibleArm: {why}: {parts}; the {model} model is valid "
                f"for |w_e| <= {MAX_TIP_DEFLECTION_RATIO:.0%} of the link length. "
                f"State q = {np.array2string(np.asarray(q), precision=4)}")
