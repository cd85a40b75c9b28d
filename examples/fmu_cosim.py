"""Co-simulate the plant FMU with a 1 kHz controller through fmpy, and compare with python-control.

The plant is the native FMU built by `flexctl.fmu.build` (FMI 2.0
co-simulation). A digital controller samples the joint angles and
velocities every 1 ms and holds its torque for the next millisecond, as a
co-simulation master does. The same sampled-data loop is then run on the
python-control plant (`flexctl.arm_plant`, ``ct.input_output_response`` over
each sample period at rtol 1e-10), and the two are compared.

Controller: a **simple joint PD controller**, written here as a stand-in
for the STA / NF-SMC controllers of `flexctl.controllers` (not yet part of
the public API when this example was written). Swap `pd_controller` for
one of them to drive the FMU with a sliding-mode law.

Writes ``./flexctl-out/fmu/fmu_cosim.png`` and prints the largest
differences between the FMU and the Python closed loops.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import control as ct  # noqa: E402
from fmpy import extract, instantiate_fmu, read_model_description  # noqa: E402

import flexctl  # noqa: E402
from flexctl.fmu import build  # noqa: E402

DT = 1e-3          # controller period = communication step [s]
STOP = 3.0         # default length of the run [s]
THETA_GOAL = np.array([0.5, -0.3])   # [rad]
KP = np.array([6.0, 1.5])            # [N m / rad]
KD = np.array([2.5, 0.3])           # [N m s / rad]


def reference(t: float) -> np.ndarray:
    """Quintic rest-to-rest move from 0 to THETA_GOAL in 1.5 s [rad]."""
    s = min(max(t / 1.5, 0.0), 1.0)
    return THETA_GOAL * (10 * s**3 - 15 * s**4 + 6 * s**5)


def pd_controller(t: float, theta: np.ndarray, dtheta: np.ndarray) -> np.ndarray:
    """Simple joint PD law (stand-in for the STA / NF-SMC controllers) [N m]."""
    return KP * (reference(t) - theta) - KD * dtheta


def run_fmu(fmu_path: Path, out: Path, stop: float) -> dict[str, np.ndarray]:
    """The 1 kHz loop with the FMU as the plant, through fmpy's low-level API."""
    unz = extract(fmu_path, unzipdir=(out / "arm_fmu").resolve())
    md = read_model_description(unz)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    read = [vr[n] for n in ("theta[0]", "theta[1]", "dtheta[0]", "dtheta[1]",
                            "tip_deflection[0]", "tip_deflection[1]")]
    tau_vr = [vr["tau[0]"], vr["tau[1]"]]
    fmu = instantiate_fmu(unz, md, fmi_type="CoSimulation")
    fmu.setupExperiment(tolerance=1e-10, startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    n = int(round(stop / DT))
    rows = np.zeros((n + 1, 6))
    rows[0] = fmu.getReal(read)
    for k in range(n):
        t = k * DT
        y = rows[k]
        fmu.setReal(tau_vr, list(pd_controller(t, y[0:2], y[2:4])))
        fmu.doStep(t, DT)
        rows[k + 1] = fmu.getReal(read)
    fmu.terminate()
    fmu.freeInstance()
    return {"theta": rows[:, 0:2], "tip_deflection": rows[:, 4:6]}


def run_python(stop: float) -> dict[str, np.ndarray]:
    """The same loop with the python-control plant, one input_output_response per sample."""
    plant = flexctl.arm_plant()
    sig = flexctl.plant_signals(2)
    i_theta = [sig.names("outputs").index(f"theta[{i}]") for i in range(2)]
    i_w = [sig.names("outputs").index(f"tip_deflection[{i}]") for i in range(2)]
    x = np.zeros(plant.nstates)
    n = int(round(stop / DT))
    theta, w = np.zeros((n + 1, 2)), np.zeros((n + 1, 2))
    T = np.array([0.0, DT])
    U = np.zeros((plant.ninputs, 2))
    for k in range(n):
        U[:2] = pd_controller(k * DT, x[0:2], x[6:8])[:, None]
        r = ct.input_output_response(plant, T, U, X0=x, solve_ivp_method="RK45",
                                     solve_ivp_kwargs=dict(rtol=1e-10, atol=1e-12))
        if k == 0:
            theta[0], w[0] = r.outputs[i_theta, 0], r.outputs[i_w, 0]
        x = r.states[:, -1]
        theta[k + 1], w[k + 1] = r.outputs[i_theta, -1], r.outputs[i_w, -1]
    return {"theta": theta, "tip_deflection": w}


def main(out: str | Path = "flexctl-out/fmu", stop: float = STOP) -> Path:
    """Run both loops for `stop` seconds, write the plot into `out`, print the differences."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    fmu_path = build(out / "arm.fmu", fmi_version=2)
    fmu, py = run_fmu(fmu_path, out, stop), run_python(stop)
    t = np.arange(fmu["theta"].shape[0]) * DT
    d_theta = np.abs(fmu["theta"] - py["theta"]).max()
    d_w = np.abs(fmu["tip_deflection"] - py["tip_deflection"]).max()

    fig, ax = plt.subplots(3, 1, figsize=(8, 9), sharex=True)
    for i, c in enumerate(("C0", "C1")):
        ax[0].plot(t, py["theta"][:, i], c, lw=2.5, alpha=0.4, label=f"theta[{i}] python-control")
        ax[0].plot(t, fmu["theta"][:, i], c + "--", lw=1, label=f"theta[{i}] FMU (fmpy)")
        ax[1].plot(t, 1e3 * py["tip_deflection"][:, i], c, lw=2.5, alpha=0.4, label=f"w{i + 1}e python-control")
        ax[1].plot(t, 1e3 * fmu["tip_deflection"][:, i], c + "--", lw=1, label=f"w{i + 1}e FMU")
        ax[2].semilogy(t, np.abs(fmu["theta"][:, i] - py["theta"][:, i]) + 1e-17, c, label=f"|d theta[{i}]| [rad]")
        ax[2].semilogy(t, np.abs(fmu["tip_deflection"][:, i] - py["tip_deflection"][:, i]) + 1e-17, c + ":",
                       label=f"|d w{i + 1}e| [m]")
    ax[0].plot(t, [reference(s)[0] for s in t], "k:", lw=1, label="reference")
    ax[0].plot(t, [reference(s)[1] for s in t], "k:", lw=1)
    ax[0].set_ylabel("joint angle [rad]")
    ax[1].set_ylabel("tip deflection [mm]")
    ax[2].set_ylabel("FMU - python-control")
    ax[2].set_xlabel("time [s]")
    ax[0].set_title("1 kHz joint PD loop: plant FMU through fmpy vs python-control")
    for a in ax:
        a.grid(True, alpha=0.3)
        a.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    png = out / "fmu_cosim.png"
    fig.savefig(png, dpi=120)
    print(f"wrote {png}")
    print(f"max |theta_FMU - theta_python|           = {d_theta:.3e} rad")
    print(f"max |tip_defl_FMU - tip_defl_python|     = {d_w:.3e} m")
    return png


if __name__ == "__main__":
    main()
