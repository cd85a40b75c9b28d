"""Shared fixtures for the flexctl tests.

Markers (registered in pyproject.toml; the default run runs everything, as CI does):

- ``needs_cc``: needs the system C compiler (FMUs, the compiled engine); skipped with the
  reason "needs a C compiler" when there is none. ``-m "not needs_cc"`` selects the rest.
- ``slow``: takes more than about 5 s on one core (docs run as scripts, the demo, sweeps,
  10 s references). ``-m "not slow"`` is the quick loop while editing.

The FMUs of the default arm (plant, FMI 2 and 3; every controller, FMI 2 and 3) are built once
per test run by the session fixtures `plant_fmus` and `controller_fmus`, shared by the
test_fmu*.py modules. They are read-only: a test that changes an FMU copies it first.
"""

import shutil
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pytest

import flexctl

HAS_CC = shutil.which("cc") is not None or shutil.which("gcc") is not None


def pytest_collection_modifyitems(config, items):
    """Skip the ``needs_cc`` tests when there is no C compiler (one rule instead of one per module)."""
    if HAS_CC:
        return
    skip = pytest.mark.skip(reason="needs a C compiler")
    for item in items:
        if "needs_cc" in item.keywords:
            item.add_marker(skip)


CONTROLLERS = ("sta", "nfsmc", "smc")
#: SOURCE_DATE_EPOCH of the session's plant FMUs: 2026-01-01T00:00:00Z
FMU_EPOCH = 1767225600


@pytest.fixture(scope="session")
def plant_fmus(tmp_path_factory) -> dict[int, tuple[Path, Path]]:
    """The default arm's plant FMU, FMI 2 and FMI 3, built once per run with SOURCE_DATE_EPOCH =
    `FMU_EPOCH`: version -> (fmu, extracted copy)."""
    from fmpy import extract

    from flexctl.fmu import build

    d = tmp_path_factory.mktemp("plant_fmus")
    out = {}
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("SOURCE_DATE_EPOCH", str(FMU_EPOCH))          # reproducible: test_fmu_attributes rebuilds them
        for v in (2, 3):
            path = build(d / f"arm{v}.fmu", fmi_version=v)
            out[v] = (path, Path(extract(path, unzipdir=d / f"x{v}")))
    return out


@pytest.fixture(scope="session")
def controller_fmus(tmp_path_factory) -> dict[tuple[str, int], tuple[Path, Path]]:
    """Every controller FMU with its default gains, FMI 2 and 3, built once per run:
    (name, version) -> (fmu, extracted copy)."""
    from fmpy import extract

    from flexctl.fmu import build_controller

    d = tmp_path_factory.mktemp("controller_fmus")
    out = {}
    for v in (2, 3):
        for name in CONTROLLERS:
            path = build_controller(d / f"{name}{v}.fmu", name, fmi_version=v)
            out[name, v] = (path, Path(extract(path, unzipdir=d / f"{name}{v}")))
    return out


@pytest.fixture(scope="session")
def arm() -> flexctl.FlexibleArm:
    """The De Luca & Siciliano arm with two modes per link."""
    return flexctl.FlexibleArm()


class _SuiteReplay:
    """The rows of one real benchmark run, handed out again by `replay` in place of `run_suites`."""

    def __init__(self, names, repeats):
        from flexctl.bench import run_suites

        self.names, self.rows, self.calls = names, run_suites(names, repeats), []

    def replay(self, names=None, repeats=5, progress=None):
        self.calls.append((list(names), repeats))
        assert list(names) == self.names
        for name in names:
            if progress:
                progress(name)
        return list(self.rows)


@pytest.fixture(scope="session")
def _plant_bench_run():
    return _SuiteReplay(["plant"], 1)


@pytest.fixture
def plant_bench(_plant_bench_run):
    """The plant benchmark suite run once per session (``repeats=1``, its 10 s simulation included);
    each test gets a fresh call record."""
    _plant_bench_run.calls = []
    return _plant_bench_run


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
