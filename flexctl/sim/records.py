"""The two result types of a closed-loop simulation, and what every result says about itself.

`LoopResult` is one run through python-control (`flexctl.loops.simulate`),
`BatchResult` many runs through the fast path (`flexctl.loops.simulate_batch`).
Both follow python-control's `control.TimeResponseData` conventions; their
save, load, metrics, plot and display methods are implemented in
`flexctl.results` and `flexctl.sim.plots`.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import os
from pathlib import Path
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
import control as ct

from .outcome import divergence_reason, result_kind
from .result_io import META_KEY

__all__ = ["LoopResult", "BatchResult", "load_result", "result_kind", "divergence_reason"]


class _ResultAPI:
    """Save, load, plot, metrics and display of a result (implemented in `flexctl.results`).

    python-control's `control.TimeResponseData` conventions: ``time``,
    ``outputs``, ``states``, ``inputs`` (indexed (signal, time) for one run,
    (signal, run, time) for a batch, by name or index), the labels,
    ``result(squeeze=...)``, ``to_pandas()`` and ``plot()`` returning a
    `control.ControlPlot` (see `flexctl.results.time_response`).
    """

    _squeeze: bool | None = None

    def time_response(self) -> ct.TimeResponseData:
        """The result as a `control.TimeResponseData` (`flexctl.results.time_response`)."""
        from .result_io import time_response

        cache = self.__dict__.setdefault("_time_response", {})
        if self._squeeze not in cache:
            cache[self._squeeze] = time_response(self, self._squeeze)
        return cache[self._squeeze]

    def __call__(self, squeeze: bool | None = None) -> Any:
        """A copy whose ``outputs``, ``states`` and ``inputs`` use python-control's `squeeze`."""

        other = copy.copy(self)
        other.__dict__.pop("_time_response", None)
        other._squeeze = squeeze
        return other

    @property
    def time(self) -> np.ndarray:
        """Time points [s] (python-control's ``time``)."""
        return self.time_response().time

    @property
    def outputs(self) -> np.ndarray:
        """Output signals, (signal, time) or, for a batch, (signal, run, time); index by name."""
        return self.time_response().outputs

    @property
    def states(self) -> np.ndarray:
        """States, indexed like `outputs` (a batch: the plant's ``[q, q']``)."""
        return self.time_response().states

    @property
    def inputs(self) -> np.ndarray | None:
        """Inputs ``d[0..1]``, indexed like `outputs` (None for a batch: it does not keep them)."""
        return self.time_response().inputs

    @property
    def output_labels(self) -> list[str]:
        """Names of the `outputs`."""
        return list(self.time_response().output_labels)

    @property
    def state_labels(self) -> list[str]:
        """Names of the `states`."""
        return list(self.time_response().state_labels)

    @property
    def input_labels(self) -> list[str]:
        """Names of the `inputs`."""
        return list(self.time_response().input_labels)

    def to_pandas(self) -> Any:
        """A `pandas.DataFrame`, one column per signal (needs pandas, not a flexctl dependency)."""
        from .result_io import result_to_pandas

        return result_to_pandas(self)

    def metrics(self, theta0: Any = None, thetaF: Any = None, tf: float | None = None) -> Any:
        """Metrics (`flexctl.results.result_metrics`): a `flexctl.metrics.Metrics`, one per run for a batch."""
        from .result_io import result_metrics

        return result_metrics(self, theta0, thetaF, tf)

    def plot(self, **kwargs: Any) -> Any:
        """Position error, tip deflection and torque (`flexctl.results.plot_result`).

        Returns a `control.ControlPlot`: ``.figure``, ``.axes`` (3 x 1), ``.lines``.
        """
        from .plots import plot_result
        from .result_io import control_plot

        fig = plot_result(self, **kwargs)
        return control_plot(fig, fig.axes[:3])

    def save(self, path: Any, metadata: dict[str, Any] | None = None) -> Any:
        """Write the result to one ``.npz`` file (`flexctl.results.save_result`); returns the path."""
        from .result_io import save_result

        return save_result(self, path, metadata)

    @classmethod
    def load(cls, path: Any) -> Any:
        """Read a result written by `save` (`flexctl.results.load_result`)."""
        res = load_result(path)
        if not isinstance(res, cls):
            raise ValueError(f"{str(path)!r} holds a {type(res).__name__}, not a {cls.__name__}")
        return res

    def __repr__(self) -> str:
        from .result_io import result_repr

        return result_repr(self)

    def _repr_html_(self) -> str:
        from .result_io import result_html

        return result_html(self)


