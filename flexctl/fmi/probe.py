"""A test probe: direct ctypes access to the C model in an FMU's ``sources/`` (never shipped)."""

from __future__ import annotations

import ctypes
import os
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from ..model.params import ArmParameters
from ..native.toolchain import BuildError, CompileError, compile_shared
from ..native.variables import TUNABLE

__all__ = ["ModelProbe"]

#: Flags of the probe: default visibility, so that ctypes reaches the model functions an FMU hides.
_PROBE_CFLAGS = ("-std=c99", "-D_POSIX_C_SOURCE=200809L", "-Wall", "-Wextra", "-Werror", "-O2", "-fPIC")

_PROBE_C = r"""
/* Direct entry points into the C model of an FMU's sources/, for tests and
 * benchmarks (compiled by flexctl.fmu.ModelProbe, never shipped). */
#include <string.h>
#include <time.h>
#include "arm_model.h"
#include "arm_solver.h"

static void model_from(ArmModel *m, const double p[ARM_NP])
{
    arm_model_init_data(m, arm_model_default_data(), p);
}

int probe_nq(void) { return ARM_NQ; }
int probe_np(void) { return ARM_NP; }
void probe_mass_matrix(const double *q, double *B)
{
    ArmModel m;
    arm_model_init(&m);
    arm_mass_matrix(&m, q, B);
}
void probe_bias_forces(const double *q, const double *dq, double *h)
{
    ArmModel m;
    arm_model_init(&m);
    arm_bias_forces(&m, q, dq, h);
}
int probe_forward_dynamics(const double *p, const double *q, const double *dq, const double *u, double *ddq)
{
    ArmModel m;
    model_from(&m, p);
    return (int)arm_forward_dynamics(&m, q, dq, u, ddq);
}
void probe_outputs(const double *x, double *y)
{
    ArmModel m;
    arm_model_init(&m);
    arm_outputs(&m, x, y);
}
/* Mean wall time of n arm_rhs calls [s per call], timed inside C. */
double probe_time_rhs(const double *p, const double *x, const double *u, long n)
{
    ArmModel m;
    double dx[ARM_NX], sink = 0.0;
    struct timespec t0, t1;
    long i;
    model_from(&m, p);
    clock_gettime(CLOCK_MONOTONIC, &t0);
    for (i = 0; i < n; i++) {
        arm_rhs(&m, x, u, dx);
        sink += dx[ARM_NX - 1];
    }
    clock_gettime(CLOCK_MONOTONIC, &t1);
    if (sink == 1.2345e300) return -1.0;  /* keeps the loop from being optimized away */
    return ((double)(t1.tv_sec - t0.tv_sec) + 1e-9 * (double)(t1.tv_nsec - t0.tv_nsec)) / (double)n;
}
/* n communication steps of H from x (inputs u held), as fmiXDoStep integrates them, with
 * tolerance rtol; x is advanced; returns the wall time [s], or -1 - result code on failure. */
double probe_time_steps(const double *p, double *x, const double *u, double H, long n, double rtol,
                        double *n_rhs)
{
    ArmModel m;
    ArmSolver s;
    struct timespec t0, t1;
    long i;
    model_from(&m, p);
    arm_solver_init(&s);
    s.rtol = rtol;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    for (i = 0; i < n; i++) {
        ArmResult r = arm_solver_advance(&s, &m, u, x, H, NULL);
        if (r != ARM_OK) return -1.0 - (double)r;
    }
    clock_gettime(CLOCK_MONOTONIC, &t1);
    *n_rhs = s.n_rhs;
    return (double)(t1.tv_sec - t0.tv_sec) + 1e-9 * (double)(t1.tv_nsec - t0.tv_nsec);
}
"""


