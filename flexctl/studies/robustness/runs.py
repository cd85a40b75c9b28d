"""The robustness atlas: every controller over box x sigma x seeds, on the engine.

Each run is the paper's move (0 -> 0.5 rad on both joints, eq. 41 with
t_f = 3 s, the controller sampled at 1 kHz, the factories' torque limit
(2.0, 0.8) N m), on a true plant of the box, with the eq. 42 disturbance
(`flexctl.reference.disturbance`, ``scaling="acceleration"``: sigma in
rad/s^2) of the run's seed. The controller keeps its nominal model. The
shaped variants track the input-shaped reference of
`flexctl.shaping.modal_shaper` (the two lowest locked-joint modes of the
nominal arm, as `flexctl.vibration` does).

Metrics of a run (both joints / links, the worst one reported):

precision [rad]
    ``max |theta - theta_F|`` over ``t >= precision_from`` (6 s).
residual_tip [m]
    `flexctl.metrics.residual_tip_vibration`: ``max |w_i|`` over
    ``[t_move + 1, t_move + 5]`` s, ``t_move`` the end of the commanded move
    (t_f, or t_f plus the shaper's length), the window cut at the end of the
    run (at least 2 s of it must fit).
peak_torque [N m], saturation
    ``max |tau_i|`` and the fraction of samples at the torque limit (before
    the stop for a diverged run).
meets_targets
    Not diverged, precision <= 1e-3 rad and residual tip <= 3 mm.

Who failed (`who_failed`), for a run the engine stopped:

``"controller"``
    The controller's own nominal model refused the state (its message starts
    with ``"controller's nominal model:"``) or its torque was not finite.
``"actuator"``
    The true plant's check stopped the run while the torque of a joint sat at
    its limit for more than half of the last 0.5 s before the stop: the law
    asked for more than the motor gives, and the loop lost its authority.
``"model"``
    The true plant left the model's validity range (tip deflection beyond
    its range, ``B(q)`` not positive definite, a non-finite state) without
    that saturation: the controller had authority and drove the arm where
    the model can no longer judge it.
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import os
from concurrent.futures import Executor
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from ..._deprecate import renamed_keywords
from ...laws.registry import REGISTRY, label
from ...model.params import ArmParameters
from .box import DEFAULT_BOX, Plants, UncertaintyBox, default_box
from .result import AtlasResult

__all__ = ["CONTROLLERS", "SENSORS", "TARGETS", "atlas", "AtlasResult", "make_controller", "who_failed",
           "atlas_points", "run_chunk", "default_plants", "check_atlas", "min_t_end",
           "available", "noise_seed"]

#: The atlas's input-shaped variants: key -> (registry key of the law, shaper kind of `flexctl.shaping`).
_SHAPED = {"sta+zvd": ("sta", "ZVD"), "sta+ei": ("sta", "EI")}
#: Atlas controllers: key -> (label, registry key of the law, shaper kind or None): every controller of
#: `flexctl.laws.registry`, then the shaped variants.
CONTROLLERS: dict[str, tuple[str, str, str | None]] = {
    **{k: (e.label, k, None) for k, e in REGISTRY.items()},
    **{k: (f"{label(law)} + {kind}", law, kind) for k, (law, kind) in _SHAPED.items()},
}

#: Tip-deflection noise [m] of ``"noisy"``, on the tip where it is largest (link 1): 2 % of the model's range.
_TIP_NOISE = 2e-3
#: Bandwidth [rad/s] of the differentiating observer behind the modal rates of ``"noisy"`` (20 Hz).
_RATE_BANDWIDTH = 2 * math.pi * 20.0


def _sensor_models() -> dict[str, Any]:
    from ...signals.sensors import SensorModel

    delta = SensorModel.from_tip_noise(_TIP_NOISE).delta_noise
    return {"ideal": None, "encoder": SensorModel(),
            "noisy": SensorModel(delta_noise=delta, ddelta_noise=delta * _RATE_BANDWIDTH, delay=True)}


#: The atlas's sensor models (`flexctl.sensors.SensorModel`) by label:
#: ``ideal`` (None: the controller reads the true state); ``encoder`` (2**16 counts per revolution,
#: 9.6e-5 rad, deflections exact); ``noisy`` (the encoder, white noise on the modal coordinates worth
#: 2 mm std on the tip where it is largest, on the modal rates that std times a 20 Hz differentiating
#: observer's bandwidth 2 pi 20 rad/s, and the torque applied one sample late).
SENSORS: dict[str, Any] = _sensor_models()

#: Targets of issue 15: precision [rad] and residual tip vibration [m].
TARGETS = {"precision": 1e-3, "residual_tip": 3e-3}

_TS = 1e-3
_MOVE = {"theta0": 0.0, "thetaF": 0.5, "tf": 3.0}
_RESIDUAL_WINDOW = (1.0, 5.0)
_MIN_RESIDUAL = 2.0                         # s of the residual window that must fit in the run
_SATURATED_WINDOW = 0.5                     # s before the stop examined by who_failed


# ------------------------------------------------------------ controllers
def make_controller(key: str, gain_set: str = "tuned", nominal: ArmParameters | None = None):
    """The sampled-data block of an atlas controller with a gain set (Ts = 1 ms).

    Every law uses `flexctl.gain_sets.controller` (``"untuned"``: the registry's
    defaults); a shaped variant is the STA of that gain set.
    `nominal`: the controller's model (None: its factory's default, the paper's arm).

    Examples
    --------
    >>> from flexctl.robustness.runs import make_controller
    >>> make_controller("sta+zvd", "untuned").name
    'sta'
    >>> make_controller("lqr")
    Traceback (most recent call last):
    ...
    ValueError: controller must be one of sta, nfsmc, smc, pd, composite, sta+zvd, sta+ei, got 'lqr'
    """
    from ...laws.gain_sets import controller, gains

    if key not in CONTROLLERS:
        raise ValueError(f"controller must be one of {', '.join(CONTROLLERS)}, got {key!r}")
    if not isinstance(gain_set, str) or not gain_set:
        raise ValueError(f"gain_set must be a gain-set name, got {gain_set!r}")
    law = CONTROLLERS[key][1]
    model = {} if nominal is None else {"nominal": nominal}
    if law == "composite":              # tuned for vibration only: say which sets it has
        try:
            gains(law, gain_set)
        except ValueError as exc:
            raise ValueError(f"the composite SMC has no gain set {gain_set!r} yet (flexctl.gain_sets: {exc}); "
                             f"use gain_set 'untuned' (its factory defaults) or leave 'composite' out") from None
    return controller(law, gain_set, dt=_TS, **model)


def available(gain_set: str, keys: Sequence[str] | None = None) -> tuple[list[str], dict[str, str]]:
    """The controllers (of `keys`, default all) that have `gain_set`, and why each other one has not.

    Examples
    --------
    >>> from flexctl.robustness.runs import available
    >>> keys, missing = available("tuned")
    >>> "sta+zvd" in keys, sorted(missing)
    (True, ['composite'])
    """
    ok, missing = [], {}
    for k in (CONTROLLERS if keys is None else keys):
        try:
            make_controller(k, gain_set)
            ok.append(k)
        except ValueError as exc:
            missing[k] = str(exc)
    return ok, missing


@functools.lru_cache(maxsize=8)
def _shaper(kind: str):
    from ...analysis.shaping import modal_shaper

    return modal_shaper(kind, modes=(0, 1))


def _move_end(key: str) -> float:
    """End of the commanded move [s]: t_f, plus the shaper's length for a shaped variant."""
    kind = CONTROLLERS[key][2]
    return _MOVE["tf"] + (_shaper(kind).duration if kind else 0.0)