@dataclass(repr=False)
class LoopResult(_ResultAPI):
    """Outcome of one closed-loop run.

    Attributes
    ----------
    status : str
        ``"ok"`` or ``"diverged"``.
    response : control.TimeResponseData or None
        The response (None when diverged inside python-control).
    message : str
        Why the run diverged.
    """

    kind: ClassVar[str] = "LoopResult"     # `flexctl.sim.outcome.result_kind`

    status: str
    response: Any = None
    message: str = ""

    @property
    def diverged(self) -> bool:
        """Whether the run was flagged diverged."""
        return self.status == "diverged"

    def signal(self, name: str) -> np.ndarray:
        """One output signal by name."""
        return np.asarray(self.response.outputs[name])


@dataclass(repr=False)
class BatchResult(_ResultAPI):
    """Trajectories of a batch of runs from `simulate_batch`.

    The attributes ``theta``, ``dtheta``, ``delta``, ``ddelta`` (modal
    coordinates), ``tip_deflection``, ``tau``, ``s`` have shape
    (nb, nt, ...), run first and signal last; the reference ``theta_d``,
    ``dtheta_d`` is the same for every run and has shape (nt, 2), which
    broadcasts against them (``b.theta - b.theta_d``). ``diverged`` is a
    boolean mask (nb,); a diverged run's samples after the divergence are NaN.

    The python-control view (`time`, `outputs`, `states`, ...) holds the same
    numbers indexed (signal, run, time), as `control.TimeResponseData` holds
    several traces, the reference with a run axis like every signal:
    ``b.outputs["theta[1]"]`` is ``b.theta[:, :, 1]``.
    """

    kind: ClassVar[str] = "BatchResult"     # `flexctl.sim.outcome.result_kind`

    t: np.ndarray
    theta: np.ndarray
    dtheta: np.ndarray
    delta: np.ndarray
    ddelta: np.ndarray
    tip_deflection: np.ndarray
    tau: np.ndarray
    s: np.ndarray
    theta_d: np.ndarray
    dtheta_d: np.ndarray
    diverged: np.ndarray
    controller_states: np.ndarray = field(repr=False, default=None)
    #: Why each run stopped ("" for a run that did not diverge), worded as `ModelValidityError`.
    message: list = field(repr=False, default=None)
    #: Time [s] of the sample whose step left the model's range (NaN for a run that did not).
    t_diverged: np.ndarray = field(repr=False, default=None)
    #: The controller's per-joint torque limit [N m] (inf: none).
    tau_max: np.ndarray = field(repr=False, default=None)

    @property
    def status(self) -> list[str]:
        """``"ok"`` / ``"diverged"`` per run."""
        return ["diverged" if d else "ok" for d in self.diverged]


def load_result(path: str | os.PathLike) -> Any:
    """Read a result written by `save_result`.

    Returns
    -------
    LoopResult or BatchResult
        With a ``metadata`` attribute: the dict given to `save_result`, plus
        ``"versions"`` (of the saving session) and ``"saved"``.

    Raises
    ------
    ValueError
        If the file is not a flexctl result file.
    FileNotFoundError
        If there is no such file.
    """
    path = Path(path)
    try:
        data = np.load(path, allow_pickle=False)
    except (OSError, ValueError) as exc:
        if not path.exists():
            raise FileNotFoundError(f"no result file {str(path)!r}") from None
        raise ValueError(f"{str(path)!r} is not a flexctl result file ({exc})") from None
    with data:
        if META_KEY not in data.files:
            raise ValueError(f"{str(path)!r} is not a flexctl result file (no metadata record)")
        record = json.loads(str(data[META_KEY]))
        arrays = {k: data[k] for k in data.files if k != META_KEY}
    meta = {**record.get("metadata", {}), "versions": record.get("versions", {}), "saved": record.get("saved")}
    if record.get("kind") == "BatchResult":
        names = {f.name for f in dataclasses.fields(BatchResult)}
        kw: dict[str, Any] = {k: v for k, v in arrays.items() if k in names}
        for k in record.get("lists", []):
            if k in kw:
                kw[k] = kw[k].tolist()
        for k in record.get("nones", []):
            if k in names:
                kw[k] = None
        result = BatchResult(**kw)
    elif record.get("kind") == "LoopResult":
        response = None
        if "time" in arrays:
            response = ct.TimeResponseData(
                arrays["time"], arrays["outputs"], arrays["states"], arrays["inputs"],
                output_labels=record["output_labels"], state_labels=record["state_labels"],
                input_labels=record["input_labels"], sysname=record.get("sysname"),
                params=record.get("params"), success=record.get("success", True),
                message=record.get("solver_message"))
        result = LoopResult(record["status"], response, record.get("message", ""))
    else:
        raise ValueError(f"{str(path)!r}: unknown result kind {record.get('kind')!r}")
    result.metadata = meta
    return result
