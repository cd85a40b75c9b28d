"""The arm's time response against an independent geometrically exact reference.

The reference is an Exudyn (https://github.com/jgerstmayr/EXUDYN) model of the
paper's two-link arm: each link is a chain of planar ANCF cable elements
(``ObjectANCFCable2D``, geometrically exact Euler-Bernoulli beams: exact
kinematics of the centre line, curvature and axial strain, no small-slope
or small-rotation assumption), the hubs and the payload are rigid bodies
clamped to the links, and the joint torques act between a hub and the body
that drives it. It shares no equation with flexctl: no assumed modes, no
modal data, no kinetic-energy closed form. docs/model_reference.md reports
the study (three moves, the four models of `MODELS`, 2 and 4
modes, the convergence of the reference); this module checks the small move,
what foreshortening buys and the issue's target on the large one. Skipped
when exudyn is not installed (``pip install .[test]``).
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from flexctl import ArmParameters, FlexibleArm

exu = pytest.importorskip("exudyn")
from exudyn import itemInterface as ei  # noqa: E402

#: Length of the torque pulse pair and of the simulation [s].
PULSE, T_END = 1.0, 2.0
#: Sample period of the compared signals [s].
SAMPLE = 0.005
#: Joint-0 torque amplitude [N m] of each move; joint 1 gets 0.2 of it. They give
#: peak tip deflections of link 0 of 1.0 %, 5.0 % and 14.9 % of its length.
MOVES = {"small": 0.016, "medium": 0.08, "large": 0.24}
#: Axial stiffness of the (inextensible) links in the reference [N]: tension
#: strains stay below 1e-3; doubling it moves the tip deflection by < 0.07 % of its peak.
AXIAL_STIFFNESS = 1e4


def pulse(t: float) -> float:
    """Smooth bang-bang pulse pair on [0, PULSE]: C1, zero mean, peak 1.3."""
    x = 2.0 * math.pi * min(max(t, 0.0), PULSE) / PULSE
    return math.sin(x) - 0.5 * math.sin(2.0 * x)


def joint_torques(move: str) -> np.ndarray:
    """Amplitudes of tau[0] and tau[1] of a move [N m]."""
    a = MOVES[move]
    return np.array([a, 0.2 * a])


#: The models compared: the paper's first-order closed form, the exact energy of the
#: assumed-modes field, the exact energy of the foreshortened (inextensible) field, and that
#: field with the exact curvature's quartic bending energy (`flexctl.bending`): what each term buys.
MODELS = {"first_order": dict(model="first_order"),
          "exact": dict(model="exact", foreshortening=False, curvature=False),
          "exact+fs": dict(model="exact", foreshortening=True, curvature=False),
          "exact+fs+curv": dict(model="exact", foreshortening=True, curvature=True)}


def undamped_arm(model: str, n_modes: int) -> ArmParameters:
    """The paper arm without modal damping, the reference's beams being undamped; `model` a key of MODELS."""
    return ArmParameters(zeta1=0.0, zeta2=0.0, n_modes=n_modes, **MODELS[model])


# ----------------------------------------------------------------- reference
def _rigid(mbs, x: float, mass: float, inertia: float) -> tuple[int, int]:
    node = mbs.AddNode(ei.NodeRigidBody2D(referenceCoordinates=[x, 0.0, 0.0]))
    return node, mbs.AddObject(ei.ObjectRigidBody2D(nodeNumber=node, mass=mass, inertia=inertia))


def _cable(mbs, x0: float, link, n_elements: int) -> tuple[list[int], list[int]]:
    le = link.length / n_elements
    nodes = [mbs.AddNode(ei.NodePoint2DSlope1(referenceCoordinates=[x0 + k * le, 0.0, 1.0, 0.0]))
             for k in range(n_elements + 1)]
    elements = [mbs.AddObject(ei.ObjectANCFCable2D(
        nodeNumbers=[nodes[k], nodes[k + 1]], length=le, massPerLength=link.rho,
        bendingStiffness=link.EI, axialStiffness=AXIAL_STIFFNESS))
        for k in range(n_elements)]
    return nodes, elements