def min_t_end(key: str, precision_from: float = 6.0) -> float:
    """The shortest run [s] for `key`: precision window of 1 s and 2 s of the residual window."""
    return max(precision_from + 1.0, _move_end(key) + _RESIDUAL_WINDOW[0] + _MIN_RESIDUAL)


# ------------------------------------------------------------ points
def default_plants(levels: int = 5) -> Plants:
    """The atlas's grid: payload x EI of both links, `levels` each over `DEFAULT_BOX`, hubs and friction
    at factor 1 (the reference friction).

    Examples
    --------
    >>> from flexctl.robustness.runs import default_plants
    >>> len(default_plants(3).params)
    9
    """
    return DEFAULT_BOX.grid(levels, fields=["payload", "EI"])


def _plants(plants: Any, nominal: ArmParameters | None = None) -> Plants:
    if plants is None:
        return default_plants() if nominal is None else default_box(nominal).grid(5, fields=["payload", "EI"])
    if isinstance(plants, UncertaintyBox):
        return plants.corners()
    if isinstance(plants, Plants):
        params, coords = plants
    elif isinstance(plants, ArmParameters):
        params, coords = [plants], None
    else:
        params, coords = list(plants), None
    if not params or not all(isinstance(p, ArmParameters) for p in params):
        raise ValueError("plants must be an UncertaintyBox, Plants, or a non-empty sequence of ArmParameters")
    if coords is None:
        box = DEFAULT_BOX if nominal is None else default_box(nominal)
        coords = [box.coordinates(p) for p in params]
    return Plants(list(params), list(coords))


