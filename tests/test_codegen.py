"""The generated C headers (flexctl.native.codegen) against the C struct they fill and the arm they describe."""

import re

import numpy as np
import pytest

from flexctl import ArmParameters, FlexibleArm
from flexctl.native.codegen import arm_data_parts, model_headers
from flexctl.native.engine import model_library

ARMS = {
    "paper": ArmParameters(model="first_order"),
    "exact": ArmParameters(foreshortening=False, curvature=False),
    "default (fs + curvature)": ArmParameters(),
    "three links": ArmParameters(n_links=3, n_modes=(1, 2, 3), foreshortening=True),
}


def _defines(header: str) -> dict[str, str]:
    return dict(re.findall(r"^#define (\w+) (.+)$", header, re.M))


@pytest.mark.parametrize("name", ARMS)
def test_arm_data_fills_the_c_struct_exactly(name):
    """The parts concatenate to ARM_DATA_SIZE of the C build of the same link and mode counts (a missing or
    extra member would shift every later one)."""
    p = ARMS[name]
    lib = model_library(p.modes_per_link)
    assert sum(part.size for part in arm_data_parts(FlexibleArm(p))) == lib.arm_flat_data_size()


@pytest.mark.parametrize("name", ARMS)
def test_config_header_sizes_are_the_arm_s(name):
    p = ARMS[name]
    arm = FlexibleArm(p)
    d = _defines(model_headers(p)["arm_config.h"].decode())
    counts = p.modes_per_link
    assert (int(d["ARM_NQ"]), int(d["ARM_NL"]), int(d["ARM_ND"])) == (arm.n_q, arm.n_links, arm.n_delta)
    assert d["ARM_LINK_MODES"] == "{" + ", ".join(map(str, counts)) + "}"
    assert int(d["ARM_NDD"]) == sum(n**2 for n in counts) and int(d["ARM_ND4"]) == sum(n**4 for n in counts)
    assert int(d["ARM_NP"]) == 3 * p.n_links + 1         # zeta, viscous, coulomb per link, coulomb_velocity
    lengths = [float(v) for v in d["ARM_LENGTHS"].strip("{}").split(",")]
    assert lengths == [link.length for link in p.links]


def test_foreshortening_data_are_zero_unless_the_field_is_on():
    """The foreshortened field's block (flag to the last moment table) is all zeros for a plain arm and carries
    the link masses rho l in its m0 member when the field is on."""
    plain = arm_data_parts(FlexibleArm(ArmParameters(foreshortening=False, curvature=False)))
    fs_arm = FlexibleArm(ArmParameters(foreshortening=True, curvature=False))
    fs = arm_data_parts(fs_arm)
    block = slice(18, 32)                 # ArmData members: fs flag .. H (x) H (arm_model.h)
    assert all(not np.any(part) for part in plain[block])
    assert fs[18].tolist() == [1.0]
    np.testing.assert_allclose(fs[22], [lm.rho * lm.length for lm in fs_arm.link_modes], rtol=1e-12)


def test_headers_are_a_function_of_the_parameters():
    a, b = model_headers(ArmParameters(mp=0.2)), model_headers(ArmParameters(mp=0.2))
    assert a == b and a != model_headers(ArmParameters(mp=0.3))
