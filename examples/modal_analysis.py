"""Modal analysis of the De Luca & Siciliano two-link flexible arm.

Writes into ``./flexctl-out/modal`` (or the folder given as first argument):

- ``bode.png``: Bode plots of tau[0] -> theta[0] and tau[0] -> tip_deflection[0]
  at theta[1] = 0 (the elbow angle), with resonances (poles) and anti-resonances (zeros) marked;
- ``mode_shapes.png``: the four elastic mode shapes, joints free (modes numbered from 0,
  like the signals);
- ``frequency_map.png``: natural frequencies against theta[1] in [-pi, pi],
  joints free and locked;
- ``modes.csv``: the frequencies and damping ratios printed below.

Run: ``python examples/modal_analysis.py [outdir]``
"""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import control as ct  # noqa: E402

import flexctl  # noqa: E402
from flexctl.modal import antiresonances_hz, frequency_map, resonances_hz  # noqa: E402
from flexctl.plant import plant_signals  # noqa: E402


def bode_figure(lin: ct.StateSpace, channels: list[tuple[str, str]]) -> plt.Figure:
    """Magnitude and phase of SISO channels of `lin`, resonances marked."""
    poles_hz = resonances_hz(lin)
    f = np.logspace(-1, 2, 3000)
    f = np.unique(np.concatenate([f, poles_hz]))          # never miss a lightly damped peak
    fig, axes = plt.subplots(2, len(channels), figsize=(6 * len(channels), 6.5), sharex=True)
    for col, (out, inp) in enumerate(channels):
        iy, iu = lin.output_labels.index(out), lin.input_labels.index(inp)
        resp = ct.frequency_response(lin[iy, iu], 2 * np.pi * f)
        mag, phase = np.abs(resp.complex).ravel(), np.unwrap(np.angle(resp.complex).ravel())
        ax_m, ax_p = axes[0, col], axes[1, col]
        ax_m.loglog(f, mag, "C0")
        ax_p.semilogx(f, np.degrees(phase), "C0")
        zeros_hz = antiresonances_hz(lin, out, inp)
        for fr in poles_hz:
            ax_m.axvline(fr, color="C3", ls="--", lw=0.8)
        for fz in zeros_hz:
            ax_m.axvline(fz, color="C2", ls=":", lw=1.0)
        ax_m.plot([], [], "C3--", lw=0.8, label="resonance: " + ", ".join(f"{x:.3g}" for x in poles_hz) + " Hz")
        ax_m.plot([], [], "C2:", label="anti-resonance: " + ", ".join(f"{x:.3g}" for x in zeros_hz) + " Hz")
        ax_m.set_title(f"{inp} -> {out}")
        units = {sig.name: sig.unit.replace(".", " ") for sig in
                 (*plant_signals().outputs, *plant_signals().inputs)}
        ax_m.set_ylabel(f"|{out} / {inp}| [{units[out]} / ({units[inp]})]")
        ax_m.legend(fontsize=8, loc="lower left")
        ax_m.grid(True, which="both", alpha=0.3)
        ax_p.set_ylabel("phase [deg]")
        ax_p.set_xlabel("frequency [Hz]")
        ax_p.grid(True, which="both", alpha=0.3)
    fig.suptitle(r"Linearized arm at rest, $\theta_1$ = 0, joints free (modal damping 1 %)")
    fig.tight_layout()
    return fig


def frequency_map_figure(arm: flexctl.FlexibleArm) -> plt.Figure:
    """Natural frequencies against the elbow angle theta[1], joints free and locked."""
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for joints, style in (("free", "-"), ("locked", "--")):
        th, fr = frequency_map(arm, np.linspace(-np.pi, np.pi, 121), joints)
        for k in range(fr.shape[1]):
            ax.semilogy(th, fr[:, k], f"C{k}{style}", label=f"mode {k}, joints {joints}")
    ax.set_xlabel(r"elbow angle $\theta_1$ = theta[1] [rad]")
    ax.set_ylabel("natural frequency [Hz]")
    ax.set_xlim(-np.pi, np.pi)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    ax.set_title("Natural frequencies over the elbow angle")
    fig.tight_layout()
    return fig


def main(outdir: str = "flexctl-out/modal") -> Path:
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    arm = flexctl.FlexibleArm()
    plant = flexctl.arm_plant(arm)
    lin = flexctl.linearize_arm(plant, theta2=0.0)

    bode_figure(lin, [("theta[0]", "tau[0]"), ("tip_deflection[0]", "tau[0]")]).savefig(out / "bode.png", dpi=120)
    free = flexctl.modal_analysis(arm, 0.0, "free")
    free.plot().savefig(out / "mode_shapes.png", dpi=120)
    frequency_map_figure(arm).savefig(out / "frequency_map.png", dpi=120)
    plt.close("all")

    locked = flexctl.modal_analysis(arm, 0.0, "locked")
    with open(out / "modes.csv", "w") as fh:
        fh.write("joints,mode,frequency_hz,damping_ratio\n")
        for res in (free, locked):
            for k, (f, z) in enumerate(zip(res.frequencies_hz, res.damping_ratios)):
                fh.write(f"{res.joints},{k},{f:.6f},{z:.6f}\n")
                print(f"joints {res.joints:6s} mode {k}: {f:9.4f} Hz  zeta = {z:.4f}")
    print(f"plots written to {out.resolve()}")
    return out


if __name__ == "__main__":
    main(*sys.argv[1:2])
