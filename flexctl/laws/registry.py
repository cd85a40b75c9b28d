"""The one controller table: key, factory, label, law class, C kind, gain layout and defaults.

Every place that lists the controllers reads this table: the command line
(``--controller`` choices), the sweep runner (`flexctl.runner`), tuning
(`flexctl.tune`), the comparison, the gain sets (`flexctl.gain_sets`), the
robustness atlas, the mode-convergence study and the compiled engine
(`flexctl.engine.KINDS`) and the controller FMUs (`flexctl.fmi.controller`).
A new controller is one row of `REGISTRY` (and, for a new law, one row of
`flexctl.native.codes.LAWS` and its C twin in ``fmu/arm_control.c``).

`REGISTRY` holds the user-selectable controllers, by key, in table order:
``sta``, ``nfsmc``, ``smc``, ``pd``, ``composite``. Each row names its
factory, label and law class; the law's C kind and gain layout come from
`flexctl.native.codes` (the table of the laws' C twins, which also generates
the C constants). ``defaults`` are the untuned gains (the factory keywords
of the ``untuned`` gain set, the paper experiment's gains); a law's own
`ControlLaw.default_gains` fill in any gain a factory is not given. The
saturated STA (``super_twisting(form="saturated")``) is a law with a C twin
but not a key: no command, sweep, gain set or study selects it.

Examples
--------
>>> from flexctl.laws.registry import controller_keys, label
>>> controller_keys()
('sta', 'nfsmc', 'smc', 'pd', 'composite')
>>> [label(k) for k in controller_keys()]
['STA', 'NF-SMC', 'SMC', 'CT-PD', 'composite SMC']
"""

from __future__ import annotations

import inspect
import math
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, Callable, Mapping

import control as ct

from ..model.params import ArmParameters
from ..native.codes import LAWS, LawCode, c_constants, gain_layout, gain_offsets, kinds, law_code
from .composite import CompositeLaw, composite_smc
from .computed_torque import computed_torque
from .nf_smc import NFSMCLaw, nf_smc
from .smc import SMCLaw, smc
from .super_twisting import STALaw, super_twisting

__all__ = ["LawCode", "Controller", "LAWS", "REGISTRY", "controller_keys", "entry", "label", "key_of",
           "make_block", "kinds", "law_code", "gain_layout", "gain_offsets", "c_constants"]


@dataclass(frozen=True)
class Controller:
    """One user-selectable controller.

    Attributes
    ----------
    key : str
        Its key on the command line, in sweeps, gain sets and result files.
    label : str
        Its name in tables and figures.
    factory : callable
        ``factory(nominal, *, dt, ..., **gains)`` -> the python-control block.
    law : type
        The `ControlLaw` subclass behind the block (its C kind: `kind`).
    defaults : Mapping
        The untuned gains, as factory keywords (the ``untuned`` gain set): the factory's
        keyword defaults, else the law's `ControlLaw.default_gains`.
    """

    key: str
    label: str
    factory: Callable[..., ct.NonlinearIOSystem]
    law: type
    defaults: Mapping[str, Any]

    @property
    def kind(self) -> int:
        """The C kind code of `law` (`LAWS`)."""
        return law_code(self.law).kind

    def gain_names(self, n_delta: int = 4) -> tuple[str, ...]:
        """The law's gain layout for `n_delta` modal coordinates (the engine's and FMU's gain order)."""
        return gain_layout(self.law, n_delta)


def _row(key: str, label: str, factory: Callable[..., Any], law: type, *untuned: str) -> tuple[str, Controller]:
    """A row whose defaults are the gains `untuned`, each at the factory's keyword default, else the law's."""
    keywords = inspect.signature(factory).parameters
    defaults = {}
    for name in untuned:
        p = keywords.get(name)
        defaults[name] = law.default_gains[name] if p is None or p.default is p.empty else p.default
    return key, Controller(key, label, factory, law, MappingProxyType(defaults))


