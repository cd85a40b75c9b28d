"""One vocabulary: the old keyword names and values keep working for one release, with a warning."""

import argparse
import contextlib
import io
import warnings

import numpy as np
import pytest

from flexctl._deprecate import add_flag_alias, renamed_keywords, renamed_value


@renamed_keywords(horizon="t_end", stop_time="t_end")
def _run(a, t_end=10.0, workers=None):
    return a, t_end, workers


def test_renamed_keyword_is_moved_with_a_warning_naming_both():
    with pytest.warns(DeprecationWarning, match=r"_run: keyword 'horizon' is deprecated, use 't_end'"):
        assert _run(1, horizon=4.5) == (1, 4.5, None)
    with pytest.warns(DeprecationWarning, match="'stop_time'"):
        assert _run(1, stop_time=3.0) == (1, 3.0, None)


def test_new_keyword_is_quiet_and_both_raise():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert _run(2, t_end=5.0) == (2, 5.0, None)
    with pytest.raises(ValueError, match=r"give 't_end' or its deprecated name 'horizon', not both "
                                         r"\(t_end=5.0, horizon=4.5\)"):
        _run(2, t_end=5.0, horizon=4.5)


def test_decorated_function_keeps_name_doc_and_signature():
    import inspect

    assert _run.__name__ == "_run"
    assert list(inspect.signature(_run).parameters) == ["a", "t_end", "workers"]
    with pytest.raises(ValueError, match="must name another keyword"):
        renamed_keywords(x="x")


def test_renamed_value():
    with pytest.warns(DeprecationWarning, match=r"f: backend='numpy' is deprecated, use backend='python'"):
        assert renamed_value("f", "backend", "numpy", "numpy", "python") == "python"
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert renamed_value("f", "backend", "c", "numpy", "python") == "c"
        assert renamed_value("f", "backend", 3, "numpy", "python") == 3


def test_flag_alias_is_hidden_and_sets_the_new_destination():
    p = argparse.ArgumentParser(prog="x")
    p.add_argument("--t-end", type=float, default=10.0)
    add_flag_alias(p, "--stop-time", "--t-end")
    assert p.parse_args([]).t_end == 10.0
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        assert p.parse_args(["--stop-time", "2.5"]).t_end == 2.5
    assert "--stop-time is deprecated, use --t-end" in err.getvalue()
    assert "--stop-time" not in p.format_help()
    with pytest.raises(ValueError, match="no flag '--nope'"):
        add_flag_alias(p, "--old", "--nope")


# ------------------------------------------------------------------ the public functions
def _public_aliases():
    from flexctl.comparison import run_comparison
    from flexctl.convergence import mode_convergence
    from flexctl.fmu import build_ssp
    from flexctl.loops import simulate
    from flexctl.paper import PaperSetup, reproduce, run_grid
    from flexctl.robustness import atlas
    from flexctl.robustness.verdict import two_axis_rows
    from flexctl.sweep import stream_rows, sweep
    from flexctl.tune import tune
    from flexctl.vibration import run_study

    return [(simulate, "X0", "x0"), (PaperSetup, "horizon", "t_end"), (mode_convergence, "horizon", "t_end"),
            (run_study, "horizon", "t_end"), (build_ssp, "stop_time", "t_end"), (sweep, "max_workers", "workers"),
            (stream_rows, "max_workers", "workers"), (tune, "max_workers", "workers"),
            (atlas, "max_workers", "workers"), (run_grid, "processes", "workers"),
            (reproduce, "processes", "workers"), (run_comparison, "processes", "workers"),
            (two_axis_rows, "processes", "workers")]


@pytest.mark.parametrize("i", range(13))
def test_every_renamed_public_keyword_refuses_both_names(i):
    func, old, new = _public_aliases()[i]
    with pytest.raises(ValueError, match=rf"give '{new}' or its deprecated name '{old}', not both"):
        func(**{old: 1, new: 1})


def test_paper_setup_horizon_is_t_end():
    from flexctl.paper import PaperSetup

    with pytest.warns(DeprecationWarning, match="keyword 'horizon' is deprecated, use 't_end'"):
        old = PaperSetup(horizon=4.5)
    assert old == PaperSetup(t_end=4.5) and old.T.size == 4500
    with pytest.warns(DeprecationWarning, match=r"PaperSetup.horizon is deprecated, use PaperSetup.t_end"):
        assert old.horizon == 4.5


def test_simulate_batch_numpy_backend_is_the_python_backend():
    from flexctl.controllers import smc
    from flexctl.loops import simulate_batch
    from flexctl.sim.batch import BACKENDS

    assert BACKENDS == ("c", "python")
    T = np.arange(0, 0.05, 1e-3)
    d = np.zeros((2, 2, T.size))
    d[1, 0] = 0.3
    new = simulate_batch(smc(), T, d, backend="python")
    with pytest.warns(DeprecationWarning, match="simulate_batch: backend='numpy' is deprecated"):
        old = simulate_batch(smc(), T, d, backend="numpy")
    assert np.array_equal(old.theta, new.theta) and np.array_equal(old.tau, new.tau)
    assert new.theta[1, -1, 0] != new.theta[0, -1, 0]           # the disturbed run moved


def test_simulate_x0_and_its_old_name():
    from flexctl.controllers import smc
    from flexctl.loops import closed_loop, simulate

    loop = closed_loop(smc(dt=1e-3))
    T = np.arange(0, 0.02, 1e-3)
    x0 = np.zeros(loop.nstates)
    x0[loop.state_index["arm_theta[1]"]] = 0.1
    new = simulate(loop, T, x0=x0)
    with pytest.warns(DeprecationWarning, match="simulate: keyword 'X0' is deprecated, use 'x0'"):
        old = simulate(loop, T, X0=x0)
    assert np.array_equal(old.response.states, new.response.states)
    assert new.response.outputs["theta[1]"][0] == 0.1


def test_cli_stop_time_is_a_hidden_alias_of_t_end():
    from flexctl.cli import build_parser

    parser = build_parser()
    with contextlib.redirect_stderr(io.StringIO()):
        args = parser.parse_args(["fmu", "build-ssp", "--stop-time", "5", "-o", "x.ssp"])
    assert args.t_end == 5.0
    assert parser.parse_args(["fmu", "build-ssp", "-o", "x.ssp"]).t_end == 10.0
