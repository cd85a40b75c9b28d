"""arm_plant's keyword overrides (arm_plant(mp=0.3)) and the warning for params no block reads."""

import warnings

import numpy as np
import control as ct
import pytest

from flexctl import ArmParameters, arm_plant
from flexctl.controllers import smc
from flexctl.loops import closed_loop, simulate


def test_keyword_overrides_change_the_model():
    heavy = arm_plant(mp=0.3, EI2=0.8)
    assert heavy.params["arm_mp"] == 0.3 and heavy.params["arm_EI2"] == 0.8
    assert arm_plant(ArmParameters(mp=0.3, EI2=0.8)).params == heavy.params
    assert arm_plant(n_modes=1).nstates == 8          # n_modes is an override too


@pytest.mark.parametrize("kwargs,match", [
    (dict(foo=1.0), r"arm_plant: ArmParameters has no field\(s\) \['foo'\]"),
    (dict(mp=-1.0), r"arm_plant: ArmParameters\.mp must be >= 0, got -1\.0"),
])
def test_bad_override_names_the_field(kwargs, match):
    with pytest.raises(ValueError, match=match):
        arm_plant(**kwargs)


def test_unprefixed_params_warn_and_prefixed_do_not():
    T = np.linspace(0, 0.1, 11)
    U = np.zeros((4, T.size))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ct.input_output_response(arm_plant(), T, U, params={"arm_mp": 0.2})
    with pytest.warns(UserWarning, match=r"params \['mp'\] are ignored.*'arm_mp'"):
        ct.input_output_response(arm_plant(), T, U, params={"mp": 0.2})


def test_unprefixed_controller_gain_in_a_loop_warns():
    with pytest.warns(UserWarning, match=r"params \['lam'\] are ignored.*'sta_lam'"):
        simulate(closed_loop(smc(dt=1e-3)), np.arange(0, 0.02, 1e-3), params={"lam": 3.0})