#: The controllers, by key, in table order (read-only). The names after the law are the gains of the
#: untuned set (in the order of its tables); their values are the factory's defaults (the law's).
REGISTRY: Mapping[str, Controller] = MappingProxyType(dict((
    _row("sta", "STA", super_twisting, STALaw, "lam", "k1", "k2", "phi"),
    _row("nfsmc", "NF-SMC", nf_smc, NFSMCLaw, "lam", "K", "gamma", "spread", "kf", "phi_f"),
    _row("smc", "SMC", smc, SMCLaw, "lam", "K", "kc", "phi"),
    _row("pd", "CT-PD", computed_torque, SMCLaw, "lam", "K"),
    _row("composite", "composite SMC", composite_smc, CompositeLaw, "lam", "k1", "k2", "phi", "zeta_f"),
)))


def controller_keys() -> tuple[str, ...]:
    """The registered keys, in table order.

    Examples
    --------
    >>> from flexctl.laws.registry import controller_keys
    >>> "composite" in controller_keys()
    True
    """
    return tuple(REGISTRY)


def entry(key: str) -> Controller:
    """The registry row of `key`.

    Raises
    ------
    ValueError
        For an unknown key, naming it and the known keys.

    Examples
    --------
    >>> from flexctl.laws.registry import entry
    >>> entry("pd").label, entry("pd").law.__name__, entry("pd").kind
    ('CT-PD', 'SMCLaw', 0)
    >>> entry("lqr")
    Traceback (most recent call last):
    ...
    ValueError: controller must be one of sta, nfsmc, smc, pd, composite, got 'lqr'
    """
    if not isinstance(key, str) or key not in REGISTRY:
        raise ValueError(f"controller must be one of {', '.join(REGISTRY)}, got {key!r}")
    return REGISTRY[key]


def label(key: str) -> str:
    """The name of `key` in tables and figures.

    Examples
    --------
    >>> from flexctl.laws.registry import label
    >>> label("composite")
    'composite SMC'
    """
    return entry(key).label


def key_of(name: str) -> str:
    """The key of a table label (``"NF-SMC"`` -> ``"nfsmc"``).

    Raises
    ------
    ValueError
        For an unknown label, naming it and the known labels.

    Examples
    --------
    >>> from flexctl.laws.registry import key_of
    >>> key_of("CT-PD")
    'pd'
    """
    for k, e in REGISTRY.items():
        if e.label == name:
            return k
    raise ValueError(f"controller must be one of {sorted(e.label for e in REGISTRY.values())}, got {name!r}")


def make_block(key: str, nominal: ArmParameters | None = None, *, dt: float = 1e-3,
               **kwargs: Any) -> ct.NonlinearIOSystem:
    """The block of controller `key`: its factory with its default gains, overridden by `kwargs`.

    Parameters
    ----------
    key : str
        A key of `REGISTRY`.
    nominal : ArmParameters, optional
        The controller's model of the arm (None: the factory's default arm).
    dt : float
        Sample time Ts [s] (default 1 ms), 0 for a continuous-time block.
    **kwargs
        Gains and factory options (``tau_max``, ``backend``, ``decoupling``, ...).

    Returns
    -------
    control.NonlinearIOSystem

    Raises
    ------
    ValueError
        For an unknown key or a bad gain (named).

    Examples
    --------
    >>> from flexctl.laws.registry import make_block
    >>> c = make_block("pd", lam=20.0)
    >>> c.params["ctpd_lam"].tolist(), c.params["ctpd_K"].tolist(), c.dt
    ([20.0, 20.0], [10.0, 10.0], 0.001)
    """
    e = entry(key)
    return e.factory(nominal, dt=dt, **{**e.defaults, **kwargs})


def _check_table() -> None:
    """Refuse kinds that are not 0..n-1 in order, a key whose law has no C twin, or a law whose gains
    are not its C twin's layout."""
    if [c.kind for c in LAWS] != list(range(len(LAWS))):
        raise ValueError(f"LAWS kinds must be 0..{len(LAWS) - 1} in order, got {[c.kind for c in LAWS]}")
    for e in REGISTRY.values():
        law_code(e.law)
        if set(e.law.default_gains) - set(gain_layout(e.law)):
            raise ValueError(f"registry {e.key!r}: {e.law.__name__}.default_gains names a gain not in its layout")
        if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in e.defaults.values()):
            raise ValueError(f"registry {e.key!r}: defaults must be finite numbers, got {dict(e.defaults)!r}")


_check_table()
