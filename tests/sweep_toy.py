"""A deterministic, slow stand-in runner for testing the sweep machinery (not physics)."""

import time


def toy_runner(point):
    """Metrics computed from the point itself; sleeps so that a sweep can be killed mid-way."""
    time.sleep(point["options"].get("sleep", 0.0))
    diverged = point["sigma"] > 100
    return {"status": "diverged" if diverged else "ok",
            "rms_position_error": 1e-3 * (1 + point["sigma"]) * (1 + 0.1 * point["seed"]),
            "peak_torque": 0.5 + point["mp"]}


def failing_runner(point):
    if point["seed"] == 1:
        raise RuntimeError("boom")
    return toy_runner(point)
