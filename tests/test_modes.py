"""Clamped-mass assumed modes against published tables, beam theory and FEM."""

import numpy as np
import pytest
import scipy.linalg as sla

from flexctl import ArmParameters
from flexctl.modes import arm_modes, clamped_mass_modes, frequency_equation, frequency_roots, tip_loads

# Roots lam = beta l of the frequency equation (notes/model.md, checked there by FEM).
ROOTS = [
    (0, 0, 1.875104, 4.694091),
    (0.1, 0, 1.722742, 4.399523),
    (0.5, 0, 1.419964, 4.111133),
    (1, 0, 1.247917, 4.031139),
    (2, 0, 1.076196, 3.982573),
    (5, 0, 0.870021, 3.949980),
    (10, 0, 0.735782, 3.938466),
    (0.5, 0.01, 1.409796, 3.661071),
    (1, 0.1, 1.195670, 2.505060),
    (1, 1, 0.931611, 1.841351),
    (12, 5.353333, 0.580496, 1.123419),
    (1, 0.02, 1.237028, 3.343598),
]

# De Luca & Siciliano's "AMM for the nominal configuration": phi_e, phi'_e, v, w, f [Hz]
# per (link, mode), as printed (3 significant digits / 2 decimals).
PUBLISHED = {
    (1, 1): (0.186, 0.657, 0.007, 0.002, 0.48),
    (1, 2): (0.215, -0.560, 0.013, 0.004, 1.80),
    (2, 1): (0.883, 2.641, 0.033, 0.012, 2.18),
    (2, 2): (-0.069, -10.853, 0.054, 0.016, 15.91),
}


@pytest.mark.parametrize("mu,j,lam1,lam2", ROOTS)
def test_frequency_equation_roots(mu, j, lam1, lam2):
    lam = frequency_roots(mu, j, 2)
    np.testing.assert_allclose(lam, [lam1, lam2], atol=5e-7)  # printed to 6 decimals
    assert np.all(np.abs(frequency_equation(lam, mu, j)) < 1e-12)


def _decimals(printed: float) -> int:
    text = f"{printed}"
    return len(text.split(".")[1]) if "." in text else 0


@pytest.mark.parametrize("link,mode", sorted(PUBLISHED))
def test_published_mode_table(link, mode):
    modes = arm_modes(ArmParameters())[link - 1]
    k = mode - 1
    ours = (modes.phi_e[k], modes.dphi_e[k], modes.v[k], modes.w[k], modes.frequency_hz[k])
    for name, value, printed in zip(("phi_e", "dphi_e", "v", "w", "f"), ours, PUBLISHED[link, mode]):
        d = _decimals(printed)
        assert round(value, d) == pytest.approx(printed, abs=1e-12), (name, value, printed)


@pytest.mark.parametrize("n", [1, 2, 3, 4])
def test_orthonormality_and_stiffness(n):
    """Modes are orthogonal under the tip-loaded inner product, and int EI phi''^2 = m omega^2."""
    for modes in arm_modes(ArmParameters(n_modes=n)):
        m = modes.rho * modes.length
        # shapes mix cos and cosh(lam) ~ 1e3 for mode 4: rounding leaves ~1e-13 relative
        np.testing.assert_allclose(modes.mass_matrix(), m * np.eye(n), atol=1e-11 * m)
        K = modes.stiffness_matrix()
        np.testing.assert_allclose(K, np.diag(m * modes.omega**2), rtol=1e-9, atol=1e-9 * K.max())


def test_boundary_conditions_hold():
    """phi(0) = phi'(0) = 0 and the tip moment and shear balance the tip load."""
    modes = clamped_mass_modes(0.5, 0.2, 1.0, 1.2, 0.0535, 4)
    EI, l, M, J, w2 = modes.EI, modes.length, modes.tip_mass, modes.tip_inertia, modes.omega**2
    np.testing.assert_allclose(modes.derivative(0.0, 0), 0, atol=1e-12)
    np.testing.assert_allclose(modes.derivative(0.0, 1), 0, atol=1e-12)
    scale = np.abs(EI * modes.derivative(l, 3)).max()
    np.testing.assert_allclose(EI * modes.derivative(l, 2), J * w2 * modes.derivative(l, 1), atol=1e-9 * scale)
    np.testing.assert_allclose(EI * modes.derivative(l, 3), -M * w2 * modes.derivative(l, 0), atol=1e-9 * scale)


def test_field_equation_holds():
    """EI phi'''' = rho omega^2 phi along the link (fourth derivative by finite differences)."""
    modes = clamped_mass_modes(0.5, 0.2, 1.0, 0.1, 5e-4, 2)
    x = np.linspace(0.1, 0.4, 7)
    h = 1e-3
    d4 = (modes.derivative(x + h, 2) - 2 * modes.derivative(x, 2) + modes.derivative(x - h, 2)) / h**2
    lhs = modes.EI * d4
    rhs = modes.rho * modes.omega[:, None] ** 2 * modes.shape(x)
    np.testing.assert_allclose(lhs, rhs, rtol=1e-5, atol=1e-5 * np.abs(rhs).max())


