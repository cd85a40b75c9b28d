"""The FMI front end: the plant and the controllers as FMUs, and the closed loop as an SSP package.

Layer 4 (docs/architecture.md), a second front end on the numeric model and
the C laws beside the python-control blocks. `flexctl.fmu` is its public
face (``flexctl.fmu.build``, ``python -m flexctl.fmu``):

- `flexctl.fmi.description`: ``modelDescription.xml`` and ``buildDescription.xml``;
- `flexctl.fmi.plant`: the plant FMU, and the packaging every FMU shares;
- `flexctl.fmi.controller`: the controller FMUs (`law_block` maps a key to its block);
- `flexctl.fmi.ssp`: the closed loop as an SSP package;
- `flexctl.fmi.reference`: the plant FMU's reference result (FMI-LS-REF);
- `flexctl.fmi.probe`: `ModelProbe`, direct access to an FMU's C model for tests;

The variables, the C headers and the compiler are `flexctl.native`'s, shared
with the closed-loop engine.
"""
