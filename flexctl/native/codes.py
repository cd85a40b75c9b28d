"""The C twins of the laws: kind codes, enum names and gain layouts, and the C constants made from them.

One row of `LAWS` per law class with a C twin in ``fmu/arm_control.c``: its
``CtrlKind`` code, the enum constant, the prefix of its gain offsets
``CTRL_G_<prefix>_<GAIN>`` and its gain layout (the order of the flat gain
array). The law classes take their ``gain_names`` from here, the engine
(`flexctl.native.packing`) its kind codes, and `c_constants` writes the
header ``arm_control_kinds.h`` that ``fmu/arm_control.h`` includes (the
engine and the controller FMUs compile it, `flexctl.native.codegen`), so
the C constants are generated, never synced by hand. The controller table
that users select from (key, factory, label, defaults) is
`flexctl.laws.registry`, which reads this one.

This module imports nothing of flexctl: the laws, the registry and the
native layer all read it.

Examples
--------
>>> from flexctl.native.codes import gain_layout, law_code
>>> law_code("STALaw").kind, gain_layout("STALaw")
(1, ('lam', 'k1', 'k2', 'phi', 'kappa'))
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

__all__ = ["LawCode", "LAWS", "FAST_GAINS", "law_code", "gain_layout", "gain_offsets", "kinds", "c_constants",
           "CONTROL_HEADER"]

#: The generated header's name (included by ``fmu/arm_control.h``).
CONTROL_HEADER = "arm_control_kinds.h"
#: Placeholder of a layout for the fast-gain columns ``G0 .. G{n_delta-1}`` (one per modal coordinate).
FAST_GAINS = "G*"


@dataclass(frozen=True)
class LawCode:
    """A law class and its C twin in ``fmu/arm_control.c``.

    Attributes
    ----------
    name : str
        The `ControlLaw` subclass's name (the specification).
    kind : int
        Its ``CtrlKind`` code (the engine's and the controller FMU's ``kind``).
    enum : str
        The ``CtrlKind`` constant, e.g. ``"CTRL_STA"``.
    prefix : str
        Gain offsets are ``CTRL_G_<prefix>_<GAIN>`` (``lam``, first in every law, is ``CTRL_G_LAM``).
    gains : tuple of str
        The gain layout; `FAST_GAINS` stands for the columns ``G0 .. G{n_delta-1}``.
    note : str
        What the kind is, for the header's comment.
    """

    name: str
    kind: int
    enum: str
    prefix: str
    gains: tuple[str, ...]
    note: str


#: The laws with a C twin, in kind order.
LAWS: tuple[LawCode, ...] = (
    LawCode("SMCLaw", 0, "CTRL_SMC", "SMC", ("lam", "K", "kc", "phi", "kappa"),
            "classic SMC (eq. 20, corrected); no states"),
    LawCode("STALaw", 1, "CTRL_STA", "STA", ("lam", "k1", "k2", "phi", "kappa"),
            "simplified STA (eqs. 14-15); states z[0..NL-1]"),
    LawCode("SaturatedSTALaw", 2, "CTRL_STA_SATURATED", "SAT",
            ("lam", "W", "lam_u", "rho", "s0", "v_max", "phi", "kappa"),
            "saturated STA (eqs. 7-11); states u1[0..NL-1]"),
    LawCode("NFSMCLaw", 3, "CTRL_NFSMC", "NF", ("lam", "K", "gamma", "nu", "spread", "kf", "phi_f", "kappa"),
            "neuro-fuzzy SMC (eqs. 28-40, corrected); states T (NL x CTRL_N_RULES)"),
    LawCode("CompositeLaw", 4, "CTRL_COMPOSITE", "COMP", ("lam", "k1", "k2", "phi", "kappa", FAST_GAINS, "K"),
            "composite SMC: slow STA + fast modal damping; states z[0..NL-1], thf[0..NL-1]"),
)


def law_code(law: Any) -> LawCode:
    """The `LawCode` of a law (its class, an instance, or the class name).

    Raises
    ------
    ValueError
        For a law without a C twin, naming it and the known laws.

    Examples
    --------
    >>> from flexctl.native.codes import law_code
    >>> from flexctl.laws.super_twisting import SaturatedSTALaw
    >>> law_code(SaturatedSTALaw).enum, law_code(SaturatedSTALaw()).kind
    ('CTRL_STA_SATURATED', 2)
    """
    name = law if isinstance(law, str) else (law if isinstance(law, type) else type(law)).__name__
    for c in LAWS:
        if c.name == name:
            return c
    raise ValueError(f"the engine has no C twin of {name}; known: {sorted(kinds())}")


def gain_layout(law: Any, n_delta: int = 4) -> tuple[str, ...]:
    """The gain names of a law (the flat gain array's order) for `n_delta` modal coordinates.

    Examples
    --------
    >>> from flexctl.native.codes import gain_layout
    >>> gain_layout("CompositeLaw", 2)
    ('lam', 'k1', 'k2', 'phi', 'kappa', 'G0', 'G1', 'K')
    """
    out: list[str] = []
    for g in law_code(law).gains:
        out += [f"G{j}" for j in range(n_delta)] if g == FAST_GAINS else [g]
    return tuple(out)


def gain_offsets(law: Any, n_links: int = 2, n_delta: int = 4) -> dict[str, int]:
    """First entry of each gain in the flat gain array (``n_links`` entries per gain).

    Examples
    --------
    >>> from flexctl.native.codes import gain_offsets
    >>> gain_offsets("SMCLaw", n_links=3)
    {'lam': 0, 'K': 3, 'kc': 6, 'phi': 9, 'kappa': 12}
    """
    return {n: i * n_links for i, n in enumerate(gain_layout(law, n_delta))}


def kinds() -> dict[str, int]:
    """Law class name -> C kind code, for every law with a C twin.

    Examples
    --------
    >>> from flexctl.native.codes import kinds
    >>> kinds()
    {'SMCLaw': 0, 'STALaw': 1, 'SaturatedSTALaw': 2, 'NFSMCLaw': 3, 'CompositeLaw': 4}
    """
    return {c.name: c.kind for c in LAWS}


def _offsets(code: LawCode) -> tuple[list[tuple[str, str]], str]:
    """``[(constant, C expression)]`` of a law's gain offsets and its gain count, in CTRL_NL and ARM_ND.

    The fast-gain columns are one block ``CTRL_G_<prefix>_G`` of ``CTRL_NL * ARM_ND`` entries.
    """
    if code.gains[0] != "lam":
        raise ValueError(f"{code.name}: the first gain must be lam (CTRL_G_LAM = 0), got {code.gains[0]!r}")
    out: list[tuple[str, str]] = []
    fixed, after = 0, False                 # whole gains before the current one; past the fast block?
    base = f"CTRL_G_{code.prefix}_G"
    for g in code.gains:
        if g == FAST_GAINS:
            out.append((base, f"({fixed} * CTRL_NL)"))
            after, fixed = True, 0
            continue
        if g != "lam":
            k = f" + {fixed} * CTRL_NL" if fixed else ""
            out.append((f"CTRL_G_{code.prefix}_{g.upper()}",
                        f"({base} + CTRL_NL * ARM_ND{k})" if after else f"({fixed} * CTRL_NL)"))
        fixed += 1
    whole = sum(g != FAST_GAINS for g in code.gains)
    count = f"(({whole} + ARM_ND) * CTRL_NL)" if after else f"({whole} * CTRL_NL)"
    return out, count


def c_constants() -> str:
    """The header ``arm_control_kinds.h``: ``CtrlKind``, ``CTRL_N_KINDS``, the ``CTRL_G_*`` gain offsets and
    ``CTRL_N_GAINS_<prefix>`` (what ``ctrl_n_gains`` returns) of every law in `LAWS`.

    The expressions are in ``CTRL_NL`` (joints, ``arm_control.h``) and ``ARM_ND`` (modal coordinates,
    ``arm_config.h``), so one text serves every arm.

    Examples
    --------
    >>> from flexctl.native.codes import c_constants
    >>> text = c_constants()
    >>> "#define CTRL_G_STA_K2 (2 * CTRL_NL)" in text, "#define CTRL_N_GAINS_COMP ((6 + ARM_ND) * CTRL_NL)" in text
    (True, True)
    """
    guard = re.sub(r"\W", "_", CONTROL_HEADER.upper())
    width = max(len(c.enum) for c in LAWS) + 8
    lines = [f"/* {CONTROL_HEADER} -- generated by flexctl.native.codes.c_constants from flexctl.native.codes.LAWS;",
             " * do not edit. The kinds of the control laws and the offsets of their gains in the flat gain",
             " * array (NL entries each: joint 0 .. joint NL-1). */",
             f"#ifndef {guard}", f"#define {guard}", "", "typedef enum {"]
    for i, c in enumerate(LAWS):
        head = f"    {c.enum} = {c.kind}{',' if i < len(LAWS) - 1 else ''}"
        lines.append(f"{head.ljust(width)} /* {c.note} */")
    lines += ["} CtrlKind;", f"#define CTRL_N_KINDS {len(LAWS)}", "",
              "#define CTRL_G_LAM 0             /* every law: surface slope lambda [1/s] */"]
    for c in LAWS:
        offsets, count = _offsets(c)
        lines.append(f"/* {c.enum}: {', '.join(c.gains).replace(FAST_GAINS, 'G0..G{ARM_ND-1}')} */")
        lines += [f"#define {name} {expr}" for name, expr in offsets]
        lines.append(f"#define CTRL_N_GAINS_{c.prefix} {count}")
    lines += ["", f"#endif /* {guard} */"]
    return "\n".join(lines) + "\n"