def _plant_id(p: ArmParameters) -> str:
    return hashlib.sha1(p.to_json().encode()).hexdigest()[:16]


def atlas_points(controllers: Sequence[str], gain_set: str, plants: Plants, sigmas: Sequence[float],
                 seeds: Sequence[int], sensors: str, t_end: float, precision_from: float,
                 nominal: ArmParameters | None = None) -> list[dict[str, Any]]:
    """Every run of an atlas as a point dict with its ``key``, in a stable order.

    With a `nominal` arm (the controllers' model), each point holds it as ``"nominal"``
    and its key ends ``|nominal=<hash>``; without, points and keys are those of before.
    """
    extra = {} if nominal is None else {"nominal": nominal.to_dict()}
    tail = "" if nominal is None else f"|nominal={_plant_id(nominal)}"
    pts = []
    for c in controllers:
        for s in sigmas:
            for seed in seeds:
                for i, (p, co) in enumerate(zip(*plants)):
                    pt = {"controller": c, "gain_set": gain_set, "sensors": sensors, "sigma": float(s),
                          "seed": int(seed), "t_end": float(t_end), "precision_from": float(precision_from),
                          "plant": i, "coords": dict(co), "params": p.to_dict(), **extra}
                    pt["key"] = (f"{c}|{gain_set}|{sensors}|sigma={float(s)!r}|seed={int(seed)}|t={float(t_end)!r}"
                                 f"|from={float(precision_from)!r}|plant={_plant_id(p)}{tail}")
                    pts.append(pt)
    return pts


def _group(point: dict[str, Any]) -> tuple:
    return (point["controller"], point["gain_set"], point["sensors"], point["t_end"], point["precision_from"],
            json.dumps(point.get("nominal"), sort_keys=True))


def _nominal(point: dict[str, Any]) -> ArmParameters | None:
    raw = point.get("nominal")
    return None if raw is None else ArmParameters.from_dict(raw)


# ------------------------------------------------------------ the runs
def who_failed(message: str, t: np.ndarray, tau: np.ndarray, tau_max: Any, t_diverged: float) -> str:
    """Who failed in a stopped run: ``"controller"``, ``"actuator"``, ``"model"`` ("" if it did not stop).

    The rule of the module docstring. `tau` (nt, 2) holds the torque
    samples (NaN after the stop), `tau_max` the per-joint limit.

    Examples
    --------
    >>> import numpy as np
    >>> from flexctl.robustness.runs import who_failed
    >>> t = np.arange(0, 2, 1e-3); tau = np.full((t.size, 2), 0.1)
    >>> msg = "FlexibleArm: B(q) is not positive definite at ..."
    >>> who_failed(msg, t, tau, (2.0, 0.8), 1.5)
    'model'
    >>> tau[1000:1500, 1] = -0.8
    >>> who_failed(msg, t, tau, (2.0, 0.8), 1.5)
    'actuator'
    >>> who_failed("controller's nominal model: FlexibleArm: ...", t, tau, (2.0, 0.8), 1.5)
    'controller'
    >>> who_failed("", t, tau, (2.0, 0.8), float("nan"))
    ''
    """
    if not message:
        return ""
    if message.startswith("controller's nominal model"):
        return "controller"
    window = (t >= t_diverged - _SATURATED_WINDOW - 1e-9) & (t <= t_diverged + 1e-9)
    last = np.asarray(tau, dtype=float)[window]
    if last.size and not np.all(np.isfinite(last[np.isfinite(last).any(axis=1)])):
        return "controller"
    last = last[np.isfinite(last).all(axis=1)]
    limit = np.broadcast_to(np.asarray(np.inf if tau_max is None else tau_max, dtype=float), (2,))
    if last.size and np.any(np.isfinite(limit)):
        at_limit = np.abs(last) >= limit * (1 - 1e-12)
        if np.max(np.mean(at_limit, axis=0)) > 0.5:
            return "actuator"
    return "model"


