"""The paper's five-layer neuro-fuzzy network (eqs. 28-35).

For inputs ``x = (x1, x2)`` (the paper's two joints):

1. three triangular membership functions per input (N, Z, P) with centres
   ``-c, 0, +c`` (eqs. 28-29). The outer two are shoulders (1 beyond
   ``|x| >= c``) so that the memberships of an input always sum to one and
   layer 3 never divides by zero;
2. nine product rules ``W_j = mu_Ai(x1) mu_Bk(x2)`` (eq. 30), ``j = 3 i + k``;
3. normalization ``V_j = W_j / sum W`` (eq. 31);
4. bipolar sigmoid ``Z_j = (1 - exp(-V_j)) / (1 + exp(-V_j)) = tanh(V_j/2)``
   (eq. 32), so ``Z`` lies in ``[0, tanh(1/2)]``;
5. the linear layer ``Y = T Z`` with ``T`` of shape 2x9 (eqs. 33-35).

For n joints the rule base is the same grid over n inputs: ``3^n`` product
rules ``W_j = mu_{A_i1}(x1) ... mu_{A_in}(xn)`` with ``j = sum_k i_k 3^(n-1-k)``
(row-major, the first input slowest; n = 2 is the paper's ``j = 3 i + k``),
and ``T`` of shape n x 3^n (`n_rules`).

The paper never says what ``x`` is. The controller's default is the
sliding variables ``x = (s1, ..., sn)``; ``"e"`` (joint errors) and ``"de"``
(joint velocity errors) are selectable.
"""

from __future__ import annotations

import numpy as np

__all__ = ["memberships", "rule_features", "n_rules", "NETWORK_INPUTS", "N_RULES"]

NETWORK_INPUTS = ("s", "e", "de")
#: Rules of the paper's two-input network (`n_rules` of 2).
N_RULES = 9


def n_rules(n_inputs: int) -> int:
    """Number of rules ``3^n`` of the network on `n_inputs` inputs.

    Examples
    --------
    >>> from flexctl.controllers.neuro_fuzzy import n_rules
    >>> n_rules(2), n_rules(3)
    (9, 27)
    """
    return 3 ** int(n_inputs)


def memberships(x: np.ndarray, spread: np.ndarray) -> np.ndarray:
    """Layer 1: memberships (N, Z, P) of each input, shape (nb, n, 3).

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
    """Layers 1-4: the network's regressor ``Z``, shape (nb, 3^n).

    Parameters
    ----------
    x : ndarray, shape (nb, n)
        Network inputs.
    spread : ndarray, shape (n,)
        Centre of the P set (``c``) per input, > 0, in the unit of `x`.

    Examples
    --------
    >>> import numpy as np
    >>> from flexctl.controllers.neuro_fuzzy import rule_features
    >>> Z = rule_features(np.zeros((1, 2)), np.array([1.0, 1.0]))
    >>> round(float(Z[0, 4]), 4), float(Z[0].sum() - Z[0, 4])
    (0.4621, 0.0)
    >>> rule_features(np.zeros((1, 3)), np.ones(3)).shape
    (1, 27)
    """
    mu = memberships(x, spread)
    W = mu[:, 0, :]
    for k in range(1, mu.shape[1]):                                       # layer 2: the product grid
        W = (W[:, :, None] * mu[:, k, None, :]).reshape(mu.shape[0], -1)
    V = W / W.sum(axis=1, keepdims=True)                                  # layer 3
    return np.tanh(0.5 * V)             # layer 4: (1 - e^-V)/(1 + e^-V) = tanh(V/2)
