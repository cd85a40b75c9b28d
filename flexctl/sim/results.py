"""Save, load, measure, plot and display closed-loop results.

The code behind the methods of `flexctl.loops.LoopResult` (one run through
python-control) and `flexctl.loops.BatchResult` (many runs through the fast
path): ``save``/``load`` (one ``.npz`` file: the arrays plus a JSON
metadata record with the gains, seed and package versions), ``metrics``,
``plot``, a short ``repr`` and ``_repr_html_`` for Jupyter, and
`plot_tip_path`, the end effector's x-y path.

This module gathers them: the result types and `load_result` live in
`flexctl.sim.records`, the file format, metrics and display in
`flexctl.sim.result_io`, the figures in `flexctl.sim.plots`.

Signals are named as the blocks name them, 0-based: ``tau[0]``,
``theta[1]``, ``tip_deflection[0]``; figure labels use the same indices
(:math:`\\tau_0`, :math:`\\theta_1`).

Examples
--------
>>> import tempfile, pathlib
>>> import numpy as np
>>> from flexctl.controllers import smc
>>> from flexctl.loops import simulate_batch
>>> from flexctl.results import load_result
>>> T = np.arange(0, 0.2, 1e-3)
>>> b = simulate_batch(smc(), T, np.zeros((2, 2, T.size)))
>>> path = b.save(pathlib.Path(tempfile.mkdtemp()) / "runs.npz", metadata={"seed": 0})
>>> again = load_result(path)
>>> bool(np.array_equal(again.theta, b.theta, equal_nan=True)), again.metadata["seed"]
(True, 0)
>>> again
BatchResult(2 runs x 200 samples, t = 0 .. 0.199 s, 0 diverged, 4 modal coordinates)
"""

from __future__ import annotations

from .outcome import divergence_reason
from .plots import chatters, draw_signal, envelope, mark_divergence, plot_result, plot_tip_path, short_reason
from .records import BatchResult, LoopResult, load_result
from .result_io import (FORMAT_VERSION, control_plot, result_html, result_metrics, result_repr, result_to_pandas,
                        save_result, time_response)

__all__ = ["save_result", "load_result", "result_metrics", "plot_result", "plot_tip_path", "time_response",
           "result_to_pandas", "control_plot",
           "result_repr", "result_html", "envelope", "chatters", "draw_signal", "mark_divergence", "short_reason",
           "divergence_reason", "FORMAT_VERSION", "LoopResult", "BatchResult"]
