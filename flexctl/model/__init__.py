"""The physical model: parameters, assumed modes, the arm's dynamics and energy (numpy only, no python-control).

Layer 1 of the package (docs/architecture.md). `params` holds the chain of links, `modes` the clamped-mass
assumed modes, `arm` the equations of motion (`FlexibleArm`, one state or a batch), `kinematics` its tip
kinematics, `validity` its range of validity, `kinetics` and `bending` the exact model's kinetic and curvature terms.
"""
