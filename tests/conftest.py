"""Shared fixtures for the flexctl tests."""

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pytest

import flexctl


@pytest.fixture(scope="session")
def arm() -> flexctl.FlexibleArm:
    """The De Luca & Siciliano arm with two modes per link."""
    return flexctl.FlexibleArm()


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


def random_state(arm, rng, deflection=0.01, velocity=1.0):
    """A random state well inside the model's validity range."""
    q = np.empty(arm.n_q)
    q[:2] = rng.uniform(-np.pi, np.pi, 2)
    q[2:] = rng.normal(scale=deflection, size=arm.n_delta)
    dq = rng.normal(scale=velocity, size=arm.n_q)
    return q, dq


def check_directional_derivatives(slave, plant, sig, x, u, version):
    """The FMU's directional derivatives (`slave`, initialised at x, u) against central differences of `plant`.

    FMI 2 (model exchange view): derivatives and outputs; FMI 3: outputs. Returns the Jacobian.
    """
    nx = len(x)
    knowns = sig.names("states") + sig.names("inputs")
    unknowns = ([f"der({m})" for m in sig.names("states")] if version == 2 else []) + sig.names("outputs")

    def g(z):
        xx, uu = z[:nx], z[nx:]
        dx = plant.updfcn(0.0, xx, uu, plant.params)
        y = plant.outfcn(0.0, xx, uu, plant.params)
        return np.concatenate([dx, y]) if version == 2 else y

    z0 = np.concatenate([x, u])
    J_fd = np.empty((len(unknowns), len(knowns)))
    for j in range(len(knowns)):
        e = np.zeros_like(z0)
        e[j] = 1e-6 * (1 + abs(z0[j]))
        J_fd[:, j] = (g(z0 + e) - g(z0 - e)) / (2 * e[j])
    uvr, kvr = [slave.vr[m] for m in unknowns], [slave.vr[m] for m in knowns]
    J = np.column_stack([slave.fmu.getDirectionalDerivative(uvr, kvr, list(np.eye(len(knowns))[j]))
                         for j in range(len(knowns))])
    scale = np.abs(J_fd).max(axis=1, keepdims=True) + 1e-12
    assert np.abs(J - J_fd).max() > 0 and np.all(np.abs(J - J_fd) <= 1e-6 * scale)
    assert np.abs(J).max() > (10 if version == 2 else 1)   # not a trivially small Jacobian
    return J
