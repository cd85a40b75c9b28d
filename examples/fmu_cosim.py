"""Co-simulate the plant FMU with the 1 kHz super-twisting controller through fmpy.

The plant is the native FMU built by `flexctl.fmu.build` (FMI 2.0
co-simulation). The controller is flexctl's sampled-data super-twisting
block (`flexctl.super_twisting(dt=1e-3)`): every 1 ms the master reads the
FMU's state outputs, evaluates the reference (eq. 41) and the controller
block (``output`` for the torque, ``dynamics`` for its next state), and
holds the torque for the next communication step.

The same loop is then run entirely in python-control:
``flexctl.closed_loop(sta, plant=zoh_plant(arm_plant(), Ts, substeps=8))``
simulated by ``ct.input_output_response``. The two plants integrate the same
equations with different schemes (the FMU: Dormand-Prince with error
control at tolerance 1e-10; python-control: 8 RK4 substeps per sample), so
the difference printed is the integration error, not a model difference.

Writes ``./flexctl-out/fmu/fmu_cosim.png`` and prints the largest
differences between the two closed loops.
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
from flexctl.reference import reference  # noqa: E402

DT = 1e-3          # controller period = communication step [s]
STOP = 5.0         # default length of the run [s]
THETA_F, TF = 0.5, 3.0   # the paper's move 0 -> 0.5 rad (both joints), eq. 41 with t_f = 3 s
PLANT_STATES = flexctl.plant_signals(2).names("states")


def run_fmu(fmu_path: Path, out: Path, stop: float) -> dict[str, np.ndarray]:
    """The 1 kHz STA loop with the FMU as the plant, through fmpy's low-level API."""
    unz = extract(fmu_path, unzipdir=(out / "arm_fmu").resolve())
    md = read_model_description(unz)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    read = [vr[n] for n in PLANT_STATES] + [vr["tip_deflection[0]"], vr["tip_deflection[1]"]]
    tau_vr = [vr["tau[0]"], vr["tau[1]"]]
    sta, ref = flexctl.super_twisting(dt=DT), reference(thetaF=THETA_F, tf=TF)
    index = {name: i for i, name in enumerate(PLANT_STATES)}
    fmu = instantiate_fmu(unz, md, fmi_type="CoSimulation")
    fmu.setupExperiment(tolerance=1e-10, startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    n = int(round(stop / DT))
    rows = np.zeros((n + 1, len(read)))
    taus = np.zeros((n + 1, 2))
    z = np.zeros(sta.nstates)
    rows[0] = fmu.getReal(read)
    for k in range(n + 1):
        t = k * DT
        y = dict(zip(ref.output_labels, ref.output(t, [], [])))
        y.update({name: rows[k][i] for name, i in index.items()})
        u = np.array([y[name] for name in sta.input_labels])
        taus[k] = sta.output(t, z, u)[:2]
        if k == n:
            break
        z = sta.dynamics(t, z, u)
        fmu.setReal(tau_vr, list(taus[k]))
        fmu.doStep(t, DT)
        rows[k + 1] = fmu.getReal(read)
    fmu.terminate()
    fmu.freeInstance()
    return {"theta": rows[:, 0:2], "tip_deflection": rows[:, -2:], "tau": taus}


def run_python(stop: float) -> dict[str, np.ndarray]:
    """The same loop in python-control: interconnect of reference, STA and the ZOH plant."""
    sta = flexctl.super_twisting(dt=DT)
    loop = flexctl.closed_loop(sta, plant=flexctl.zoh_plant(flexctl.arm_plant(), DT, substeps=8),
                               reference=reference(thetaF=THETA_F, tf=TF))
    T = np.arange(int(round(stop / DT)) + 1) * DT
    r = ct.input_output_response(loop, T, np.zeros((2, T.size)))
    pick = lambda base: np.column_stack([r.outputs[f"{base}[{i}]"] for i in range(2)])  # noqa: E731
    return {"theta": pick("theta"), "tip_deflection": pick("tip_deflection"), "tau": pick("tau"),
            "theta_d": pick("theta_d")}


def main(out: str | Path = "flexctl-out/fmu", stop: float = STOP) -> Path:
    """Run both loops for `stop` seconds, write the plot into `out`, print the differences."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    fmu_path = build(out / "arm.fmu", fmi_version=2)
    fmu, py = run_fmu(fmu_path, out, stop), run_python(stop)
    t = np.arange(fmu["theta"].shape[0]) * DT
    d_theta = np.abs(fmu["theta"] - py["theta"]).max()
    d_w = np.abs(fmu["tip_deflection"] - py["tip_deflection"]).max()
    d_tau = np.abs(fmu["tau"] - py["tau"]).max()

    fig, ax = plt.subplots(3, 1, figsize=(8, 9), sharex=True)
    for i, c in enumerate(("C0", "C1")):
        ax[0].plot(t, py["theta"][:, i], c, lw=2.5, alpha=0.4, label=f"theta[{i}] python-control")
        ax[0].plot(t, fmu["theta"][:, i], c + "--", lw=1, label=f"theta[{i}] FMU (fmpy)")
        ax[1].plot(t, 1e3 * py["tip_deflection"][:, i], c, lw=2.5, alpha=0.4, label=f"w{i + 1}e python-control")
        ax[1].plot(t, 1e3 * fmu["tip_deflection"][:, i], c + "--", lw=1, label=f"w{i + 1}e FMU")
        ax[2].semilogy(t, np.abs(fmu["theta"][:, i] - py["theta"][:, i]) + 1e-17, c, label=f"|d theta[{i}]| [rad]")
        ax[2].semilogy(t, np.abs(fmu["tip_deflection"][:, i] - py["tip_deflection"][:, i]) + 1e-17, c + ":",
                       label=f"|d w{i + 1}e| [m]")
    ax[0].plot(t, py["theta_d"][:, 0], "k:", lw=1, label="reference (eq. 41)")
    ax[0].set_ylabel("joint angle [rad]")
    ax[1].set_ylabel("tip deflection [mm]")
    ax[2].set_ylabel("FMU - python-control")
    ax[2].set_xlabel("time [s]")
    ax[0].set_title("1 kHz super-twisting loop: plant FMU through fmpy vs python-control")
    for a in ax:
        a.grid(True, alpha=0.3)
        a.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    png = out / "fmu_cosim.png"
    fig.savefig(png, dpi=120)
    print(f"wrote {png}")
    print(f"max |theta_FMU - theta_python|           = {d_theta:.3e} rad")
    print(f"max |tip_defl_FMU - tip_defl_python|     = {d_w:.3e} m")
    print(f"max |tau_FMU - tau_python|               = {d_tau:.3e} N m")
    return png


if __name__ == "__main__":
    main()
