"""The one controller table: key, factory, label, law class, C kind, gain layout and defaults.

Every place that lists the controllers reads this table: the command line
(``--controller`` choices), the sweep runner (`flexctl.runner`), tuning
(`flexctl.tune`), the comparison, the gain sets (`flexctl.gain_sets`), the
robustness atlas, the mode-convergence study and the compiled engine
(`flexctl.engine.KINDS`). A new controller is one row of `REGISTRY` (and, for
a new law, one row of `LAWS` and its C twin in ``fmu/arm_control.c``).

Two tables:

`LAWS`
    Each law class with a C twin: its ``CtrlKind`` code, the enum name and the
    prefix of its gain offsets ``CTRL_G_<prefix>_<GAIN>`` in
    ``fmu/arm_control.h`` (`c_constants` writes these constants). The
    saturated STA (``super_twisting(form="saturated")``) is a law here but
    not a key of its own: no command, sweep, gain set or study selects it.
`REGISTRY`
    The user-selectable controllers, by key, in table order: ``sta``,
    ``nfsmc``, ``smc``, ``pd``, ``composite``. ``defaults`` are the untuned
    gains (the factory keywords of the ``untuned`` gain set, the paper
    experiment's gains); a law's own `ControlLaw.default_gains` fill in any
    gain a factory is not given.

Examples
--------
>>> from flexctl.laws.registry import controller_keys, label
>>> controller_keys()
('sta', 'nfsmc', 'smc', 'pd', 'composite')
>>> [label(k) for k in controller_keys()]
['STA', 'NF-SMC', 'SMC', 'CT-PD', 'composite SMC']
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, Callable, Mapping

import control as ct

from ..model.params import ArmParameters
from .composite import CompositeLaw, composite_smc
from .computed_torque import computed_torque
from .nf_smc import NFSMCLaw, nf_smc
from .smc import SMCLaw, smc
from .super_twisting import SaturatedSTALaw, STALaw, super_twisting

__all__ = ["LawCode", "Controller", "LAWS", "REGISTRY", "controller_keys", "entry", "label", "key_of",
           "make_block", "kinds", "law_code", "gain_layout", "gain_offsets", "c_constants"]


@dataclass(frozen=True)
class LawCode:
    """A law class and its C twin in ``fmu/arm_control.c``.

    Attributes
    ----------
    law : type
        The `ControlLaw` subclass (the specification).
    kind : int
        Its ``CtrlKind`` code (the engine's and the controller FMU's ``kind``).
    enum : str
        The ``CtrlKind`` constant, e.g. ``"CTRL_STA"``.
    prefix : str
        Gain offsets are ``CTRL_G_<prefix>_<GAIN>`` (``lam`` is the shared ``CTRL_G_LAM``).
    note : str
        What the kind is, for the header's comment.
    """

    law: type
    kind: int
    enum: str
    prefix: str
    note: str


#: The laws with a C twin, in kind order.
LAWS: tuple[LawCode, ...] = (
    LawCode(SMCLaw, 0, "CTRL_SMC", "SMC", "classic SMC (eq. 20, corrected); no states"),
    LawCode(STALaw, 1, "CTRL_STA", "STA", "simplified STA (eqs. 14-15); states z[0..NL-1]"),
    LawCode(SaturatedSTALaw, 2, "CTRL_STA_SATURATED", "SAT", "saturated STA (eqs. 7-11); states u1[0..NL-1]"),
    LawCode(NFSMCLaw, 3, "CTRL_NFSMC", "NF",
            "neuro-fuzzy SMC (eqs. 28-40, corrected); states T (NL x CTRL_N_RULES)"),
    LawCode(CompositeLaw, 4, "CTRL_COMPOSITE", "COMP",
            "composite SMC: slow STA + fast modal damping; states z[0..NL-1], thf[0..NL-1]"),
)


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
        The untuned gains, as factory keywords (the ``untuned`` gain set).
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


def _row(key: str, label: str, factory: Callable[..., Any], law: type, **defaults: Any) -> tuple[str, Controller]:
    return key, Controller(key, label, factory, law, MappingProxyType(defaults))


#: The controllers, by key, in table order (read-only).
REGISTRY: Mapping[str, Controller] = MappingProxyType(dict((
    _row("sta", "STA", super_twisting, STALaw, lam=5.0, k1=15.0, k2=110.0, phi=0.0),
    _row("nfsmc", "NF-SMC", nf_smc, NFSMCLaw, lam=5.0, K=10.0, gamma=50.0, spread=0.5, kf=2.0, phi_f=0.05),
    _row("smc", "SMC", smc, SMCLaw, lam=5.0, K=0.0, kc=5.0, phi=0.0),
    _row("pd", "CT-PD", computed_torque, SMCLaw, lam=5.0, K=10.0),
    _row("composite", "composite SMC", composite_smc, CompositeLaw, lam=5.0, k1=15.0, k2=110.0, phi=0.0,
         zeta_f=2 ** -0.5),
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


def kinds() -> dict[str, int]:
    """Law class name -> C kind code, for every law with a C twin.

    Examples
    --------
    >>> from flexctl.laws.registry import kinds
    >>> kinds()
    {'SMCLaw': 0, 'STALaw': 1, 'SaturatedSTALaw': 2, 'NFSMCLaw': 3, 'CompositeLaw': 4}
    """
    return {c.law.__name__: c.kind for c in LAWS}


def law_code(law: Any) -> LawCode:
    """The `LawCode` of a law class or instance.

    Raises
    ------
    ValueError
        For a law without a C twin, naming it and the known laws.

    Examples
    --------
    >>> from flexctl.laws.registry import law_code
    >>> from flexctl.laws.super_twisting import SaturatedSTALaw
    >>> law_code(SaturatedSTALaw).enum
    'CTRL_STA_SATURATED'
    """
    cls = law if isinstance(law, type) else type(law)
    for c in LAWS:
        if c.law is cls:
            return c
    raise ValueError(f"the engine has no C twin of {cls.__name__}; known: {sorted(kinds())}")


def gain_layout(law: Any, n_delta: int = 4) -> tuple[str, ...]:
    """The gain names of a law class (the flat gain array's order) for `n_delta` modal coordinates.

    Examples
    --------
    >>> from flexctl.laws.registry import gain_layout
    >>> from flexctl.laws.composite import CompositeLaw
    >>> gain_layout(CompositeLaw, 2)
    ('lam', 'k1', 'k2', 'phi', 'kappa', 'G0', 'G1', 'K')
    """
    cls = law if isinstance(law, type) else type(law)
    layout = getattr(cls, "layout", None)
    return tuple(layout(n_delta)) if layout is not None else tuple(cls.gain_names)


def _symbolic(code: LawCode) -> tuple[list[tuple[str, str]], str]:
    """``[(constant, C expression)]`` of a law's gain offsets and its gain count, in CTRL_NL and ARM_ND.

    The fast-gain columns ``G0 .. G{ARM_ND-1}`` of the composite SMC are one block ``CTRL_G_<prefix>_G``.
    """
    names = gain_layout(code.law, 2)
    if names[0] != "lam":
        raise ValueError(f"{code.law.__name__}: the first gain must be lam (CTRL_G_LAM = 0), got {names[0]!r}")
    block = "G0" in names
    fixed = [n for n in names if not (n.startswith("G") and n[1:].isdigit())]
    out: list[tuple[str, str]] = []
    g_at = names.index("G0") if block else len(names)
    for i, n in enumerate(fixed[1:], start=1):
        const = f"CTRL_G_{code.prefix}_{n.upper()}"
        if i < g_at:
            out.append((const, f"({i} * CTRL_NL)"))
        else:
            k = i - g_at
            out.append((const, f"(CTRL_G_{code.prefix}_G + CTRL_NL * ARM_ND"
                               + (f" + {k} * CTRL_NL)" if k else ")")))
        if block and i == g_at - 1:
            out.append((f"CTRL_G_{code.prefix}_G", f"({g_at} * CTRL_NL)"))
    count = f"(({len(fixed)} + ARM_ND) * CTRL_NL)" if block else f"({len(fixed)} * CTRL_NL)"
    return out, count


def gain_offsets(law: Any, n_links: int = 2, n_delta: int = 4) -> dict[str, int]:
    """First entry of each gain in the flat gain array (``n_links`` entries per gain).

    Examples
    --------
    >>> from flexctl.laws.registry import gain_offsets
    >>> from flexctl.laws.smc import SMCLaw
    >>> gain_offsets(SMCLaw, n_links=3)
    {'lam': 0, 'K': 3, 'kc': 6, 'phi': 9, 'kappa': 12}
    """
    return {n: i * n_links for i, n in enumerate(gain_layout(law, n_delta))}


def c_constants() -> str:
    """The C constants of the laws: ``CtrlKind``, ``CTRL_N_KINDS``, the ``CTRL_G_*`` offsets and
    ``CTRL_N_GAINS_<prefix>`` (the value of ``ctrl_n_gains``), as header text.

    The expressions are in ``CTRL_NL`` (joints) and ``ARM_ND`` (modal coordinates), so one text
    serves every arm; they are those written by hand in ``fmu/arm_control.h``.

    Examples
    --------
    >>> from flexctl.laws.registry import c_constants
    >>> text = c_constants()
    >>> "#define CTRL_G_STA_K2 (2 * CTRL_NL)" in text, "#define CTRL_N_GAINS_COMP ((6 + ARM_ND) * CTRL_NL)" in text
    (True, True)
    """
    width = max(len(c.enum) for c in LAWS) + len(" = ,") + len(str(len(LAWS)))
    lines = ["/* generated by flexctl.laws.registry.c_constants from flexctl.laws.registry.LAWS */",
             "typedef enum {"]
    for i, c in enumerate(LAWS):
        head = f"    {c.enum} = {c.kind}{',' if i < len(LAWS) - 1 else ''}"
        lines.append(f"{head.ljust(width + 4)} /* {c.note} */")
    lines += ["} CtrlKind;", f"#define CTRL_N_KINDS {len(LAWS)}", "",
              "/* Gain offsets (NL entries each: joint 0 .. joint NL-1). */",
              "#define CTRL_G_LAM 0             /* every law: surface slope lambda [1/s] */"]
    for c in LAWS:
        offsets, count = _symbolic(c)
        lines.append(f"/* {c.enum}: {', '.join(gain_layout(c.law, 2)).replace('G0, G1', 'G0..G{ND-1}')} */")
        lines += [f"#define {name} {expr}" for name, expr in offsets]
        lines.append(f"#define CTRL_N_GAINS_{c.prefix} {count}")
    return "\n".join(lines) + "\n"


def _check_table() -> None:
    """Refuse a table whose kinds are not 0..n-1 in order, or a key whose law has no C twin."""
    if [c.kind for c in LAWS] != list(range(len(LAWS))):
        raise ValueError(f"LAWS kinds must be 0..{len(LAWS) - 1} in order, got {[c.kind for c in LAWS]}")
    for e in REGISTRY.values():
        law_code(e.law)
        if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in e.defaults.values()):
            raise ValueError(f"registry {e.key!r}: defaults must be finite numbers, got {dict(e.defaults)!r}")


_check_table()