def _clamp(mbs, body_a: int, body_b: int, x_b: float = 0.0) -> None:
    """Rigid connection (x, y, rotation) of body_a's origin and body_b at local x_b."""
    ma = mbs.AddMarker(ei.MarkerBodyRigid(bodyNumber=body_a, localPosition=[0.0, 0.0, 0.0]))
    mb = mbs.AddMarker(ei.MarkerBodyRigid(bodyNumber=body_b, localPosition=[x_b, 0.0, 0.0]))
    mbs.AddObject(ei.GenericJoint(markerNumbers=[ma, mb], constrainedAxes=[1, 1, 0, 0, 0, 1]))


def _torque(mbs, body: int, amplitude: float, x: float = 0.0) -> None:
    m = mbs.AddMarker(ei.MarkerBodyRigid(bodyNumber=body, localPosition=[x, 0.0, 0.0]))
    mbs.AddLoad(ei.LoadTorqueVector(markerNumber=m, loadVector=[0.0, 0.0, amplitude],
                                    loadVectorUserFunction=lambda mbs, t, v, a=amplitude: [0.0, 0.0, a * pulse(t)]))


def reference_response(move: str, n_elements: int = 4, step: float = 1e-3) -> dict[str, np.ndarray]:
    """Joint angles and tip deflections of the Exudyn model of the paper arm.

    Link i is ``n_elements`` ANCF cable elements clamped at x = 0 to its hub
    (link 0 to hub 1, a rigid body pinned to the ground with inertia Jh1;
    link 1 to hub 2, mass mh2 and inertia Jh2, pinned to link 0's tip). The
    payload (mp, Jp) is clamped to link 1's tip. tau[0] acts between the
    ground and hub 1, tau[1] between link 0's tip and hub 2. Undamped
    implicit trapezoidal rule (index-2 constraints), full Newton.

    Returns ``t`` (n,), ``theta`` (n, 2) and ``w`` (n, 2): theta[1] is hub
    2's angle minus the angle of link 0's tip tangent, w[i] the tip's
    displacement perpendicular to the link's clamped axis (the hub's frame),
    which is what flexctl's ``tip_deflection[i]`` is.
    """
    p = ArmParameters()
    tau = joint_torques(move)
    sc = exu.SystemContainer()
    mbs = sc.AddSystem()
    ground = mbs.AddObject(ei.ObjectGround())
    hub1_node, hub1 = _rigid(mbs, 0.0, 1.0, p.Jh1)             # its mass is pinned: any value
    mbs.AddObject(ei.RevoluteJoint2D(markerNumbers=[
        mbs.AddMarker(ei.MarkerBodyPosition(bodyNumber=ground)),
        mbs.AddMarker(ei.MarkerBodyPosition(bodyNumber=hub1))]))
    nodes0, cable0 = _cable(mbs, 0.0, p.links[0], n_elements)
    _clamp(mbs, hub1, cable0[0])
    hub2_node, hub2 = _rigid(mbs, p.l1, p.mh2, p.Jh2)
    mbs.AddObject(ei.RevoluteJoint2D(markerNumbers=[
        mbs.AddMarker(ei.MarkerNodePosition(nodeNumber=nodes0[-1])),
        mbs.AddMarker(ei.MarkerBodyPosition(bodyNumber=hub2))]))
    nodes1, cable1 = _cable(mbs, p.l1, p.links[1], n_elements)
    _clamp(mbs, hub2, cable1[0])
    _, payload = _rigid(mbs, p.l1 + p.l2, p.mp, p.Jp)
    _clamp(mbs, payload, cable1[-1], p.l2 / n_elements)
    _torque(mbs, hub1, tau[0])
    _torque(mbs, hub2, tau[1])
    _torque(mbs, cable0[-1], -tau[1], p.l1 / n_elements)
    coords = exu.OutputVariableType.Coordinates
    watched = {"hub1": hub1_node, "hub2": hub2_node, "root0": nodes0[0], "tip0": nodes0[-1],
               "root1": nodes1[0], "tip1": nodes1[-1]}
    sensors = {k: mbs.AddSensor(ei.SensorNode(nodeNumber=n, storeInternal=True, outputVariableType=coords))
               for k, n in watched.items()}
    mbs.Assemble()
    s = exu.SimulationSettings()
    s.timeIntegration.numberOfSteps = int(round(T_END / step))
    s.timeIntegration.endTime = T_END
    s.timeIntegration.verboseMode = 0
    s.timeIntegration.newton.useModifiedNewton = False
    s.timeIntegration.newton.relativeTolerance = 1e-8
    s.timeIntegration.newton.absoluteTolerance = 1e-10
    s.timeIntegration.generalizedAlpha.computeInitialAccelerations = True
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        s.solutionSettings.writeSolutionToFile = False
        s.solutionSettings.sensorsWritePeriod = SAMPLE
    ok = exu.SolveDynamic(mbs, s, solverType=exu.DynamicSolverType.TrapezoidalIndex2)
    assert ok, "the Exudyn reference did not solve"
    d = {k: mbs.GetSensorStoredData(v) for k, v in sensors.items()}
    phi = (d["hub1"][:, 3], d["hub2"][:, 3])
    tangent0 = np.arctan2(d["tip0"][:, 4], 1.0 + d["tip0"][:, 3])   # slope vector (1 + dsx, dsy)
    w = []
    for i, x0 in enumerate((0.0, p.l1)):
        root, tip = d[f"root{i}"], d[f"tip{i}"]
        dx = p.links[i].length + tip[:, 1] - root[:, 1]
        dy = tip[:, 2] - root[:, 2]
        w.append(np.cos(phi[i]) * dy - np.sin(phi[i]) * dx)
    return {"t": d["hub1"][:, 0], "theta": np.column_stack([phi[0], phi[1] - tangent0]),
            "w": np.column_stack(w)}


