"""What a result says about itself: which of the two result types it is, and why a run diverged.

A leaf of `flexctl.sim`: the result types (`flexctl.sim.records`), their
file format and display (`flexctl.sim.result_io`) and their figures
(`flexctl.sim.plots`) all read it, so none of them needs another's types.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["result_kind", "divergence_reason"]


def result_kind(result: Any) -> str:
    """``"BatchResult"`` or ``"LoopResult"``: which of the two result types `result` is.

    Examples
    --------
    >>> from flexctl.sim.records import LoopResult
    >>> from flexctl.sim.outcome import result_kind
    >>> result_kind(LoopResult("ok"))
    'LoopResult'
    """
    kind = getattr(type(result), "kind", None)
    if kind in ("BatchResult", "LoopResult"):
        return kind
    raise ValueError(f"result must be a LoopResult or a BatchResult, got {type(result).__name__}")


def divergence_reason(result: Any, run: int = 0) -> str:
    """Why run `run` diverged, or ``""`` if it did not.

    Uses the result's per-run ``message`` when the engine records one;
    otherwise states what the fast path checks (model validity range, finite
    state and torque).
    """
    if result_kind(result) == "LoopResult":
        return result.message if result.diverged else ""
    if not bool(np.asarray(result.diverged)[run]):
        return ""
    msgs = getattr(result, "message", None)
    if msgs is not None and len(msgs) > run and msgs[run]:
        return str(msgs[run])
    return "left the model's validity range or went non-finite"
