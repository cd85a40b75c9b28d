"""The C model (fmu/arm_model.c) against its specification, flexctl.arm / flexctl.kinetics.

Both kinetic energies, the foreshortened field and the curvature energy, two
and three links, uniform and per-link mode counts:
B, h, the right-hand side and the outputs of C equal Python to 1e-12 of each
quantity's scale on random states; the C tangents (the FMU's directional
derivatives) equal central differences of the C functions; lanes of mixed
models equal single evaluations bit for bit.
"""

import ctypes

import numpy as np
import pytest

from flexctl import ArmParameters, FlexibleArm, ModelValidityError
from flexctl.engine import CPlant, model_library, pack_arm, pack_params
from flexctl.plant import _outputs

pytestmark = pytest.mark.needs_cc

#: The exact model without the second-order terms (ArmParameters' exact default has both).
PLAIN = dict(foreshortening=False, curvature=False)
CASES = [
    ArmParameters(model="first_order", n_modes=1),
    ArmParameters(model="first_order"),
    ArmParameters(model="first_order", n_modes=(2, 3), mp=0.2, Jp=1e-3),
    ArmParameters(model="first_order", n_modes=4),
    ArmParameters(model="exact", n_modes=1, **PLAIN),
    ArmParameters(model="exact", mp=0.2, Jp=1e-3, **PLAIN),
    ArmParameters(model="exact", n_modes=(2, 3), **PLAIN),
    ArmParameters(model="exact", n_modes=4, **PLAIN),
    ArmParameters(n_links=3, model="exact", n_modes=(1, 2, 3), mp=0.05, **PLAIN),
    ArmParameters.uniform(3, model="exact", n_modes=2, Jp=2e-3, **PLAIN),
]
#: The second-order terms: foreshortening (fs) and the curvature energy (curv), 1 to 4 modes.
SECOND_ORDER = [
    ArmParameters(model="exact", foreshortening=True, curvature=False),
    ArmParameters(model="exact", n_modes=(1, 4), foreshortening=True, curvature=False, mp=0.2, Jp=1e-3),
    ArmParameters(model="exact", n_modes=(3, 1), foreshortening=False, curvature=True),
    ArmParameters(model="exact", foreshortening=True, curvature=True, mp=0.1),
    ArmParameters(n_links=3, model="exact", n_modes=(1, 2, 3), mp=0.05, foreshortening=True, curvature=True),
    ArmParameters(n_links=3, model="exact", n_modes=(4, 2, 1), foreshortening=True, curvature=True, Jp=2e-3),
]
CASES += SECOND_ORDER


def _id(p):
    return "-".join([p.model, "x".join(map(str, p.modes_per_link))] + ["fs"] * p.foreshortening
                    + ["curv"] * p.curvature)


IDS = [_id(p) for p in CASES]


class _C:
    """The flat entry points of the model library for one parameter set."""

    def __init__(self, p: ArmParameters) -> None:
        self.arm = FlexibleArm(p)
        self.lib = model_library(p.modes_per_link)
        self.data, self.p = pack_arm(p), pack_params(p)
        self.N, self.nl = self.arm.n_q, self.arm.n_links

    def _call(self, name, *arrays, out):
        ptr = lambda a: np.ascontiguousarray(a, dtype=float).ctypes.data  # noqa: E731
        keep = [np.ascontiguousarray(a, dtype=float) for a in arrays]
        res = getattr(self.lib, name)(self.data.ctypes.data, self.p.ctypes.data, *(ptr(a) for a in keep),
                                      out.ctypes.data)
        return out, res

    def mass(self, q, tq=None):
        out = np.zeros((self.N, self.N))
        if tq is None:
            return self._call("arm_flat_mass_matrix", q, out=out)[0]
        return self._call("arm_flat_mass_matrix_tangent", q, tq, out=out)[0]

    def bias(self, q, dq, tq=None, tdq=None):
        out = np.zeros(self.N)
        if tq is None:
            return self._call("arm_flat_bias_forces", q, dq, out=out)[0]
        return self._call("arm_flat_bias_forces_tangent", q, dq, tq, tdq, out=out)[0]

    def rhs(self, x, u, tx=None, tu=None):
        out = np.zeros(2 * self.N)
        if tx is None:
            out, code = self._call("arm_flat_rhs", x, u, out=out)
        else:
            out, code = self._call("arm_flat_rhs_tangent", x, u, tx, tu, out=out)
        assert code == 0
        return out

    def outputs(self, x, tx=None):
        out = np.zeros(self.lib.arm_flat_ny())
        if tx is None:
            return self._call("arm_flat_outputs", x, out=out)[0]
        return self._call("arm_flat_outputs_tangent", x, tx, out=out)[0]


