"""ArmParameters: defaults, validation, round trips."""

import json
import math

import numpy as np
import pytest

from flexctl import ArmParameters


def test_defaults_are_de_luca_siciliano():
    p = ArmParameters()
    assert (p.l1, p.l2, p.rho1, p.rho2, p.EI1, p.EI2) == (0.5, 0.5, 0.2, 0.2, 1.0, 1.0)
    assert (p.Jh1, p.Jh2, p.mh2, p.mp, p.Jp) == (0.1, 0.1, 1.0, 0.1, 5e-4)
    assert p.n_modes == 2
    assert math.isclose(p.m1, 0.1) and math.isclose(p.m2, 0.1)
    assert p.viscous1 == p.coulomb1 == 0.0


def test_frozen_and_hashable():
    p = ArmParameters()
    with pytest.raises(AttributeError):
        p.l1 = 1.0
    assert hash(p) == hash(ArmParameters())


@pytest.mark.parametrize("field", ["l1", "l2", "rho1", "rho2", "EI1", "EI2", "coulomb_velocity"])
@pytest.mark.parametrize("value", [0.0, -1.0])
def test_non_positive_rejected(field, value):
    with pytest.raises(ValueError, match=rf"ArmParameters\.{field} must be > 0, got {value}"):
        ArmParameters(**{field: value})


@pytest.mark.parametrize("field", ["Jh1", "Jh2", "mh2", "mp", "Jp", "zeta1", "viscous2", "coulomb1"])
def test_negative_mass_inertia_friction_rejected(field):
    with pytest.raises(ValueError, match=rf"ArmParameters\.{field} must be >= 0, got -0.5"):
        ArmParameters(**{field: -0.5})


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf")])
@pytest.mark.parametrize("field", ["l1", "EI2", "mp", "zeta1"])
def test_nan_inf_rejected(field, bad):
    with pytest.raises(ValueError, match=rf"ArmParameters\.{field} must be finite"):
        ArmParameters(**{field: bad})


@pytest.mark.parametrize("bad", ["0.5", None, [0.5], True, 1 + 2j])
def test_wrong_type_rejected(bad):
    with pytest.raises(ValueError, match=r"ArmParameters\.l1 must be a real number"):
        ArmParameters(l1=bad)


@pytest.mark.parametrize("n", [0, 5, -1, 2.0, "2", True])
def test_mode_count_range(n):
    with pytest.raises(ValueError, match=r"ArmParameters\.n_modes must be an int from 1 to 4"):
        ArmParameters(n_modes=n)


def test_numpy_scalars_accepted():
    p = ArmParameters(l1=np.float64(0.4), n_modes=np.int64(3))
    assert p.l1 == 0.4 and type(p.l1) is float
    assert p.n_modes == 3 and type(p.n_modes) is int


def test_zeta_must_be_underdamped():
    with pytest.raises(ValueError, match=r"ArmParameters\.zeta2 must be < 1"):
        ArmParameters(zeta2=1.0)


def test_dict_and_json_round_trip():
    p = ArmParameters(mp=0.25, EI2=0.8, n_modes=3, coulomb1=0.01)
    assert ArmParameters.from_dict(p.to_dict()) == p
    assert ArmParameters.from_json(p.to_json()) == p
    assert json.loads(p.to_json())["mp"] == 0.25


def test_unknown_keys_and_bad_json():
    with pytest.raises(ValueError, match=r"no field\(s\) \['mass'\]"):
        ArmParameters.from_dict({"mass": 1.0})
    with pytest.raises(ValueError, match="invalid JSON"):
        ArmParameters.from_json("{not json")
    with pytest.raises(ValueError, match="expects a dict"):
        ArmParameters.from_dict([1, 2])
    with pytest.raises(ValueError, match="no field"):
        ArmParameters().replace(payload=1.0)


def test_replace_validates():
    with pytest.raises(ValueError, match=r"ArmParameters\.mp must be >= 0"):
        ArmParameters().replace(mp=-1.0)
