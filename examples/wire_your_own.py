"""Wire a flexible-arm closed loop by hand: three lines of ct.interconnect.

The blocks share signal names (tau[i], theta[i], theta_d[i], ...), so
ct.interconnect connects them by name. Here: the super-twisting controller
sampled at 1 kHz, with a 20 % heavier payload in the true plant than in the
controller's nominal model (the STA tolerates it; see docs/controllers.md for
how sensitive the reduced-inertia decoupling is to model mismatch).
"""

import numpy as np
import control as ct

import flexctl
from flexctl.controllers import super_twisting
from flexctl.loops import zoh_plant
from flexctl.reference import disturbance, reference

Ts = 1e-3
true_arm = flexctl.ArmParameters(mp=0.12)               # the controller assumes mp = 0.1 kg

# The three lines: controller, discrete (ZOH) plant, reference; wired by name.
blocks = [reference(thetaF=0.5, tf=3.0), super_twisting(dt=Ts), zoh_plant(flexctl.arm_plant(true_arm), Ts)]
loop = ct.interconnect(blocks, inputs=["d[0]", "d[1]"],
                       outputs=["theta[0]", "theta[1]", "theta_d[0]", "theta_d[1]", "tau[0]", "tau[1]"],
                       check_unused=False)

T = np.arange(0, 6, Ts)
resp = ct.input_output_response(loop, T, disturbance(T, 6.0, seed=1, scaling="acceleration"))
e = resp.outputs["theta[0]"] - resp.outputs["theta_d[0]"]
print(f"max |e[0]| after t = 4 s with a 20 % payload mismatch: {np.abs(e[T >= 4]).max():.2e} rad")

# The same loop through flexctl.loops: a LoopResult with metrics, a plot and save/load.
run = flexctl.simulate(flexctl.closed_loop(super_twisting(dt=Ts), zoh_plant(flexctl.arm_plant(true_arm), Ts)),
                       T, disturbance(T, 6.0, seed=1, scaling="acceleration"))
print(run, f"precision {run.metrics().precision:.2e} rad")
