"""The uncertainty box and the robustness atlas."""

import math

import numpy as np
import pytest

from flexctl import ArmParameters
from flexctl.robustness import DEFAULT_BOX, REFERENCE_FRICTION, Axis, UncertaintyBox


# ------------------------------------------------------------------ the box
def test_default_box_is_the_issue_box():
    nominal = ArmParameters()
    bounds = {a.name: (a.low, a.high, a.fields) for a in DEFAULT_BOX.axes}
    assert bounds == {"payload": (0.5, 1.5, ("mp",)), "EI0": (0.8, 1.2, ("EI1",)), "EI1": (0.8, 1.2, ("EI2",)),
                      "hubs": (0.8, 1.2, ("Jh1", "Jh2")),
                      "friction": (0.5, 1.5, ("viscous1", "viscous2", "coulomb1", "coulomb2"))}
    assert DEFAULT_BOX.nominal == nominal
    lo = DEFAULT_BOX.plant({a.name: a.low for a in DEFAULT_BOX.axes})
    assert lo.mp == pytest.approx(0.05) and lo.EI1 == lo.EI2 == pytest.approx(0.8)
    assert lo.Jh1 == lo.Jh2 == pytest.approx(0.08)
    assert lo.coulomb1 == pytest.approx(0.02) and lo.viscous2 == pytest.approx(0.005)
    # the reference Coulomb friction is 2 % of each joint's torque limit (2.0, 0.8) N m
    assert (REFERENCE_FRICTION["coulomb1"] / 2.0, REFERENCE_FRICTION["coulomb2"] / 0.8) == pytest.approx((0.02, 0.02))


def test_sobol_is_reproducible_and_inside_the_box():
    a, ca = DEFAULT_BOX.sobol(16, seed=3)
    b, cb = DEFAULT_BOX.sobol(16, seed=3)
    c, _ = DEFAULT_BOX.sobol(16, seed=4)
    assert a == b and ca == cb and a != c
    x = np.array([[co[n] for n in DEFAULT_BOX.names] for co in ca])
    lo = np.array([ax.low for ax in DEFAULT_BOX.axes])
    hi = np.array([ax.high for ax in DEFAULT_BOX.axes])
    assert np.all(x >= lo) and np.all(x <= hi)
    # a scrambled Sobol sample of 16 points has one point in each half of every axis, 8 and 8
    assert all(np.sum(col < mid) == 8 for col, mid in zip(x.T, (lo + hi) / 2))
    # the plant is the coordinates applied to the nominal arm
    for p, co in zip(a, ca):
        assert p.mp == pytest.approx(0.1 * co["payload"]) and p.EI2 == pytest.approx(co["EI1"])
        assert p.coulomb2 == pytest.approx(0.016 * co["friction"]) and p.Jh2 == pytest.approx(0.1 * co["hubs"])
    assert DEFAULT_BOX.sobol(5)[1] == DEFAULT_BOX.sobol(8)[1][:5]


def test_corners_count_and_values():
    params, coords = DEFAULT_BOX.corners()
    assert len(params) == 32 and len({p for p in params}) == 32
    assert all(co[n] in (ax.low, ax.high) for co in coords for n, ax in zip(DEFAULT_BOX.names, DEFAULT_BOX.axes))
    params, coords = DEFAULT_BOX.corners(["payload", "EI"])           # a group moves both links' EI
    assert [(c["payload"], c["EI0"], c["EI1"]) for c in coords] == [(0.5, 0.8, 0.8), (0.5, 1.2, 1.2),
                                                                     (1.5, 0.8, 0.8), (1.5, 1.2, 1.2)]
    assert all(c["hubs"] == 1.0 and c["friction"] == 1.0 for c in coords)      # the others nominal
    assert params[3] == ArmParameters(mp=0.15000000000000002, EI1=1.2, EI2=1.2, **REFERENCE_FRICTION)


def test_grid_and_centre():
    params, coords = DEFAULT_BOX.grid(3, fields=["payload", "EI"])
    assert len(params) == 9 and sorted({c["EI0"] for c in coords}) == pytest.approx([0.8, 1.0, 1.2])
    params, coords = DEFAULT_BOX.centre()
    assert len(params) == 1 and params[0].mp == pytest.approx(0.1) and params[0].coulomb1 == pytest.approx(0.04)
    with pytest.raises(ValueError, match=r"axis 'payload': coordinate must lie in \[0.5, 1.5\], got 2.0"):
        DEFAULT_BOX.grid({"payload": (1.0, 2.0)})


def test_relative_and_absolute_bounds():
    rel = UncertaintyBox([Axis("payload", "mp", 0.5, 2.0)], nominal=ArmParameters(mp=0.2))
    ab = UncertaintyBox([Axis("payload", "mp", 0.05, 0.3, relative=False)], nominal=ArmParameters(mp=0.2))
    assert [p.mp for p in rel.corners()[0]] == pytest.approx([0.1, 0.4])
    assert [p.mp for p in ab.corners()[0]] == pytest.approx([0.05, 0.3])
    assert rel.plant({}).mp == ab.plant({}).mp == 0.2                       # nominal coordinate: 1, or the value
    assert UncertaintyBox({"EI2": (0.9, 1.1)}).corners()[0][1].EI2 == pytest.approx(1.1)


@pytest.mark.parametrize("make,match", [
    (lambda: UncertaintyBox({"EI3": (0.8, 1.2)}), "unknown ArmParameters field 'EI3'"),
    (lambda: UncertaintyBox({"mp": (1.5, 0.5)}), r"Axis 'mp': low must be <= high, got low = 1.5, high = 0.5"),
    (lambda: UncertaintyBox({"EI1": (-0.1, 1.2)}), "factor of the positive field EI1 must be > 0"),
    (lambda: UncertaintyBox({"mp": (-0.5, 1.5)}), "factor of mp must be >= 0"),
    (lambda: UncertaintyBox({"mp": (0.5, math.nan)}), "high must be a finite number"),
    (lambda: UncertaintyBox([Axis("x", "EI1", -1.0, 1.0, relative=False)]), r"ArmParameters.EI1 must be > 0"),
    (lambda: UncertaintyBox([Axis("a", "mp", 0.5, 1.5), Axis("b", "mp", 0.5, 1.5)]), "field mp is on two axes"),
    (lambda: UncertaintyBox({"zeta1": (0.5, 200.0)}), "zeta1 must be < 1"),
    (lambda: Axis("sigma", "mp", 0.5, 1.5), "Axis name must be an identifier other than a table column"),
    (lambda: DEFAULT_BOX.sobol(0), "sobol: n must be an int >= 1, got 0"),
    (lambda: DEFAULT_BOX.corners(["mass"]), "unknown axis 'mass'"),
])
def test_box_validation(make, match):
    with pytest.raises(ValueError, match=match):
        make()