def _simulate(points: list[dict[str, Any]], threads: int | None, block: Any = None):
    from ...sim.loops import simulate_batch
    from ...signals.reference import disturbance
    from ...analysis.shaping import shaped_trajectory

    p0 = points[0]
    key = p0["controller"]
    nominal = _nominal(p0)
    model = {} if nominal is None else {"nominal": nominal}
    ctrl = make_controller(key, p0["gain_set"], nominal) if block is None else block
    T = np.arange(0.0, p0["t_end"], _TS)
    cache: dict[tuple, np.ndarray] = {}         # a chunk's plants share their (sigma, seed)
    for p in points:
        k = (p["sigma"], p["seed"])
        if k not in cache:
            cache[k] = disturbance(T, p["sigma"], seed=p["seed"], Tw=_TS, scaling="acceleration", **model)
    D = np.stack([cache[(p["sigma"], p["seed"])] for p in points])
    arms = [ArmParameters.from_dict(p["params"]) for p in points]
    kind = CONTROLLERS[key][2]
    sensors = SENSORS[p0["sensors"]]
    sensed = {} if sensors is None else {"sensors": sensors, "noise_seed": [noise_seed(p["seed"]) for p in points]}
    if kind is None:
        return simulate_batch(ctrl, T, D, arm=arms, threads=threads, **_MOVE, **sensed)
    ref = shaped_trajectory(T, _shaper(kind), _MOVE["theta0"], _MOVE["thetaF"], _MOVE["tf"])
    return simulate_batch(ctrl, T, D, arm=arms, threads=threads, reference=ref, **sensed)


def noise_seed(seed: int) -> int:
    """The measurement-noise seed of a run with disturbance seed `seed`.

    Derived from the seed (``numpy.random.SeedSequence([seed, 1])``) rather than equal to it: with
    the same seed, the noise and the disturbance would start from the same normal draws.

    Examples
    --------
    >>> from flexctl.robustness.runs import noise_seed
    >>> noise_seed(0) == noise_seed(0) != noise_seed(1)
    True
    """
    return int(np.random.SeedSequence([int(seed), 1]).generate_state(1)[0])


def _finite(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


def _metrics(b, i: int, point: dict[str, Any]) -> dict[str, Any]:
    from ...sim.metrics import residual_tip_vibration, saturation_fraction

    t, tau = b.t, b.tau[i]
    lim = np.broadcast_to(np.asarray(b.tau_max, dtype=float), (2,))
    ok = np.isfinite(tau).all(axis=1)
    peak = float(np.max(np.abs(tau[ok]))) if ok.any() else math.nan
    sat = max(saturation_fraction(tau[ok, j], lim[j]) for j in range(2)) if ok.any() else math.nan
    row: dict[str, Any] = {"diverged": bool(b.diverged[i]), "stop": b.message[i] or "",
                           "peak_torque": _finite(peak), "saturation": _finite(sat)}
    row["who_failed"] = who_failed(row["stop"], t, tau, lim, float(b.t_diverged[i]))
    row["t_diverged"] = _finite(float(b.t_diverged[i]))
    if row["diverged"]:
        row.update(precision=None, residual_tip=None, peak_tip=None, meets_targets=False)
        return row
    after = t >= point["precision_from"] - 1e-9
    t_move = _move_end(point["controller"])
    end = min(_RESIDUAL_WINDOW[1], t[-1] - t_move)
    res = residual_tip_vibration(t, b.tip_deflection[i], t_move, window=(_RESIDUAL_WINDOW[0], end))
    prec = float(np.max(np.abs(b.theta[i][after] - _MOVE["thetaF"])))
    row.update(precision=prec, residual_tip=max(res), peak_tip=float(np.max(np.abs(b.tip_deflection[i]))))
    row["meets_targets"] = bool(prec <= TARGETS["precision"] and max(res) <= TARGETS["residual_tip"])
    return row


def run_chunk(points: list[dict[str, Any]], threads: int | None = 1, block: Any = None) -> list[dict[str, Any]]:
    """Rows of a chunk of atlas points that share a controller, gain set, sensors and horizon.

    One engine batch (`flexctl.loops.simulate_batch`, per-run true plants and
    disturbances); each run is independent in the engine, so a row does not
    depend on its chunk. The trajectories are dropped once the metrics are
    computed. `threads`: engine threads (1 inside a pool's worker). `block`:
    the controller block to run instead of the points' gain set (the robust
    tuner's candidates, `flexctl.tune_robust`), with the points' shaper.
    """
    b = _simulate(points, threads, block)
    rows = []
    for i, p in enumerate(points):
        row = {"controller": p["controller"], "label": CONTROLLERS[p["controller"]][0], "gain_set": p["gain_set"],
               "plant": p["plant"], **p["coords"], "sigma": p["sigma"], "seed": p["seed"], "sensors": p["sensors"],
               "t_end": p["t_end"], "key": p["key"]}
        row.update(_metrics(b, i, p))
        rows.append(row)
    return rows


# ------------------------------------------------------------ the atlas
def _check_list(name: str, values: Any, ok: Callable[[Any], bool], rule: str) -> tuple:
    if isinstance(values, (str, bytes)) or not hasattr(values, "__iter__"):
        values = (values,)
    values = tuple(values)
    if not values or not all(ok(v) for v in values):
        raise ValueError(f"{name} must hold {rule}, got {values!r}")
    if len(set(values)) != len(values):
        raise ValueError(f"{name} must not repeat, got {values!r}")
    return values


def _real(v: Any) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, (bool, np.bool_)) \
        and math.isfinite(v)


