"""The compiled C twin: what the closed-loop engine and the FMUs share, and the engine's bindings.

Layer 3 (docs/architecture.md). The C sources live in ``fmu/`` (shipped as ``flexctl/fmu_src``).

- `flexctl.native.toolchain`: the sources, the compiler, compiling and the build cache;
- `flexctl.native.variables`: the variable table of the C header and the model descriptions;
- `flexctl.native.codegen`: the generated headers ``arm_config.h`` and ``arm_data.h``;
- `flexctl.native.packing`: the engine's flat arrays and ctypes structs;
- `flexctl.native.engine`: the engine and the C model bindings (`CPlant`, `CController`).

Nothing here imports the FMU exporter (`flexctl.fmi`).
"""
