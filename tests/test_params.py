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


# -- the chain of links ---------------------------------------------------------
from flexctl.params import LinkParameters  # noqa: E402


def test_paper_names_are_views_of_the_links():
    p = ArmParameters(EI1=2.0, l2=0.4, mh2=0.5, Jh1=0.2, viscous2=0.01)
    assert p.links[0].EI == p.EI1 == 2.0
    assert p.links[1].length == p.l2 == 0.4
    assert p.links[1].hub_mass == p.mh2 == 0.5
    assert p.links[0].hub_inertia == p.Jh1 == 0.2
    assert p.links[1].viscous == p.viscous2 == 0.01
    assert p.m2 == pytest.approx(0.2 * 0.4)
    assert p.n_links == 2 and p.modes_per_link == (2, 2) and p.n_delta == 4


def test_two_link_field_names_are_the_papers():
    assert ArmParameters().field_names() == [
        "l1", "l2", "rho1", "rho2", "EI1", "EI2", "zeta1", "zeta2", "Jh1", "Jh2", "mh2", "mp", "Jp",
        "viscous1", "viscous2", "coulomb1", "coulomb2", "coulomb_velocity"]


def test_three_links_from_paper_names_and_from_links():
    p = ArmParameters(EI3=2.0)                  # the highest index sets the number of links
    assert p.n_links == 3 and p.EI3 == 2.0 and p.model == "exact"
    q = ArmParameters(links=[LinkParameters(hub_mass=0.0), LinkParameters(), LinkParameters(EI=2.0)])
    assert p == q
    assert ArmParameters.uniform(3).l3 == 0.5
    assert ArmParameters(n_links=3).field_names()[:3] == ["l1", "l2", "l3"]
    assert "mh3" in p.field_names() and "mh1" not in p.field_names()


def test_per_link_mode_counts():
    p = ArmParameters(n_modes=(2, 3))
    assert p.n_modes == (2, 3) and p.modes_per_link == (2, 3) and p.n_delta == 5
    assert ArmParameters(n_modes=3).n_modes == 3
    with pytest.raises(ValueError, match=r"n_modes must give one count per link \(2\), got \[1, 2, 3\]"):
        ArmParameters(n_modes=(1, 2, 3))
    with pytest.raises(ValueError, match=r"n_modes\[1\] must be an int from 1 to 4, got 5"):
        ArmParameters(n_modes=(2, 5))


@pytest.mark.parametrize("kw", [dict(), dict(n_links=3, n_modes=(1, 2, 3)), dict(model="exact", EI2=0.9),
                                dict(links=[LinkParameters(hub_mass=0.3), LinkParameters()])])
def test_chain_json_round_trip(kw):
    p = ArmParameters(**kw)
    assert ArmParameters.from_json(p.to_json()) == p
    assert ArmParameters.from_dict(p.to_dict()) == p


def test_old_json_without_model_still_loads_as_the_paper_model():
    old = {"l1": 0.5, "l2": 0.5, "rho1": 0.2, "rho2": 0.2, "EI1": 1.0, "EI2": 1.0, "zeta1": 0.01, "zeta2": 0.01,
           "Jh1": 0.1, "Jh2": 0.1, "mh2": 1.0, "mp": 0.1, "Jp": 5e-4, "n_modes": 2, "viscous1": 0.0,
           "viscous2": 0.0, "coulomb1": 0.0, "coulomb2": 0.0, "coulomb_velocity": 0.01}
    assert ArmParameters.from_dict(old) == ArmParameters(model="first_order")


def test_chain_errors_name_the_field():
    with pytest.raises(ValueError, match=r"ArmParameters.EI3 must be > 0, got -1.0"):
        ArmParameters(EI3=-1.0)
    with pytest.raises(ValueError, match=r"LinkParameters.zeta must be < 1"):
        LinkParameters(zeta=1.0)
    with pytest.raises(ValueError, match=r"ArmParameters.model must be one of"):
        ArmParameters(model="second_order")
    with pytest.raises(ValueError, match=r"first_order' is the paper's two-link closed form; a 3-link arm"):
        ArmParameters(n_links=3, model="first_order")
    with pytest.raises(ValueError, match=r"ArmParameters.links\[1\] must be LinkParameters, got dict"):
        ArmParameters(links=[LinkParameters(), {"EI": 1.0}])
    with pytest.raises(ValueError, match=r"has no field\(s\) \['EI3'\]"):
        ArmParameters(n_links=2).replace(EI3=1.0)
    with pytest.raises(ValueError, match=r"n_links must be from 1 to 6, got 7"):
        ArmParameters(n_links=7)
    with pytest.raises(ValueError, match=r"cannot change n_links"):
        ArmParameters().replace(n_links=3)
    with pytest.raises(AttributeError):
        ArmParameters().EI3