def check_atlas(controllers: Any, gain_set: str, sigmas: Any, seeds: Any, sensors: str | None, t_end: float,
                precision_from: float = 6.0) -> tuple[tuple, tuple, tuple, str]:
    """Refuse a bad atlas before any run (`ValueError` naming the input); the normalised axes.

    Builds each controller once, so a missing gain set is refused here.

    Examples
    --------
    >>> from flexctl.robustness.runs import check_atlas
    >>> check_atlas("all", "untuned", 0, 2, None, 10.0)[0][:2]
    ('sta', 'nfsmc')
    >>> check_atlas(["sta"], "tuned", (0, -1), 1, None, 10.0)
    Traceback (most recent call last):
    ...
    ValueError: sigmas must hold finite numbers >= 0, got (0, -1)
    """
    controllers = tuple(CONTROLLERS) if controllers == "all" else _check_list(
        "controllers", controllers, lambda c: c in CONTROLLERS, f"names from {', '.join(CONTROLLERS)}")
    sigmas = _check_list("sigmas", sigmas, lambda s: _real(s) and s >= 0, "finite numbers >= 0")
    if isinstance(seeds, (int, np.integer)) and not isinstance(seeds, bool):
        if seeds < 1:
            raise ValueError(f"seeds must be a count >= 1 or a sequence of ints >= 0, got {seeds!r}")
        seeds = tuple(range(int(seeds)))
    seeds = _check_list("seeds", seeds, lambda s: isinstance(s, (int, np.integer)) and not isinstance(s, bool)
                        and s >= 0, "ints >= 0")
    label = "ideal" if sensors is None else sensors
    if label not in SENSORS:
        raise ValueError(f"sensors must be one of {', '.join(SENSORS)} (or None), got {sensors!r}")
    if not (_real(precision_from) and precision_from > _MOVE["tf"]):
        raise ValueError(f"precision_from must be a number > t_f = {_MOVE['tf']:g} s, got {precision_from!r}")
    if not _real(t_end):
        raise ValueError(f"t_end must be a finite number [s], got {t_end!r}")
    for c in controllers:
        lo = min_t_end(c, precision_from)
        if not t_end >= lo:
            raise ValueError(f"t_end must be >= {lo:.3g} s for {c!r} (precision over t >= {precision_from:g} s "
                             f"and 2 s of residual window after its move), got {t_end!r}")
        make_controller(c, gain_set)
    from ..cases import MAX_T_END

    if t_end > MAX_T_END:
        raise ValueError(f"t_end must be <= {MAX_T_END:g} s, got {t_end!r}")
    return controllers, tuple(float(s) for s in sigmas), tuple(int(s) for s in seeds), label