class ModelProbe:
    """Direct ctypes access to the C model in an FMU's ``sources/``.

    Compiles ``sources/arm_model.c`` of the FMU with a small probe file
    (default visibility, so that ctypes can reach the model functions the
    FMU itself keeps hidden). Used to hold the C model to `FlexibleArm`
    function by function, and to time one right-hand-side call in C.

    Parameters
    ----------
    fmu : path-like
        An FMU built by `build`.
    workdir : path-like
        Directory for the extracted sources and the probe library.

    Examples
    --------
    >>> import tempfile, pathlib, numpy as np
    >>> from flexctl import FlexibleArm
    >>> from flexctl.fmi.plant import build
    >>> from flexctl.fmi.probe import ModelProbe
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> probe = ModelProbe(build(d / "arm.fmu"), d / "probe")
    >>> q = np.array([0.1, 0.4, 0.01, 0.0, 0.002, 0.0])
    >>> B = FlexibleArm().mass_matrix(q)
    >>> bool(np.allclose(probe.mass_matrix(q), B, rtol=0, atol=1e-14 * np.abs(B).max()))
    True
    """

    def __init__(self, fmu: str | os.PathLike, workdir: str | os.PathLike) -> None:
        work = Path(workdir)
        work.mkdir(parents=True, exist_ok=True)
        with zipfile.ZipFile(fmu) as z:
            files = {Path(name).name: z.read(name) for name in z.namelist()
                     if name.startswith("sources/") and not name.endswith("/")}
        files["probe.c"] = _PROBE_C.encode()
        try:
            binary = compile_shared(files, ["probe.c", "arm_model.c", "arm_solver.c"], _PROBE_CFLAGS)
        except CompileError as exc:
            raise BuildError(f"flexctl.fmu: compiling the model probe failed:\n{exc.stderr}") from None
        lib = work / "probe.so"
        lib.write_bytes(binary)
        self._lib = ctypes.CDLL(str(lib))
        self.n_q = self._lib.probe_nq()
        self.n_p = self._lib.probe_np()
        self._lib.probe_time_rhs.restype = ctypes.c_double
        self._lib.probe_time_rhs.argtypes = [ctypes.c_void_p] * 3 + [ctypes.c_long]
        self._lib.probe_time_steps.restype = ctypes.c_double
        self._lib.probe_time_steps.argtypes = ([ctypes.c_void_p] * 3 + [ctypes.c_double, ctypes.c_long,
                                               ctypes.c_double, ctypes.c_void_p])

    @staticmethod
    def _ptr(a: np.ndarray) -> ctypes.c_void_p:
        return ctypes.c_void_p(a.ctypes.data)

    def _vec(self, x: Any, n: int) -> np.ndarray:
        a = np.ascontiguousarray(x, dtype=float)
        if a.shape != (n,):
            raise ValueError(f"ModelProbe: expected shape ({n},), got {a.shape}")
        return a

    def params_vector(self, params: ArmParameters) -> np.ndarray:
        """The tunable parameters of `params`, in the FMU's order."""
        return np.array([getattr(params, f) for f in TUNABLE])

    def mass_matrix(self, q: Any) -> np.ndarray:
        """``arm_mass_matrix``: B(q)."""
        B = np.zeros((self.n_q, self.n_q))
        self._lib.probe_mass_matrix(self._ptr(self._vec(q, self.n_q)), self._ptr(B))
        return B

    def bias_forces(self, q: Any, dq: Any) -> np.ndarray:
        """``arm_bias_forces``: h(q, dq)."""
        h = np.zeros(self.n_q)
        self._lib.probe_bias_forces(self._ptr(self._vec(q, self.n_q)), self._ptr(self._vec(dq, self.n_q)),
                                    self._ptr(h))
        return h

    def forward_dynamics(self, params: ArmParameters, q: Any, dq: Any, u: Any) -> tuple[int, np.ndarray]:
        """``arm_forward_dynamics`` with the tunables of `params`; returns (result code, ddq)."""
        ddq = np.full(self.n_q, np.nan)
        p = self._vec(self.params_vector(params), self.n_p)
        code = self._lib.probe_forward_dynamics(self._ptr(p), self._ptr(self._vec(q, self.n_q)),
                                                self._ptr(self._vec(dq, self.n_q)),
                                                self._ptr(self._vec(u, 2)), self._ptr(ddq))
        return int(code), ddq

    def outputs(self, x: Any) -> np.ndarray:
        """``arm_outputs``: the plant outputs in `plant_signals` order."""
        n_y = 2 * self.n_q + 6  # the states, then tip, tip_angle, tip_deflection
        y = np.zeros(n_y)
        self._lib.probe_outputs(self._ptr(self._vec(x, 2 * self.n_q)), self._ptr(y))
        return y

    def time_rhs(self, params: ArmParameters, x: Any, u: Any, n: int) -> float:
        """Mean wall time of one ``arm_rhs`` call over `n` calls, timed in C [s]."""
        p = self._vec(self.params_vector(params), self.n_p)
        return float(self._lib.probe_time_rhs(self._ptr(p), self._ptr(self._vec(x, 2 * self.n_q)),
                                              self._ptr(self._vec(u, 4)), int(n)))

    def time_steps(self, params: ArmParameters, x: Any, u: Any, H: float, n: int,
                   rtol: float) -> tuple[float, np.ndarray, int]:
        """Integrate `n` communication steps of `H` in C, as ``fmiXDoStep`` does (``arm_solver_advance``).

        Returns the wall time [s], the final state and the number of rhs calls.
        """
        p = self._vec(self.params_vector(params), self.n_p)
        xx = self._vec(x, 2 * self.n_q).copy()
        n_rhs = np.zeros(1)
        wall = float(self._lib.probe_time_steps(self._ptr(p), self._ptr(xx), self._ptr(self._vec(u, 4)),
                                                float(H), int(n), float(rtol), self._ptr(n_rhs)))
        if wall < 0:
            raise RuntimeError(f"ModelProbe.time_steps: integration failed (result code {int(-1 - wall)})")
        return wall, xx, int(n_rhs[0])

