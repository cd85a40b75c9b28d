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
