"""The version of flexctl (one place; `flexctl.__version__` and the FMUs' ``generationTool`` read it)."""

__version__ = "0.1.0"