@renamed_keywords(max_workers="workers")
def atlas(controllers: Sequence[str] | str = "all", gain_set: str = "tuned", plants: Any = None,
          sigmas: Sequence[float] = (0.0,), seeds: int | Sequence[int] = 1, sensors: str | None = None,
          t_end: float = 10.0, out: str | os.PathLike | None = None, executor: Executor | None = None,
          progress: bool = True, workers: int | None = None, chunk_size: int | None = None,
          precision_from: float = 6.0, nominal: ArmParameters | None = None) -> AtlasResult:
    """Run the robustness atlas: controllers x plants x sigma x seeds, one row per run; resumable.

    Parameters
    ----------
    controllers : sequence of str or "all"
        Keys of `CONTROLLERS`.
    gain_set : str
        Gain set of every controller (``"untuned"``, ``"tuned"``, ...),
        passed through to `flexctl.gain_sets`.
    plants : UncertaintyBox, Plants or sequence of ArmParameters, optional
        The true plants: a box means its corners; default `default_plants`
        (payload x EI of both links, 5 x 5). Coordinates of bare
        ArmParameters are read in `DEFAULT_BOX`.
    sigmas : sequence of float
        Disturbance levels [rad/s^2] (acceleration scaling).
    seeds : int or sequence of int
        A count (seeds 0..n-1) or the seeds.
    sensors : {None, "ideal", "encoder", "noisy"}
        What the controller measures (`SENSORS`; None = ``"ideal"``). The
        measurement noise of a run is seeded by `noise_seed` of its seed.
    t_end : float
        Simulated time per run [s].
    out : path, optional
        JSON-lines file of the rows (one fsync'ed line per run); points found
        in it are not rerun. Default: a temporary file.
    executor : concurrent.futures.Executor, optional
        Where chunks run (a process pool, ``dask.distributed.Client(...).
        get_executor()``); each chunk's engine uses one thread. Default: with
        `workers`, a local process pool; without, the chunks run here one
        after the other, each on all the engine's threads.
    progress : bool
        Progress bar on standard error.
    workers : int, optional
        Processes of the local pool (``max_workers=``, its old name, is a
        deprecated alias).
    chunk_size : int, optional
        Runs per engine batch (default: 4 tasks per worker, at most 32).
    precision_from : float
        Start of the precision window [s].
    nominal : ArmParameters, optional
        The controllers' model, of any number of links (None: the paper's
        arm, and the keys of before). Default plants are then
        ``default_box(nominal)``'s payload x EI grid.

    Returns
    -------
    AtlasResult
        Rows in point order (controller, sigma, seed, plant); identical
        whatever the executor, the chunking or an interruption.

    Examples
    --------
    >>> from flexctl import ArmParameters
    >>> from flexctl.robustness import atlas
    >>> res = atlas(["pd"], "tuned", plants=[ArmParameters()], t_end=9.0, progress=False)
    >>> r = res.rows[0]
    >>> r["diverged"], r["precision"] < 1e-3, r["payload"], r["friction"]
    (False, True, 1.0, 0.0)
    """
    import tempfile

    from ..sweep import stream_rows

    controllers, sigmas, seeds, label = check_atlas(controllers, gain_set, sigmas, seeds, sensors, t_end,
                                                    precision_from)
    if nominal is not None and not isinstance(nominal, ArmParameters):
        raise ValueError(f"nominal must be ArmParameters or None, got {type(nominal).__name__}")
    plants = _plants(plants, nominal)
    if nominal is not None and any(p.n_links != nominal.n_links for p in plants.params):
        raise ValueError(f"plants must have the nominal arm's {nominal.n_links} links")
    if executor is not None and not isinstance(executor, Executor):
        raise ValueError(f"executor must be a concurrent.futures.Executor, got {type(executor).__name__}")
    if out is None:
        out = Path(tempfile.mkdtemp(prefix="flexctl-atlas-")) / "runs.jsonl"
    points = atlas_points(controllers, gain_set, plants, sigmas, seeds, label, t_end, precision_from, nominal)
    inline = executor is None and workers is None
    run = functools.partial(run_chunk, threads=None if inline else 1)
    done, ran = stream_rows(points, run, out, executor=executor, workers=workers, progress=progress,
                            chunk_size=chunk_size, group=_group, label="atlas", inline=inline,
                            note=lambda r: f"{r['controller']} plant {r['plant']}: "
                                           f"{r['who_failed'] + ' failed' if r['diverged'] else 'ok'}")
    rows = []
    for p in points:                   # plant index and coordinates are those of this call
        r = dict(done[p["key"]])
        r.update(plant=p["plant"], **p["coords"])
        rows.append(r)
    return AtlasResult(rows, Path(out), ran=ran, skipped=len(points) - ran, axes=tuple(plants.coords[0]))
