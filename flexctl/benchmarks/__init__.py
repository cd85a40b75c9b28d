"""Benchmark suites: each module exposes ``run(repeats) -> list[flexctl.bench.Row]``."""