def _state(rng, arm, scale=1.0):
    """A random state inside the model's range: angles ~ 1 rad, tip deflections ~ 1 % of the links."""
    N, nl = arm.n_q, arm.n_links
    q, dq = rng.normal(0, 1.0, N), rng.normal(0, 1.0, N)
    for sl, lm, L in zip(arm.link_slices, arm.link_modes, arm._lengths):
        q[sl] *= scale * 0.01 * L / max(np.abs(lm.phi_e).sum(), 1e-12)
        dq[sl] *= scale * 0.2 * L / max(np.abs(lm.phi_e).sum(), 1e-12)
    return q, dq, rng.normal(0, 0.3, 2 * nl)


def _close(a, b, tol, what):
    scale = np.max(np.abs(b))
    err = np.max(np.abs(a - b))
    assert err <= tol * scale, f"{what}: |C - Python| = {err:.3g} > {tol:g} * {scale:.3g}"


@pytest.mark.parametrize("p", CASES, ids=IDS)
def test_c_equals_python_for_B_h_rhs_and_outputs(p):
    c = _C(p)
    arm, nl = c.arm, c.nl
    rng = np.random.default_rng(3)
    for _ in range(10):
        q, dq, u = _state(rng, arm)
        _close(c.mass(q), arm.mass_matrix(q), 1e-14, "B")
        _close(c.bias(q, dq), arm.bias_forces(q, dq), 1e-13, "h")
        x = np.r_[q, dq]
        ddq = arm.forward_dynamics(q, dq, u[:nl], u[nl:])
        dx = c.rhs(x, u)
        _close(dx[:c.N], dq, 0.0, "dq")
        # the solve by B loses cond(B) * eps (cond ~ 1e4 for 2 modes per link, ~ 1e5 for 4): the
        # accelerations agree to max(1e-12, 2e-16 cond B), their residual in Python's B to 1e-13
        B = arm.mass_matrix(q)
        _close(dx[c.N:], ddq, max(1e-12, 2e-16 * np.linalg.cond(B)), "ddq")
        forces = arm.generalized_forces(q, dq, u[:nl], u[nl:])
        residual = np.max(np.abs(B @ dx[c.N:] - forces))
        assert residual <= 1e-13 * np.max(np.abs(B) @ np.abs(dx[c.N:])), residual
        _close(c.outputs(x), _outputs(arm, x, c.N), 1e-14, "y")


def test_c_model_kind_is_a_run_time_member():
    """One library (two links, 2 modes) evaluates both models: exact and first order differ at O(delta^2)."""
    first, exact = ArmParameters(model="first_order"), ArmParameters(model="exact", **PLAIN)
    cf, ce = _C(first), _C(exact)
    assert cf.lib is ce.lib
    q, dq, _ = _state(np.random.default_rng(1), cf.arm)
    Bf, Be = cf.mass(q), ce.mass(q)
    assert 0 < np.max(np.abs(Bf - Be)) < 1e-2 * np.max(np.abs(Be))
    np.testing.assert_allclose(Be, ce.arm.mass_matrix(q), rtol=0, atol=1e-14 * np.max(np.abs(Be)))


def _central(f, x, t, eps=1e-4):
    """Fourth-order central difference of f at x along t (truncation ~ eps^4, rounding ~ 1e-16 / eps)."""
    return (f(x - 2 * eps * t) - 8 * f(x - eps * t) + 8 * f(x + eps * t) - f(x + 2 * eps * t)) / (12 * eps)


