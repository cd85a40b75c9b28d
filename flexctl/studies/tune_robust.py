"""The robust tuning objective: the breaking sigma at the worst plant of an uncertainty box.

``flexctl tune --objective robust`` (`flexctl.tune.tune` with
``objective="robust"``) evaluates a gain set under this protocol; the search
(seeded Sobol, refinement, resumable JSON lines, process pool) is the one of
`flexctl.tune`. The controller always keeps its nominal model; only the
true plant changes.

The protocol (`RobustProtocol`, built by `robust_protocol`):

- **plants**: a sample of the box (`flexctl.robustness.DEFAULT_BOX` unless
  given): its nominal coordinates (every factor 1, so the reference joint
  friction the controllers do not model), ``sobol`` scrambled Sobol points
  and the ``2^3`` corners of payload x EI0 x EI1 (hubs and friction at
  factor 1 there);
- **constraints at sigma = 0 on every sampled plant**, eq. 41 move, 10 s at
  1 kHz, the default torque limit: no divergence; precision ``max |theta -
  theta_F|`` over t >= 6 s <= 1e-3 rad; no sample at the torque limit; for
  the vibration controllers (``composite``, and ``sta`` on the EI-shaped
  reference of ``modal_shaper("EI", modes=(0, 1))``) the residual tip
  vibration (max |w| from 1 s after the end of the commanded move to the end
  of the run) <= 3 mm;
- **objective**: the breaking sigma (the first level of the ratio-1.5 axis
  at which at least half of ``seeds`` seeds diverge, `flexctl.stats.bisect_first`)
  at the worst of the four payload x EI corners (EI of both links moved
  together, hubs and friction at factor 1): a level counts as broken as
  soon as one corner breaks there.

Infeasible candidates are ranked by the fraction of plants on which the
constraints hold, so that the search moves towards the feasible region.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Sequence


from ..model.params import ArmParameters

__all__ = ["RobustProtocol", "RobustVerdict", "robust_protocol", "check_plants", "worst_corner_count",
           "VIBRATION_CONTROLLERS", "PRECISION_FROM", "RESIDUAL_LIMIT"]

#: Precision is measured over t >= this time [s] (the move ends at tf = 3 s).
PRECISION_FROM = 6.0
#: Residual tip vibration limit of the vibration controllers [m].
RESIDUAL_LIMIT = 3e-3
#: Controllers whose residual tip vibration is constrained, and the shaper their run uses (None: unshaped).
VIBRATION_CONTROLLERS: dict[str, str | None] = {"composite": None, "sta": "EI"}


@dataclass(frozen=True)
class RobustProtocol:
    """The plants and limits of the robust objective (see the module docstring).

    Parameters
    ----------
    plants : tuple of ArmParameters
        Where the sigma = 0 constraints must hold.
    corners : tuple of ArmParameters
        Where the breaking sigma is taken (its worst).
    labels : tuple of str
        One label per plant of `plants` (for messages).
    seeds : int
        Seeds per sigma level.
    t_end : float
        Run length [s].
    precision_limit : float
        [rad].
    box : str
        A description of the box, for the provenance.
    """

    plants: tuple
    corners: tuple
    labels: tuple
    seeds: int = 5
    t_end: float = 10.0
    precision_limit: float = 1e-3
    box: str = ""

    def __post_init__(self) -> None:
        for name in ("plants", "corners"):
            values = getattr(self, name)
            if not values or not all(isinstance(p, ArmParameters) for p in values):
                raise ValueError(f"RobustProtocol.{name} must be a non-empty sequence of ArmParameters")
        if len(self.labels) != len(self.plants):
            raise ValueError(f"RobustProtocol.labels must have one label per plant ({len(self.plants)}), "
                             f"got {len(self.labels)}")
        if isinstance(self.seeds, bool) or not isinstance(self.seeds, int) or self.seeds < 1:
            raise ValueError(f"RobustProtocol.seeds must be an int >= 1, got {self.seeds!r}")
        if not (isinstance(self.t_end, (int, float)) and math.isfinite(self.t_end) and self.t_end > PRECISION_FROM):
            raise ValueError(f"RobustProtocol.t_end must be > {PRECISION_FROM:g} s (precision is taken over "
                             f"t >= {PRECISION_FROM:g} s), got {self.t_end!r}")

    def describe(self) -> str:
        """One line for the provenance."""
        return (f"{len(self.plants)} plants of {self.box or 'a box'} at sigma = 0 (no divergence, precision over "
                f"t >= {PRECISION_FROM:g} s <= {self.precision_limit:g} rad, no torque-limit sample, residual tip "
                f"<= {RESIDUAL_LIMIT * 1e3:g} mm for {', '.join(VIBRATION_CONTROLLERS)}); breaking sigma at the "
                f"worst of {len(self.corners)} payload x EI corners, {self.seeds} seeds")


def robust_protocol(box: Any = None, sobol: int = 16, seed: int = 0, seeds: int = 5,
                    t_end: float = 10.0) -> RobustProtocol:
    """The protocol on `box` (default: `flexctl.robustness.DEFAULT_BOX`'s axes around the tuning's
    nominal arm, `flexctl.paper.PAPER_ARM`, as `flexctl.tune.make_tuned_controller` uses).

    Parameters
    ----------
    box : flexctl.robustness.UncertaintyBox, optional
        A box with the axes ``payload``, ``EI0``, ``EI1`` and the group ``EI``
        (both links), as `DEFAULT_BOX` has.
    sobol, seed : int
        Sobol points of the whole box and their scrambling seed.
    seeds : int
        Seeds per sigma level at each corner.
    t_end : float
        Run length [s] (> 6).

    Examples
    --------
    >>> from flexctl.tune_robust import robust_protocol
    >>> p = robust_protocol(sobol=16)
    >>> len(p.plants), len(p.corners)
    (25, 4)
    """
    from .paper import PAPER_ARM
    from .robustness.box import default_box

    box = default_box(PAPER_ARM) if box is None else box
    if isinstance(sobol, bool) or not isinstance(sobol, int) or sobol < 0:
        raise ValueError(f"sobol: must be an int >= 0, got {sobol!r}")
    centre = box.plant({})
    sample = box.sobol(sobol, seed=seed).params if sobol else []
    corners3, coords3 = box.corners(["payload", "EI0", "EI1"])
    plants = [centre] + list(sample) + list(corners3)
    labels = (["every factor 1"] + [f"sobol {i}" for i in range(len(sample))]
              + [", ".join(f"{k} x{c[k]:g}" for k in ("payload", "EI0", "EI1")) for c in coords3])
    corners = box.corners(["payload", "EI"]).params
    return RobustProtocol(tuple(plants), tuple(corners), tuple(labels), seeds, t_end, box=repr(box))


@dataclass
class RobustVerdict:
    """What `check_plants` found: feasible, the fraction of plants that pass, the worst values, why not."""

    feasible: bool
    passed: float
    precision: float
    saturation: float
    residual: float
    runs: int
    why: str = ""
    per_plant: list = field(default_factory=list, repr=False)


def _rows(key: str, block: Any, protocol: RobustProtocol, plants: Sequence[ArmParameters], sigma: float,
          seeds: Sequence[int], threads: int | None) -> list[dict[str, Any]]:
    """Atlas rows (`flexctl.robustness.runs.run_chunk`) of `block` on `plants` x `seeds` at `sigma`."""
    from .robustness import DEFAULT_BOX, Plants
    from .robustness.runs import atlas_points, run_chunk

    box = Plants(list(plants), [DEFAULT_BOX.coordinates(p) for p in plants])
    points = atlas_points([key], "candidate", box, [sigma], seeds, "ideal", protocol.t_end, PRECISION_FROM)
    return run_chunk(points, threads, block)


def _violation(row: dict[str, Any], protocol: RobustProtocol, residual: bool) -> str:
    """The first constraint a sigma = 0 row violates ('' if none)."""
    if row["diverged"]:
        return f"diverged at {row['t_diverged']:.2f} s ({row['who_failed']} failed: {row['stop']})"
    if not row["precision"] <= protocol.precision_limit:
        return f"precision {row['precision']:.3g} rad > {protocol.precision_limit:g}"
    if row["saturation"]:
        return f"torque at the limit on {row['saturation']:.1%} of samples"
    if residual and not row["residual_tip"] <= RESIDUAL_LIMIT:
        return f"residual tip {row['residual_tip'] * 1e3:.3g} mm > {RESIDUAL_LIMIT * 1e3:g}"
    return ""


def check_plants(controller: str, block: Any, protocol: RobustProtocol, threads: int | None = 1) -> RobustVerdict:
    """The sigma = 0 constraints of `protocol` for `block` on every sampled plant.

    Parameters
    ----------
    controller : str
        Registry key (decides whether the residual tip is constrained, and for
        ``"sta"`` the shaped run).
    block : control.NonlinearIOSystem
        The controller block (nominal model).
    protocol : RobustProtocol
    threads : int, optional
        Engine threads.

    Examples
    --------
    >>> from flexctl.paper import PAPER_ARM
    >>> from flexctl.tune import make_tuned_controller
    >>> from flexctl.tune_robust import RobustProtocol, check_plants
    >>> p = RobustProtocol((PAPER_ARM,), (PAPER_ARM,), ("nominal",), t_end=7.0)
    >>> v = check_plants("pd", make_tuned_controller("pd", {"lam": 20.0, "K": 50.0}), p)
    >>> v.feasible, v.passed
    (True, 1.0)
    """
    plants = list(protocol.plants)
    vibration = controller in VIBRATION_CONTROLLERS
    shaper = VIBRATION_CONTROLLERS.get(controller)
    unshaped = vibration and shaper is None           # its residual is constrained on the move itself
    rows = _rows(controller, block, protocol, plants, 0.0, [0], threads)
    whys = [_violation(r, protocol, residual=unshaped) for r in rows]
    residual = ([math.inf if r["residual_tip"] is None else r["residual_tip"] for r in rows]
                if unshaped else [math.nan] * len(rows))
    runs = len(plants)
    if shaper is not None:
        shaped = _rows(f"{controller}+{shaper.lower()}", block, protocol, plants, 0.0, [0], threads)
        runs += len(plants)
        for i, rs in enumerate(shaped):
            residual[i] = rs["residual_tip"] if rs["residual_tip"] is not None else math.inf
            w = _violation(rs, protocol, residual=True)
            if not whys[i] and w:
                whys[i] = f"with the {shaper} shaper: {w}"
    bad = [i for i, w in enumerate(whys) if w]
    why = f"{whys[bad[0]]} on plant {protocol.labels[bad[0]]} ({len(bad)} of {len(rows)} plants fail)" if bad else ""
    prec = [math.inf if r["precision"] is None else r["precision"] for r in rows]
    sat = [r["saturation"] for r in rows if r["saturation"] is not None]
    fin = [v for v in residual if not math.isnan(v)]
    per_plant = [dict(precision=p, residual=v, why=w) for p, v, w in zip(prec, residual, whys)]
    return RobustVerdict(not bad, round(1.0 - len(bad) / len(rows), 6), max(prec), max(sat, default=math.nan),
                         max(fin) if fin else math.nan, runs, why, per_plant)


def worst_corner_count(controller: str, block: Any, protocol: RobustProtocol, sigma: float,
                       threads: int | None = 1) -> int:
    """The largest number of diverging seeds (of ``protocol.seeds``) over the corners at `sigma` [rad/s^2].

    Examples
    --------
    >>> from flexctl.paper import PAPER_ARM
    >>> from flexctl.tune import make_tuned_controller
    >>> from flexctl.tune_robust import RobustProtocol, worst_corner_count
    >>> p = RobustProtocol((PAPER_ARM,), (PAPER_ARM,), ("nominal",), seeds=2, t_end=7.0)
    >>> worst_corner_count("pd", make_tuned_controller("pd", {"lam": 20.0, "K": 50.0}), p, 0.0)
    0
    """
    corners = list(protocol.corners)
    rows = _rows(controller, block, protocol, corners, float(sigma), list(range(protocol.seeds)), threads)
    per_corner: dict[int, int] = {}
    for r in rows:
        per_corner[r["plant"]] = per_corner.get(r["plant"], 0) + int(r["diverged"])
    return max(per_corner.values())