def test_the_default_is_the_exact_model_with_both_second_order_terms():
    """The user default: the exact model with foreshortening and the exact curvature; the paper's
    first-order model is an option (and the reproduction's, flexctl.paper.PAPER_ARM)."""
    p = ArmParameters()
    assert (p.model, p.foreshortening, p.curvature) == ("exact", True, True)
    assert ArmParameters(model="exact") == p
    fo = ArmParameters(model="first_order")
    assert (fo.foreshortening, fo.curvature) == (False, False)
    three = ArmParameters(n_links=3)
    assert (three.model, three.foreshortening, three.curvature) == ("exact", True, True)


@pytest.mark.parametrize("flag", ["foreshortening", "curvature"])
def test_second_order_terms_are_options(flag):
    p = ArmParameters(model="exact", **{flag: False})
    assert getattr(p, flag) is False and getattr(ArmParameters(), flag) is True
    assert ArmParameters.from_json(p.to_json()) == p
    assert ArmParameters.from_dict(p.to_dict()) == p
    assert not getattr(p.replace(EI2=2.0), flag) and getattr(p.replace(**{flag: True}), flag)
    assert p != ArmParameters()
    three = ArmParameters.uniform(3, model="exact", **{flag: False})
    assert ArmParameters.from_json(three.to_json()) == three


def test_json_names_the_terms_of_the_exact_model_only():
    """The exact model's JSON names both terms; the first-order one's has neither (as before)."""
    for p in (ArmParameters(), ArmParameters.uniform(3), ArmParameters(foreshortening=False)):
        d = p.to_dict()
        assert d["foreshortening"] == p.foreshortening and d["curvature"] == p.curvature
    d = ArmParameters(model="first_order").to_dict()
    assert "foreshortening" not in d and "curvature" not in d


def test_changing_the_model_takes_its_defaults():
    assert ArmParameters().replace(model="first_order") == ArmParameters(model="first_order")
    assert ArmParameters(model="first_order").replace(model="exact") == ArmParameters()
    with pytest.raises(ValueError, match="foreshortening = True needs model='exact'"):
        ArmParameters().replace(model="first_order", foreshortening=True)


@pytest.mark.parametrize("kw, match", [
    (dict(model="first_order", foreshortening=True), "foreshortening = True needs model='exact'.*'first_order'"),
    (dict(model="exact", foreshortening=1), "foreshortening must be a bool, got 1"),
    (dict(model="exact", foreshortening="yes"), "foreshortening must be a bool, got 'yes'"),
])
def test_foreshortening_rejects(kw, match):
    with pytest.raises(ValueError, match=match):
        ArmParameters(**kw)


# ------------------------------------------------------------------ index conventions
def test_links_count_from_0_beside_the_papers_names_from_1():
    p = ArmParameters(n_links=3, EI2=0.7, l3=0.4)
    assert [link.EI for link in p.links] == [1.0, 0.7, 1.0] and p.links[1].EI == p.EI2
    assert p.links[2].length == p.l3 == 0.4


def test_messages_say_which_index_convention_they_use():
    with pytest.raises(ValueError, match=r"ArmParameters.EI2 must be > 0, got -1.0 \(EI2 is links\[1\].EI: "
                                         r"the paper's names count links from 1\)"):
        ArmParameters(EI2=-1.0)
    with pytest.raises(ValueError, match=r"no field\(s\) \['EI3'\] \(a 2-link arm: the paper's names count "
                                         r"links from 1 to 2; links\[i\] counts from 0 to 1\)"):
        ArmParameters(links=ArmParameters().links, EI3=1.0)
    with pytest.raises(AttributeError, match=r"'l3' \(a 2-link arm"):
        ArmParameters().l3