# ------------------------------------------------------------------- flexctl
def flexctl_response(move: str, model: str, n_modes: int, t: np.ndarray) -> dict[str, np.ndarray]:
    """The same move on `FlexibleArm.forward_dynamics` (DOP853, rtol 1e-10), sampled at `t`."""
    arm = FlexibleArm(undamped_arm(model, n_modes))
    n, tau = arm.n_q, joint_torques(move)

    def rhs(time: float, x: np.ndarray) -> np.ndarray:
        return np.concatenate([x[n:], arm.forward_dynamics(x[:n], x[n:], tau * pulse(time))])

    sol = solve_ivp(rhs, (0.0, T_END), np.zeros(2 * n), method="DOP853", rtol=1e-10, atol=1e-12, t_eval=t)
    assert sol.success, sol.message
    q = sol.y[:n].T
    return {"t": sol.t, "theta": q[:, :2], "w": q @ arm._tip_phi.T}


def relative_errors(model: dict, ref: dict) -> dict[str, np.ndarray]:
    """RMS and max tip-deflection errors per link relative to the reference's peak, max joint-angle errors [rad]."""
    e = model["w"] - ref["w"]
    peak = np.abs(ref["w"]).max(axis=0)
    return {"rms": np.sqrt(np.mean(e**2, axis=0)) / peak, "max": np.abs(e).max(axis=0) / peak,
            "theta": np.abs(model["theta"] - ref["theta"]).max(axis=0), "peak": peak}


@pytest.fixture(scope="module")
def responses():
    """Reference and the four 2-mode models on the small and the large move (computed once)."""
    out = {}
    for move in ("small", "large"):
        ref = reference_response(move)
        out[move] = {"ref": ref, **{m: flexctl_response(move, m, 2, ref["t"]) for m in MODELS}}
    return out


def test_moves_reach_their_deflections(responses):
    """The moves are what the issue asks for: ~1 % and ~15 % peak tip deflection of link 0."""
    p = ArmParameters()
    assert 0.009 < np.abs(responses["small"]["ref"]["w"][:, 0]).max() / p.l1 < 0.011
    assert 0.14 < np.abs(responses["large"]["ref"]["w"][:, 0]).max() / p.l1 < 0.16


@pytest.mark.parametrize("model", list(MODELS))
def test_small_move_matches_reference(responses, model):
    """At 1 % deflection all four models match the geometrically exact beams.

    What they neglect is second order in the deflection (foreshortening
    ``1/2 int w'^2``, centrifugal stiffening, and for the first-order model
    the terms of B quadratic in delta), so at w/l = 1 % it is ~1e-2 of the
    deflection at most; measured: <= 0.13 % (max) of each link's peak, the
    reference's own time-step error being 0.006 %. Tolerance 0.5 %, and
    2e-5 rad on the joint angles (measured <= 3.3e-6 rad).
    """
    r = relative_errors(responses["small"][model], responses["small"]["ref"])
    assert np.all(r["max"] < 5e-3), r
    assert np.all(r["theta"] < 2e-5), r