@pytest.mark.parametrize("p", CASES, ids=IDS)
def test_tangents_equal_central_differences(p):
    c = _C(p)
    arm, N = c.arm, c.N
    rng = np.random.default_rng(11)
    # the differences of the rhs lose cond(B) eps / eps_fd: up to 7e-8 at eps_fd = 1e-4 for 4 modes (plain
    # exact alike), so the second-order cases difference at 1e-3 (truncation ~ 1e-12)
    eps = 1e-3 if p in SECOND_ORDER else 1e-4
    for scale in (1.0, 10.0) if p in SECOND_ORDER else (1.0,):
        for _ in range(3):
            q, dq, u = _state(rng, arm, scale)
            tq, tdq, tu = _state(rng, arm)
            tu = rng.normal(size=2 * c.nl)
            x, tx = np.r_[q, dq], np.r_[tq, tdq]
            _close(c.mass(q, tq), _central(c.mass, q, tq), 1e-8, "dB")
            fd_h = _central(lambda z: c.bias(z[:N], z[N:]), x, tx)
            _close(c.bias(q, dq, tq, tdq), fd_h, 1e-8, "dh")
            fd_rhs = _central(lambda z: c.rhs(z[:2 * N], z[2 * N:]), np.r_[x, u], np.r_[tx, tu], eps)
            _close(c.rhs(x, u, tx, tu), fd_rhs, 1e-7, "drhs")
            _close(c.outputs(x, tx), _central(c.outputs, x, tx), 1e-8, "dy")


def test_tangents_are_linear_in_the_direction():
    """Forward mode, not differences: the tangent along a + 2 b is the tangent along a plus twice along b."""
    c = _C(ArmParameters(n_links=3, model="exact", n_modes=(1, 2, 3)))
    rng = np.random.default_rng(5)
    q, dq, u = _state(rng, c.arm)
    a, b = (np.r_[_state(rng, c.arm)[:2]] for _ in range(2))
    a, b = np.ravel(a), np.ravel(b)
    x = np.r_[q, dq]
    zu = np.zeros(2 * c.nl)
    lhs = c.rhs(x, u, a + 2 * b, zu)
    rhs = c.rhs(x, u, a, zu) + 2 * c.rhs(x, u, b, zu)
    _close(lhs, rhs, 1e-13, "linearity")


def test_lanes_of_mixed_models_equal_single_evaluations_bit_for_bit():
    params = [ArmParameters(model="first_order"),
              ArmParameters(model="exact", foreshortening=True, curvature=True, mp=0.1, zeta2=0.05),
              ArmParameters(model="exact", mp=0.3, zeta2=0.05, viscous1=0.02, coulomb2=0.01, **PLAIN),
              ArmParameters(model="first_order", mp=0.2),
              ArmParameters(model="exact", foreshortening=True, curvature=False, viscous2=0.01)]
    every = [_C(p) for p in params]
    lib, N = every[0].lib, every[0].N
    assert all(c.lib is lib for c in every)
    rng = np.random.default_rng(2)
    all_states = [_state(rng, c.arm, 5.0) for c in every]
    for W, first in [(W, 0) for W in (1, 2, 3, 4)] + [(2, 3), (4, 1)]:
        cs, states = every[first:first + W], all_states[first:first + W]
        data = np.ascontiguousarray(np.stack([c.data for c in cs[:W]]))
        pp = np.ascontiguousarray(np.stack([c.p for c in cs[:W]]))
        x = np.ascontiguousarray(np.stack([np.r_[q, dq] for q, dq, _ in states[:W]], axis=1))
        u = np.ascontiguousarray(np.stack([s[2] for s in states[:W]], axis=1))
        dx, res = np.zeros((2 * N, W)), np.zeros(W, dtype=np.intc)
        lib.arm_flat_rhs_lanes(W, data.ctypes.data, pp.ctypes.data, x.ctypes.data, u.ctypes.data,
                               dx.ctypes.data, res.ctypes.data)
        assert res.tolist() == [0] * W
        for k in range(W):
            assert np.array_equal(dx[:, k], cs[k].rhs(x[:, k].copy(), u[:, k].copy()))


@pytest.mark.parametrize("p", [ArmParameters(model="exact"), ArmParameters(n_links=3, n_modes=(1, 2, 3))],
                         ids=["exact-2x2", "exact-1x2x3"])
