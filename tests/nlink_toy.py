"""A joint PD law and a reference for n joints: blocks to test the loops on n-link arms.

The package's controllers are two-joint laws; these are the simplest n-joint
laws that exercise the loop machinery (the batched law, the interconnect).
"""
import numpy as np
import control as ct
from flexctl.controllers.block import ControlLaw
from flexctl import FlexibleArm
from flexctl.loops import joint_trajectory


class JointPD(ControlLaw):
    """``tau = kp (theta_d - theta) + kd (dtheta_d - dtheta)`` per joint; ``s`` the PD error."""

    gain_names = ("kp", "kd")

    def __init__(self, nominal, kp=4.0, kd=1.0):
        self.model = FlexibleArm(nominal)
        self.tau_max = np.full(self.model.n_links, np.inf)
        self._kp, self._kd = kp, kd
        self.defaults = self.validate({})

    def validate(self, gains):
        return {"kp": float(gains.get("kp", self._kp)), "kd": float(gains.get("kd", self._kd))}

    def evaluate(self, z, sig, g, st=None):
        n = self.model.n_links
        e, de = sig.theta_d - sig.q[:, :n], sig.dtheta_d - sig.dq[:, :n]
        return g["kp"] * e + g["kd"] * de, de + e, np.zeros((e.shape[0], 0))


def pd_block(nominal, dt=1e-3, name="pd", **gains):
    """The law as a sampled-data block (inputs theta, dtheta, theta_d, dtheta_d; outputs tau, s)."""
    law = JointPD(nominal, **gains)
    n = law.model.n_links
    names = lambda b: [f"{b}[{i}]" for i in range(n)]
    inputs = names("theta") + names("dtheta") + names("theta_d") + names("dtheta_d")

    def out(t, x, u, params):
        g = law.validate({k[len(name) + 1:]: v for k, v in params.items()})
        e, de = u[2 * n:3 * n] - u[:n], u[3 * n:] - u[n:2 * n]
        return np.concatenate([g["kp"] * e + g["kd"] * de, de + e])

    blk = ct.nlsys(None, out, inputs=inputs, outputs=names("tau") + names("s"), dt=dt, name=name,
                   params={f"{name}_kp": law.defaults["kp"], f"{name}_kd": law.defaults["kd"]})
    blk.law = law
    return blk


def reference_block(n, theta0=0.0, thetaF=0.5, tf=3.0, dt=1e-3):
    """Eq. 41 for n joints (`flexctl.loops.joint_trajectory`) as a block named "ref"."""
    def out(t, x, u, params):
        pos, vel, acc = joint_trajectory(np.array([t]), theta0, thetaF, tf, n)
        return np.concatenate([pos[:, 0], vel[:, 0], acc[:, 0]])
    names = [f"{b}[{i}]" for b in ("theta_d", "dtheta_d", "ddtheta_d") for i in range(n)]
    return ct.nlsys(None, out, inputs=0, outputs=names, dt=dt, name="ref")


def three_link_batch(t_end=0.3, nb=2):
    """A short batch of a three-link exact arm under `JointPD` (numpy fallback): (arm params, BatchResult)."""
    from flexctl import ArmParameters
    from flexctl.loops import simulate_batch

    p = ArmParameters.uniform(3, model="exact")
    T = np.arange(0, t_end, 1e-3)
    d = np.zeros((nb, 3, T.size))
    d[-1, 2, 50:] = 0.003
    move = dict(theta0=[0.1, 0.0, -0.2], thetaF=[0.5, 0.2, -0.1], tf=[0.2, 0.15, 0.25])
    return p, simulate_batch(pd_block(p, kp=0.3, kd=0.05), T, d, arm=p, backend="python", **move), move
