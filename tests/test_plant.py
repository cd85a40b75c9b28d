"""arm_plant: the python-control contract of the plant block."""

import numpy as np
import pytest
import control as ct

import flexctl
from flexctl import ArmParameters, ModelValidityError, arm_plant, linearize_arm
from flexctl.plant import param_names, plant_signals

STATES = ["theta[0]", "theta[1]", "delta[0]", "delta[1]", "delta[2]", "delta[3]",
          "dtheta[0]", "dtheta[1]", "ddelta[0]", "ddelta[1]", "ddelta[2]", "ddelta[3]"]
OUTPUTS = ["theta[0]", "theta[1]", "dtheta[0]", "dtheta[1]", "delta[0]", "delta[1]", "delta[2]", "delta[3]",
           "ddelta[0]", "ddelta[1]", "ddelta[2]", "ddelta[3]", "tip[0]", "tip[1]", "tip_angle[0]",
           "tip_angle[1]", "tip_deflection[0]", "tip_deflection[1]"]


@pytest.fixture(scope="module")
def plant():
    return arm_plant()


def test_signal_names_are_the_public_interface(plant):
    assert isinstance(plant, ct.NonlinearIOSystem)
    assert plant.state_labels == STATES
    assert plant.input_labels == ["tau[0]", "tau[1]", "d[0]", "d[1]"]
    assert plant.output_labels == OUTPUTS
    assert plant.name == "arm" and plant.isctime()


@pytest.mark.parametrize("n_modes", [1, 3, 4])
def test_signal_count_follows_modes(n_modes):
    p = arm_plant(ArmParameters(n_modes=n_modes))
    assert p.nstates == 4 + 4 * n_modes
    assert p.state_labels[2 + 2 * n_modes - 1] == f"delta[{2 * n_modes - 1}]"
    assert p.noutputs == 10 + 4 * n_modes
    assert len(plant_signals(n_modes).outputs) == p.noutputs


def test_vector_slices_work(plant):
    lin = linearize_arm(plant)
    sub = lin[["tip_deflection[0]", "tip_deflection[1]"], ["tau[0]"]]
    assert sub.output_labels == ["tip_deflection[0]", "tip_deflection[1]"]
    r = ct.input_output_response(plant, [0, 0.01], np.zeros((4, 2)))
    assert r.outputs[["theta[0]", "theta[1]"]].shape == (2, 2)
    assert r.states["delta[0]"].shape == (2,)


def test_params_are_prefixed_and_complete(plant):
    assert set(plant.params) == set(param_names("arm"))
    assert all(k.startswith("arm_") for k in plant.params)
    assert plant.params["arm_mp"] == 0.1
    other = arm_plant(name="robot")
    assert "robot_mp" in other.params


def _step(plant, params=None, t_end=1.0):
    T = np.linspace(0, t_end, 51)
    U = np.zeros((4, T.size))
    U[0] = 0.05
    return ct.input_output_response(plant, T, U, params=params,
                                    solve_ivp_kwargs=dict(rtol=1e-9, atol=1e-12))


def test_params_override_in_simulation(plant):
    before = dict(plant.params)
    heavy = _step(plant, params={"arm_mp": 0.3})
    assert plant.params == before
    reference = _step(arm_plant(ArmParameters(mp=0.3)))
    np.testing.assert_allclose(heavy.outputs, reference.outputs, rtol=1e-9, atol=1e-12)
    default = _step(plant)
    assert np.abs(default.outputs["tip[1]"] - heavy.outputs["tip[1]"]).max() > 1e-4
    np.testing.assert_allclose(default.outputs, _step(arm_plant()).outputs, rtol=1e-12, atol=1e-15)


def test_params_override_in_linearize(plant):
    before = dict(plant.params)
    soft = ct.linearize(plant, np.zeros(12), np.zeros(4), params={"arm_EI1": 0.5}, copy_names=True)
    assert plant.params == before
    ref = ct.linearize(arm_plant(ArmParameters(EI1=0.5)), np.zeros(12), np.zeros(4))
    np.testing.assert_allclose(soft.A, ref.A, rtol=1e-9, atol=1e-9)
    default = ct.linearize(plant, np.zeros(12), np.zeros(4))
    assert not np.allclose(default.A, soft.A)
    exact = linearize_arm(plant, params={"arm_EI1": 0.5})
    np.testing.assert_allclose(soft.A, exact.A, atol=1e-6 * np.abs(exact.A).max())


def test_linearize_copy_names(plant):
    lin = ct.linearize(plant, np.zeros(12), np.zeros(4), copy_names=True)
    assert lin.name == "arm$linearized"
    assert lin.state_labels == STATES and lin.output_labels == OUTPUTS
    assert lin.input_labels == ["tau[0]", "tau[1]", "d[0]", "d[1]"]


def test_bad_param_override_names_the_key(plant):
    with pytest.raises(ValueError, match=r"param 'arm_EI1'.*EI1 must be > 0, got -1.0"):
        _step(plant, params={"arm_EI1": -1.0})
    with pytest.raises(ValueError, match=r"param 'arm_mp'.*must be finite"):
        plant.dynamics(0, np.zeros(12), np.zeros(4), params={"arm_mp": float("nan")})