def test_foreshortening_brings_both_links_closer_on_large_move(responses):
    """What the foreshortened field buys over the plain exact one on the 15 % move: a smaller
    tip-deflection error on both links (measured RMS, 2 modes: link 0 3.24 % against 4.23 %,
    link 1 3.21 % against 5.19 % of the peak) and joint angles (9.2e-3 against 1.23e-2 rad on joint 0)."""
    ref = responses["large"]["ref"]
    short = relative_errors(responses["large"]["exact+fs"], ref)
    plain = relative_errors(responses["large"]["exact"], ref)
    assert np.all(short["rms"] < 0.85 * plain["rms"]), (short["rms"], plain["rms"])
    assert np.all(short["theta"] < plain["theta"]), (short["theta"], plain["theta"])


def test_curvature_brings_both_links_closer_on_large_move(responses):
    """What the curvature term buys over the foreshortened field on the 15 % move (measured RMS,
    2 modes: link 0 0.13 % against 3.24 %, link 1 0.17 % against 3.21 % of the peak): it is the
    term that was missing, so the error must fall by far more than a tuning would give."""
    ref = responses["large"]["ref"]
    full = relative_errors(responses["large"]["exact+fs+curv"], ref)
    short = relative_errors(responses["large"]["exact+fs"], ref)
    assert np.all(full["rms"] < 0.2 * short["rms"]), (full["rms"], short["rms"])
    assert np.all(full["theta"] < short["theta"]), (full["theta"], short["theta"])


def test_exact_model_three_times_closer_on_large_move(responses):
    """The issue's target: on the large move the exact model (foreshortened field and exact
    curvature) has a tip-deflection error <= 1/3 of the first-order one's, on both links
    (measured RMS, 2 modes: 0.13 % and 0.17 % against 1.44 % and 9.01 %)."""
    ref = responses["large"]["ref"]
    best = relative_errors(responses["large"]["exact+fs+curv"], ref)["rms"]
    first = relative_errors(responses["large"]["first_order"], ref)["rms"]
    assert np.all(best <= first / 3.0), (best, first)


def study(figure: str | None = "docs/figures/reference_exudyn.png") -> None:
    """The study of docs/model_reference.md: the error table of the three moves and the figure (~5 min)."""
    rows = []
    for move in MOVES:
        ref = reference_response(move, n_elements=8)
        runs = {(m, k): flexctl_response(move, m, k, ref["t"]) for m in MODELS for k in (2, 4)}
        for (m, k), run in runs.items():
            r = relative_errors(run, ref)
            rows.append(f"| {move} ({r['peak'][0] / 0.5:.1%}) | {m}, {k} | {_row(r)} |")
        if move == "large" and figure:
            _plot(ref, {m: runs[(m, 4)] for m in MODELS}, figure)
    print("\n".join(rows))


def _row(r: dict) -> str:
    """The error columns of the doc's table: RMS and max per link [% of the peak], max joint-angle error."""
    pct = lambda x: f"{100 * x:.3g} %"  # noqa: E731
    return (f"{pct(r['rms'][0])} | {pct(r['max'][0])} | {pct(r['rms'][1])} | {pct(r['max'][1])} "
            f"| {r['theta'].max():.1e}")


_STYLE = {"first_order": ("C3-.", 'model="first_order"'),
          "exact": ("C0--", 'model="exact", foreshortening=False, curvature=False'),
          "exact+fs": ("C2:", 'model="exact", curvature=False'),
          "exact+fs+curv": ("C1-", 'model="exact" (the default)')}


def _plot(ref: dict, runs: dict[str, dict], path: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axs = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for i, ax in enumerate(axs):
        ax.plot(ref["t"], 100 * ref["w"][:, i] / 0.5, "k", lw=2.2, label="Exudyn ANCF reference (8 elements/link)")
        for m, run in runs.items():
            style, label = _STYLE[m]
            ax.plot(run["t"], 100 * run["w"][:, i] / 0.5, style, lw=1.6, label=f"flexctl {label}, 4 modes/link")
        ax.set_ylabel(f"tip_deflection[{i}] / l{i + 1}  [%]")
        ax.grid(alpha=0.3)
    axs[0].legend(fontsize=8)
    axs[1].set_xlabel("t [s]")
    axs[0].set_title("Large move (15 % peak tip deflection of link 0), zeta = 0")
    fig.tight_layout()
    fig.savefig(path, dpi=110)


if __name__ == "__main__":
    study()
