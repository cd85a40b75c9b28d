"""Five-rule fuzzy switching gain (NB, N, Z, P, PB) that replaces ``k_c sign(s)``.

Per joint, ``s / phi`` is fuzzified by five triangular sets centred at
``-1, -1/2, 0, 1/2, 1`` (outer sets are shoulders), each rule "IF s is X THEN
k is X" fires a singleton output ``k_max * c_X`` and the output is the
weighted mean (centre of gravity of singletons). The result is odd and
monotone and saturates at ``+-k_max`` outside ``|s| >= phi``. It enters the
control as ``-k_f(s)`` (the paper's ``+k_cfuzzy`` of eq. 40 has the wrong
sign for its own rule base).

Neighbouring sets overlap by half a width and the memberships of every
``s/phi`` sum to one (at most two rules fire), so the centre of gravity of
the singletons is their linear interpolation between the set centres; that
is how it is evaluated (one `numpy.interp` call). `tests/test_controllers.py`
holds it to a rule-by-rule inference. With the default, uniformly spaced singletons
``c = (-1, -1/2, 0, 1/2, 1)`` the map is exactly ``k_max sat(s / phi)``:
a boundary layer. Other singletons (e.g. ``(-1, -0.8, 0, 0.8, 1)``) give a
steeper gain near ``s = 0``.
"""

from __future__ import annotations

import numpy as np

__all__ = ["fuzzy_gain", "DEFAULT_SINGLETONS"]

CENTRES = np.array([-1.0, -0.5, 0.0, 0.5, 1.0])
DEFAULT_SINGLETONS = (-1.0, -0.5, 0.0, 0.5, 1.0)


def fuzzy_gain(s: np.ndarray, k_max: np.ndarray, phi: np.ndarray,
               singletons: np.ndarray | None = None) -> np.ndarray:
    """Fuzzy switching term ``k_f(s)``, same shape as `s`.

    Parameters
    ----------
    s : ndarray, shape (nb, n)
        Sliding variables.
    k_max : ndarray, shape (n,)
        Output of the PB rule (the gain), >= 0.
    phi : ndarray, shape (n,)
        Width of the fuzzy universe (PB is reached at ``s = phi``), > 0.
    singletons : ndarray, shape (5,), optional
        Rule outputs of NB, N, Z, P, PB in units of `k_max` (default
        `DEFAULT_SINGLETONS`).

    Examples
    --------
    >>> import numpy as np
    >>> from flexctl.controllers.fuzzy_gain import fuzzy_gain
    >>> fuzzy_gain(np.array([[0.25, -3.0]]), np.array([2.0, 2.0]), np.array([1.0, 1.0])).tolist()
    [[0.5, -2.0]]
    """
    c = np.asarray(DEFAULT_SINGLETONS if singletons is None else singletons, dtype=float)
    # centre of gravity of the fired singletons = interpolation between the set centres;
    # np.interp holds the end values beyond +-1 (the shoulders NB and PB)
    return k_max * np.interp(s / phi, CENTRES, c)