def test_sign_convention_follows_de_luca():
    link1, link2 = arm_modes(ArmParameters())
    assert np.all(link1.v > 0) and np.all(link2.v > 0) and np.all(link2.w > 0)
    assert link2.phi_e[1] < 0 and link2.dphi_e[1] < 0


def test_link1_tip_load_is_everything_beyond_joint_2():
    p = ArmParameters()
    (M1, J1), (M2, J2) = tip_loads(p)
    assert M1 == pytest.approx(1.2) and J1 == pytest.approx(0.1 + 0.2 * 0.125 / 3 + 5e-4 + 0.1 * 0.25)
    assert (M2, J2) == (0.1, 5e-4)


def _fem_frequencies(l, rho, EI, M, J, n_el=30, n=4):
    """Clamped-tip-loaded Euler-Bernoulli beam with cubic Hermite elements.

    Hermite elements converge as h^4 in frequency; 30 elements are converged
    to < 1e-7 for 4 modes, while many more elements make K so ill-conditioned
    (~n_el^4) that the lowest eigenvalue loses digits.
    """
    h = l / n_el
    k = EI / h**3 * np.array([[12, 6 * h, -12, 6 * h], [6 * h, 4 * h * h, -6 * h, 2 * h * h],
                              [-12, -6 * h, 12, -6 * h], [6 * h, 2 * h * h, -6 * h, 4 * h * h]])
    m = rho * h / 420 * np.array([[156, 22 * h, 54, -13 * h], [22 * h, 4 * h * h, 13 * h, -3 * h * h],
                                  [54, 13 * h, 156, -22 * h], [-13 * h, -3 * h * h, -22 * h, 4 * h * h]])
    dof = 2 * (n_el + 1)
    K, Mm = np.zeros((dof, dof)), np.zeros((dof, dof))
    for e in range(n_el):
        s = slice(2 * e, 2 * e + 4)
        K[s, s] += k
        Mm[s, s] += m
    Mm[-2, -2] += M
    Mm[-1, -1] += J
    lam = sla.eigh(K[2:, 2:], Mm[2:, 2:], eigvals_only=True, subset_by_index=[0, n - 1])
    return np.sqrt(lam) / (2 * np.pi)


@pytest.mark.parametrize("link", [0, 1])
def test_frequencies_agree_with_fem(link):
    """Independent finite-element beam with the same tip load: 4 modes within 1e-5."""
    p = ArmParameters(n_modes=4)
    modes = arm_modes(p)[link]
    fem = _fem_frequencies(modes.length, modes.rho, modes.EI, modes.tip_mass, modes.tip_inertia)
    np.testing.assert_allclose(modes.frequency_hz, fem, rtol=1e-5)


def test_clamped_free_limit_matches_beam_theory():
    """No tip load: omega_1 = 1.8751^2 sqrt(EI / (rho l^4))."""
    modes = clamped_mass_modes(1.0, 2.7, 70.0, 0.0, 0.0, 1)
    assert modes.omega[0] == pytest.approx(1.875104069**2 * np.sqrt(70.0 / 2.7), rel=1e-9)
    # the clamped-free first mode has phi(l)^2 = 4 for a mass-normalized shape (m = rho l)
    assert modes.phi_e[0] ** 2 == pytest.approx(4.0, rel=1e-9)


def test_bad_arguments():
    with pytest.raises(ValueError, match="mu and j must be finite and >= 0"):
        frequency_roots(-1.0, 0.0, 2)
    with pytest.raises(ValueError, match="mu and j"):
        frequency_roots(0.0, float("nan"), 2)


def test_tip_loads_of_a_three_link_chain():
    """Link 0 carries hubs 2 and 3, links 1 and 2 and the payload; inertia about joint 1, the chain straight."""
    from flexctl.modes import tip_loads

    p = ArmParameters(n_links=3)
    l, m, rho = 0.5, 0.1, 0.2
    M0 = 1.0 + m + 1.0 + m + 0.1
    J0 = (0.1 + rho * l**3 / 3                     # hub 2 rotor, link 1 about its own base
          + 0.1 + 1.0 * l**2                        # hub 3 rotor and mass, at l
          + rho * ((2 * l)**3 - l**3) / 3           # link 2, from l to 2l
          + 5e-4 + 0.1 * (2 * l)**2)                # payload at 2l
    (M, J), load1, load2 = tip_loads(p)
    assert M == pytest.approx(M0, rel=1e-15) and J == pytest.approx(J0, rel=1e-14)
    assert load1 == pytest.approx(tip_loads(ArmParameters())[0], rel=1e-14)   # link 1 sees the two-link load
    assert load2 == (0.1, 5e-4)