def test_implicit_interconnect_by_names(plant):
    """A joint PD block wired to the plant by signal names only."""
    kp, kd, ref = np.array([2.0, 0.5]), np.array([1.5, 0.2]), np.array([0.2, -0.1])

    def pd_out(t, x, u, params):
        return params["pd_kp"] * (ref - u[:2]) - params["pd_kd"] * u[2:]

    pd = ct.nlsys(None, pd_out, name="pd", inputs=["theta[0]", "theta[1]", "dtheta[0]", "dtheta[1]"],
                  outputs=["tau[0]", "tau[1]"], params={"pd_kp": kp, "pd_kd": kd})
    loop = ct.interconnect([plant, pd], inputs=["d[0]", "d[1]"],
                           outputs=["theta[0]", "theta[1]", "tip_deflection[0]"], name="loop",
                           check_unused=False)
    assert loop.params["pd_kp"] is kp and "arm_mp" in loop.params
    T = np.linspace(0, 20, 401)
    r = ct.input_output_response(loop, T, np.zeros((2, T.size)), solve_ivp_kwargs=dict(rtol=1e-8))
    np.testing.assert_allclose(r.outputs[:2, -1], ref, atol=2e-3)
    assert abs(r.outputs[2, -1]) < 1e-3


def test_small_signal_matches_linearization():
    """Nonlinear response to a 1e-5 N m chirp equals forced_response of the linearization (1e-7 rel;
    measured 7e-10). The block runs the default model through its C twin (equal to the Python model to
    1e-12, tests/test_arm_model_c.py): at rtol 1e-13 the Python backend takes 140 s here, the C one 9 s."""
    plant = flexctl.arm_plant(backend="c")
    T = np.linspace(0, 2.5, 1001)
    U = np.zeros((4, T.size))
    U[0] = 1e-5 * np.sin(2 * np.pi * (0.2 + 2.0 * T) * T)
    U[3] = -5e-6 * np.sin(7 * T)
    lin = linearize_arm(plant, theta2=0.0)
    nl = ct.input_output_response(plant, T, U, solve_ivp_method="DOP853",
                                  solve_ivp_kwargs=dict(rtol=1e-13, atol=1e-18))
    li = ct.forced_response(lin, T, U)
    for name in ["theta[0]", "theta[1]", "tip_deflection[0]", "tip_deflection[1]", "tip[1]", "ddelta[0]"]:
        y_nl, y_li = nl.outputs[name], li.outputs[name]
        assert np.abs(y_nl - y_li).max() <= 1e-7 * np.abs(y_li).max(), name


def test_outfcn_is_pure_and_state_only(plant, rng):
    x = np.concatenate([rng.normal(scale=[1, 1, 0.01, 0.01, 0.01, 0.01]), rng.normal(size=6)])
    y0 = plant.output(0.0, x, np.zeros(4))
    assert np.all(np.isfinite(y0))
    for u in (np.zeros(4), rng.normal(size=4), np.full(4, 1e3)):
        np.testing.assert_array_equal(plant.output(1.0, x, u), y0)
    np.testing.assert_array_equal(plant.output(0.0, x.copy(), np.zeros(4)), y0)
    # outputs carry what their names say
    arm = flexctl.FlexibleArm()
    y = dict(zip(plant.output_labels, y0))
    assert y["dtheta[1]"] == x[7] and y["delta[2]"] == x[4] and y["ddelta[3]"] == x[11]
    # the tip outputs are the arm's one tip kinematics, bit for bit
    np.testing.assert_array_equal([y["tip[0]"], y["tip[1]"]], arm.tip_position(x[:6]))
    np.testing.assert_array_equal([y["tip_deflection[0]"], y["tip_deflection[1]"]], arm.tip_deflections(x[:6]))
    np.testing.assert_array_equal([y["tip_angle[0]"], y["tip_angle[1]"]], arm.tip_angles(x[:6]))


def test_disturbance_adds_to_torque(plant):
    x = np.zeros(12)
    x[2] = 0.01
    f1 = plant.dynamics(0, x, np.array([0.1, 0.2, 0.0, 0.0]))
    f2 = plant.dynamics(0, x, np.array([0.0, 0.0, 0.1, 0.2]))
    np.testing.assert_array_equal(f1, f2)


def test_nan_input_stops_simulation(plant):
    with pytest.raises(ValueError, match="non-finite"):
        plant.dynamics(0, np.zeros(12), np.array([np.nan, 0, 0, 0]))


def test_divergence_stops_with_validity_error(plant):
    """A violent torque bends link 1 beyond the model's range: a clear error, not garbage."""
    T = np.linspace(0, 2, 21)
    U = np.zeros((4, T.size))
    U[0] = 200.0
    with pytest.raises(ModelValidityError, match=r"tip deflection|not positive definite"):
        ct.input_output_response(plant, T, U)


def test_bad_constructor_arguments():
    with pytest.raises(ValueError, match="arm must be FlexibleArm, ArmParameters or None"):
        arm_plant({"mp": 1})
    with pytest.raises(ValueError, match="name must be an identifier"):
        arm_plant(name="my arm")


# ------------------------------------------------------------------ the block keeps its arm through copies
@pytest.mark.parametrize("how", ["copy", "deepcopy", "ct_copy", "zoh"])
def test_plant_block_keeps_its_arm_backend_and_c_plant(how):
    import copy

    from flexctl.loops import zoh_plant
    from flexctl.plant import PlantBlock

    arm = ArmParameters(mp=0.3)
    blk = arm_plant(arm)
    twin = {"copy": copy.copy, "deepcopy": copy.deepcopy, "ct_copy": lambda b: b.copy(name="arm2"),
            "zoh": lambda b: zoh_plant(b, 1e-3)}[how](blk)
    assert isinstance(twin, PlantBlock)
    assert twin.arm.params == arm and twin.backend == "python" and twin.c_plant is None
    with pytest.raises(AttributeError):
        twin.arm = None
    if how != "zoh":        # same equations
        x = np.zeros(blk.nstates)
        x[0], x[2] = 0.2, 0.01
        u = np.array([0.1, 0.0, 0.0, 0.0])
        np.testing.assert_array_equal(twin.dynamics(0.0, x, u), blk.dynamics(0.0, x, u))
