"""The paper's five-layer neuro-fuzzy network (eqs. 28-35).

For inputs ``x = (x1, x2)``:

1. three triangular membership functions per input (N, Z, P) with centres
   ``-c, 0, +c`` (eqs. 28-29). The outer two are shoulders (1 beyond
   ``|x| >= c``) so that the memberships of an input always sum to one and
   layer 3 never divides by zero;
2. nine product rules ``W_j = mu_Ai(x1) mu_Bk(x2)`` (eq. 30), ``j = 3 i + k``;
3. normalization ``V_j = W_j / sum W`` (eq. 31);
4. bipolar sigmoid ``Z_j = (1 - exp(-V_j)) / (1 + exp(-V_j)) = tanh(V_j/2)``
   (eq. 32), so ``Z`` lies in ``[0, tanh(1/2)]``;
5. the linear layer ``Y = T Z`` with ``T`` of shape 2x9 (eqs. 33-35).

The paper never says what ``x`` is. The controller's default is the two
sliding variables ``x = (s1, s2)``; ``"e"`` (joint errors) and ``"de"``
(joint velocity errors) are selectable.
"""

from __future__ import annotations

import numpy as np

__all__ = ["memberships", "rule_features", "NETWORK_INPUTS", "N_RULES"]

NETWORK_INPUTS = ("s", "e", "de")
N_RULES = 9


def memberships(x: np.ndarray, spread: np.ndarray) -> np.ndarray:
    """Layer 1: memberships (N, Z, P) of each input, shape (nb, 2, 3).

    Examples
    --------
    >>> import numpy as np
    >>> from flexctl.controllers.neuro_fuzzy import memberships
    >>> memberships(np.array([[0.5, -2.0]]), np.array([1.0, 1.0])).tolist()
    [[[0.0, 0.5, 0.5], [1.0, 0.0, 0.0]]]
    """
    r = np.clip(x / spread, -1.0, 1.0)
    mu = np.empty(r.shape + (3,))
    np.maximum(-r, 0.0, out=mu[..., 0])
    np.subtract(1.0, np.abs(r), out=mu[..., 1])
    np.maximum(r, 0.0, out=mu[..., 2])
    return mu


def rule_features(x: np.ndarray, spread: np.ndarray) -> np.ndarray:
    """Layers 1-4: the network's regressor ``Z``, shape (nb, 9).

    Parameters
    ----------
    x : ndarray, shape (nb, 2)
        Network inputs.
    spread : ndarray, shape (2,)
        Centre of the P set (``c``) per input, > 0, in the unit of `x`.

    Examples
    --------
    >>> import numpy as np
    >>> from flexctl.controllers.neuro_fuzzy import rule_features
    >>> Z = rule_features(np.zeros((1, 2)), np.array([1.0, 1.0]))
    >>> round(float(Z[0, 4]), 4), float(Z[0].sum() - Z[0, 4])
    (0.4621, 0.0)
    """
    mu = memberships(x, spread)
    W = (mu[:, 0, :, None] * mu[:, 1, None, :]).reshape(-1, N_RULES)      # layer 2
    V = W / W.sum(axis=1, keepdims=True)                                  # layer 3
    return np.tanh(0.5 * V)             # layer 4: (1 - e^-V)/(1 + e^-V) = tanh(V/2)