def test_c_plant_raises_the_python_error_beyond_the_range(p):
    plant, arm = CPlant(p), FlexibleArm(p)
    q = np.zeros(arm.n_q)
    sl = arm.link_slices[-1]
    q[sl.start] = 0.25 * arm._lengths[-1] / arm.link_modes[-1].phi_e[0]
    x = np.r_[q, np.zeros(arm.n_q)]
    with pytest.raises(ModelValidityError) as c_err:
        plant.rhs(x, np.zeros(2 * arm.n_links))
    with pytest.raises(ModelValidityError) as py_err:
        arm.forward_dynamics(q, np.zeros(arm.n_q), np.zeros(arm.n_links))
    assert str(c_err.value) == str(py_err.value)
    assert "exact model" in str(c_err.value)
    with pytest.raises(ValueError, match="non-finite"):
        plant.rhs(np.full(2 * arm.n_q, np.nan), np.zeros(2 * arm.n_links))


def test_c_plant_for_three_links_equals_flexible_arm():
    p = ArmParameters(n_links=3, n_modes=(1, 2, 3), viscous2=0.01, coulomb3=0.02, zeta3=0.03)
    plant, arm = CPlant(p), FlexibleArm(p)
    q, dq, u = _state(np.random.default_rng(9), arm)
    x = np.r_[q, dq]
    _close(plant.rhs(x, u)[arm.n_q:], arm.forward_dynamics(q, dq, u[:3], u[3:]), 1e-12, "ddq")
    assert plant.outputs(x).shape == (2 * arm.n_q + 2 + 2 * 3,)
    assert isinstance(plant.lib, ctypes.CDLL)


@pytest.mark.parametrize("p", SECOND_ORDER, ids=[_id(p) for p in SECOND_ORDER])
def test_c_equals_python_at_deflections_up_to_20_percent(p):
    """B, h, ddq, outputs and link tips at tip deflections of 10 to 20 % of each link."""
    c = _C(p)
    arm, nl = c.arm, c.nl
    rng = np.random.default_rng(7)
    done = 0
    while done < 4:
        q, dq, u = _state(rng, arm, 14.0)
        ratio = np.max(np.abs(arm.tip_deflections(q)) / arm._lengths)
        if not 0.1 <= ratio <= 0.2:
            continue
        done += 1
        _close(c.mass(q), arm.mass_matrix(q), 1e-13, "B")
        _close(c.bias(q, dq), arm.bias_forces(q, dq), 1e-13, "h")
        x = np.r_[q, dq]
        B = arm.mass_matrix(q)
        _close(c.rhs(x, u)[c.N:], arm.forward_dynamics(q, dq, u[:nl], u[nl:]),
               max(1e-12, 2e-16 * np.linalg.cond(B)), "ddq")
        y = c.outputs(x)
        _close(y, _outputs(arm, x, c.N), 1e-14, "y")
        _close(y[2 * c.N:2 * c.N + 2], arm.link_tips(q)[-1], 1e-14, "tip")


def test_one_library_runs_every_model_kind_with_the_second_order_terms_where_they_belong():
    """The flags are run-time members: at rest the foreshortened B is the exact one (the shortening is
    second order), bent it differs at O(delta^2); the curvature energy changes only the elastic force,
    by Python's dV4/dq; CPlant runs them."""
    exact, fs, fsc = (_C(ArmParameters(model="exact", **kw)) for kw in
                      (PLAIN, {"foreshortening": True, "curvature": False},
                       {"foreshortening": True, "curvature": True}))
    assert exact.lib is fs.lib is fsc.lib
    zero = np.zeros(exact.N)
    _close(fs.mass(zero), exact.mass(zero), 1e-14, "B at rest")
    q, dq, u = _state(np.random.default_rng(1), fs.arm, 10.0)
    gap = np.max(np.abs(fs.mass(q) - exact.mass(q)))
    assert 1e-8 * np.max(np.abs(exact.mass(q))) < gap < 5e-2 * np.max(np.abs(exact.mass(q)))
    x = np.r_[q, dq]
    B = fs.arm.mass_matrix(q)
    extra = fsc.rhs(x, u)[fs.N:] - fs.rhs(x, u)[fs.N:]
    _close(extra, -np.linalg.solve(B, fsc.arm.curvature.force(q)), 1e-9, "curvature's acceleration")
    assert np.max(np.abs(extra)) > 1e-6 * np.max(np.abs(fs.rhs(x, u)))
    plant = CPlant(fsc.arm.params)
    _close(plant.rhs(x, u)[fs.N:], fsc.arm.forward_dynamics(q, dq, u[:2], u[2:]), 1e-12, "CPlant ddq")
